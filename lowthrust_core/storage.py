"""
Solution files: write a Solution to a directory, read it back, warm-start from it.

A solution directory holds (`save` writes, `load` reads):

- `summary.json`: `Solution.summary()`, the JSON of `solve --json` (non-finite numbers null).
- `profile.csv`: the transfer history sampled uniformly in K (PROFILE_STEP_DEG), one row per
  sample, a header of column names that end in their unit (PROFILE_UNITS): time since
  departure, K, revolutions, steering angles, throttle, thrust acceleration (magnitude and
  RTN components), mass, modified equinoctial and classical elements, apsides, inertial
  Cartesian position and velocity; for constant thrust also the switching function S.
  Values are written with Python's shortest round-trip repr, so they read back exactly.
- `switching.csv` (fuel-optimal only): S, throttle and K sampled uniformly in the
  regularised variable s of the solver (`ConstantThrustTrajectory.sample_in_s`).
- `spec.yaml`: the request, `TransferSpec.as_dict()` (reads back with `lowthrust_core.load`).
- `costates.json`: the initial costates (canonical units, solver scaling) with the problem,
  the outcome of the solve and the canonical units, everything `lc.solve(spec,
  initial_costates=...)` needs to restart.

Each file is written to a temporary file in the same directory and renamed into place, so a
reader never sees a half-written file; `costates.json` is written last. The module converts
only between files and the objects of `lowthrust_core`: the numbers are those of the solver.
"""

import json
import math
import os
import pathlib
import tempfile

import numpy as np
from scipy.interpolate import CubicSpline
import yaml

from . import certificate, dynamics, solver, spec as spec_module

FORMAT = 'lowthrust-solution'
"""Name of the solution-directory format, written into costates.json."""
FORMAT_VERSION = 1
"""Version of the solution-directory format."""
PROFILE_STEP_DEG = 1.0
"""Sampling step of profile.csv [deg of K]: 360 samples per revolution, like the certificate."""
SWITCHING_SAMPLES_PER_REVOLUTION = 360
"""Samples of switching.csv per revolution of K, uniform in s."""

FILE_MODE = 0o644
"""Permissions of the files written (mkstemp alone would leave them private, 0o600)."""

SUMMARY_FILE = 'summary.json'
PROFILE_FILE = 'profile.csv'
SWITCHING_FILE = 'switching.csv'
SPEC_FILE = 'spec.yaml'
COSTATES_FILE = 'costates.json'

PROFILE_UNITS = {
    'time_s': 's', 'time_days': 'day', 'k_rad': 'rad', 'revolutions': '1',
    'pitch_deg': 'deg', 'yaw_deg': 'deg', 'throttle': '1',
    'acceleration_m_s2': 'm/s^2', 'accel_r_m_s2': 'm/s^2', 'accel_t_m_s2': 'm/s^2',
    'accel_n_m_s2': 'm/s^2', 'mass_kg': 'kg',
    'p_m': 'm', 'ex': '1', 'ey': '1', 'ix': '1', 'iy': '1', 'L_rad': 'rad',
    'a_m': 'm', 'e': '1', 'i_deg': 'deg', 'raan_deg': 'deg', 'arg_perigee_deg': 'deg',
    'perigee_radius_m': 'm', 'apogee_radius_m': 'm',
    'x_m': 'm', 'y_m': 'm', 'z_m': 'm', 'vx_m_s': 'm/s', 'vy_m_s': 'm/s', 'vz_m_s': 'm/s',
}
"""Columns of profile.csv in order, and their units (the unit is also in each name)."""
SWITCHING_COLUMN = 'switching_canonical'
"""Extra profile.csv column of constant-thrust solutions: the switching function S
[canonical TU/DU] of `dynamics.switching_function`; the thrust is on where S > 0."""
SWITCHING_UNITS = {'s_canonical': '1', 'k_rad': 'rad', 'revolutions': '1',
                   SWITCHING_COLUMN: 'TU/DU', 'throttle': '1'}
"""Columns of switching.csv: s, the regularised variable of the solver (dK/ds =
sqrt(S^2 + eps_S), s = 0 at departure), K, revolutions, S and the throttle."""
COSTATE_NAMES = dynamics.COSTATE_NAMES + ('l_m',)
"""Names of the canonical costates, in the order of `Solution.costates`."""


class SolutionFileError(ValueError):
    """A solution directory that cannot be read; `path` is the file at fault."""

    def __init__(self, path, reason):
        super().__init__(f'{path}: {reason}')
        self.path = str(path)
        self.reason = reason


class Table:
    """
    Columns of a CSV file as numpy arrays, by name (`table.time_s` or `table['time_s']`).

    :ivar columns: dict name -> (n,) float array, in file order.
    :ivar units: dict name -> unit of that column.
    """

    def __init__(self, columns, units):
        self.columns = columns
        self.units = units

    def __getattr__(self, name):
        try:
            return self.__dict__['columns'][name]
        except KeyError:
            raise AttributeError(name) from None

    def __getitem__(self, name):
        return self.columns[name]

    def __contains__(self, name):
        return name in self.columns

    def __len__(self):
        return len(next(iter(self.columns.values())))

    def stack(self, *names):
        """Return the named columns side by side as an (n, len(names)) array."""
        return np.column_stack([self.columns[name] for name in names])

    @property
    def accel_rtn_m_s2(self):
        """Thrust acceleration (n, 3) [m/s^2] in RTN (profile tables)."""
        return self.stack('accel_r_m_s2', 'accel_t_m_s2', 'accel_n_m_s2')

    @property
    def position_m(self):
        """Inertial position (n, 3) [m] (profile tables)."""
        return self.stack('x_m', 'y_m', 'z_m')

    @property
    def velocity_m_s(self):
        """Inertial velocity (n, 3) [m/s] (profile tables)."""
        return self.stack('vx_m_s', 'vy_m_s', 'vz_m_s')


class SavedSolution:
    """
    A solution directory read back by `load`.

    :ivar directory: the directory (pathlib.Path).
    :ivar spec: the TransferSpec of spec.yaml.
    :ivar summary: the dict of summary.json.
    :ivar profile: the Table of profile.csv (SI, uniform in K).
    :ivar switching: the Table of switching.csv (fuel-optimal), else None.
    :ivar restart: the dict of costates.json.
    :ivar costates: initial costates (canonical, solver scaling) as a numpy array.
    """

    def __init__(self, directory, spec, summary, profile, switching, restart):
        self.directory = directory
        self.spec = spec
        self.summary = summary
        self.profile = profile
        self.switching = switching
        self.restart = restart
        self.costates = np.array(restart['costates'], dtype=float)

    @property
    def problem(self):
        """Problem of the saved solve: power_limited, fuel_optimal or min_time."""
        return self.spec.problem

    @property
    def constant_thrust(self):
        """
        Tell whether the profile is that of a constant-thrust extremal (with S and arcs).

        False for power-limited solutions, and for constant-thrust solves that stopped in
        their power-limited stage.
        """
        return SWITCHING_COLUMN in self.profile

    @property
    def converged(self):
        """Tell whether the saved solve converged."""
        return bool(self.restart['converged'])

    def solve(self, spec=None, progress=None, cancel=None):
        """
        Solve again, warm-started from the saved costates.

        :param spec: the TransferSpec to solve (default the saved one); a neighbouring
            specification of the same problem starts from the same costates.
        :param progress: optional progress hook of `lowthrust_core.solve`.
        :param cancel: optional cancellation hook of `lowthrust_core.solve`.
        :return: the new Solution.
        """
        spec = self.spec if spec is None else spec
        return solver.solve(spec, progress=progress, cancel=cancel,
                            initial_costates=self.costates)


def json_ready(value):
    """Return value as strict-JSON types: numpy scalars and arrays as Python, non-finite None."""
    if isinstance(value, dict):
        return {str(key): json_ready(item) for key, item in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [json_ready(item) for item in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else None
    return value


def profile_columns(solution, step_deg=PROFILE_STEP_DEG):
    """
    Sample a Solution uniformly in K for profile.csv.

    :param solution: a Solution.
    :param step_deg: largest step between samples [deg of K].
    :return: dict column name -> (n,) array, the columns of PROFILE_UNITS (and
        SWITCHING_COLUMN for constant thrust), in file order.
    """
    k = solution.longitudes(step_deg)
    history = solution.profile_at(k)
    position, velocity, accel = history.position_m, history.velocity_m_s, history.accel_rtn_m_s2
    columns = {
        'time_s': history.time_s, 'time_days': history.time_s / 86400.0,
        'k_rad': history.k_rad, 'revolutions': history.revolutions,
        'pitch_deg': np.degrees(history.pitch_rad), 'yaw_deg': np.degrees(history.yaw_rad),
        'throttle': history.throttle, 'acceleration_m_s2': history.acceleration_m_s2,
        'accel_r_m_s2': accel[:, 0], 'accel_t_m_s2': accel[:, 1], 'accel_n_m_s2': accel[:, 2],
        'mass_kg': history.mass_kg,
        'p_m': history.p_m, 'ex': history.ex, 'ey': history.ey, 'ix': history.ix,
        'iy': history.iy, 'L_rad': history.L_rad,
        'a_m': history.a_m, 'e': history.e, 'i_deg': np.degrees(history.i_rad),
        'raan_deg': np.degrees(history.raan_rad),
        'arg_perigee_deg': np.degrees(history.arg_perigee_rad),
        'perigee_radius_m': history.perigee_radius_m, 'apogee_radius_m': history.apogee_radius_m,
        'x_m': position[:, 0], 'y_m': position[:, 1], 'z_m': position[:, 2],
        'vx_m_s': velocity[:, 0], 'vy_m_s': velocity[:, 1], 'vz_m_s': velocity[:, 2],
    }
    samples = solution.trajectory.sample(k)
    if 'switching' in samples:  # an extremal with a switching function (constant thrust)
        columns[SWITCHING_COLUMN] = samples['switching']
    return columns


def switching_columns(solution, samples_per_revolution=SWITCHING_SAMPLES_PER_REVOLUTION):
    """
    Sample S uniformly in the regularised variable s for switching.csv (fuel-optimal only).

    :return: dict column name -> (n,) array in the order of SWITCHING_UNITS, or None when the
        solution has no regularised variable (power-limited, minimum-time).
    """
    count = max(2, int(math.ceil(samples_per_revolution * solution.spec.revolutions)) + 1)
    samples = solution.trajectory.sample_in_s(count)
    if samples is None:
        return None
    k0 = solution.trajectory.geometry.k0
    return {'s_canonical': samples['s'], 'k_rad': samples['k'],
            'revolutions': (samples['k'] - k0) / (2.0 * math.pi),
            SWITCHING_COLUMN: samples['switching'], 'throttle': samples['throttle']}


def restart_record(solution):
    """
    Return the dict of costates.json: costates and what a restart needs to use them.

    The costates are canonical (units below) in the solver's scaling (sigma = T c, see
    `dynamics.power_limited_hamiltonian`); 6 for power_limited, 7 (with l_m) otherwise.
    """
    units = solution.spec.units
    geometry = solution.trajectory.geometry
    costates = [float(c) for c in solution.costates]
    return {
        'format': FORMAT, 'format_version': FORMAT_VERSION,
        'name': solution.spec.name, 'problem': solution.spec.problem,
        'costates': costates, 'costate_names': list(COSTATE_NAMES[:len(costates)]),
        'free_costates': [COSTATE_NAMES[i] for i in geometry.free]
        + ([] if len(costates) == 6 else ['l_m']),
        'converged': bool(solution.converged), 'status': solution.status,
        'message': solution.message, 'tau': float(solution.tau),
        'max_residual': float(solution.max_residual),
        'k0_rad': float(geometry.k0), 'kf_rad': float(geometry.kf),
        'canonical_units': {'length_m': units.length_m, 'time_s': units.time_s,
                            'mass_kg': units.mass_kg, 'mu_m3_s2': units.mu_m3_s2},
        'solver': dict(solution.spec.solver),
        'restart': 'lowthrust_core.solve(spec, initial_costates=costates): 6 costates '
                   'restart the power-limited continuation from them, 7 are corrected by '
                   'Newton on the final constant-thrust problem',
    }


def format_csv(columns):
    """Return CSV text: a header of the column names, then one row per sample (exact repr)."""
    names = list(columns)
    table = np.column_stack([np.asarray(columns[name], dtype=float) for name in names])
    lines = [','.join(names)]
    lines.extend(','.join(map(repr, row)) for row in table.tolist())
    return '\n'.join(lines) + '\n'


def read_csv(path, units):
    """
    Read a CSV file written by `format_csv` into a Table.

    :param path: the file.
    :param units: dict name -> unit of the columns that must be present (others are kept,
        with unit None).
    :raise SolutionFileError: on a missing column or a malformed row.
    """
    with open(path, encoding='utf-8') as stream:
        header = stream.readline().strip().split(',')
        try:
            values = np.loadtxt(stream, delimiter=',', ndmin=2)
        except ValueError as error:
            raise SolutionFileError(path, f'malformed values: {error}') from None
    missing = [name for name in units if name not in header]
    if missing:
        raise SolutionFileError(path, 'missing columns: ' + ', '.join(missing))
    if values.shape[1] != len(header):
        raise SolutionFileError(path, f'{values.shape[1]} values per row for '
                                      f'{len(header)} columns')
    columns = {name: values[:, i].copy() for i, name in enumerate(header)}
    return Table(columns, {name: units.get(name) for name in header})


def write_atomic(path, text):
    """Write text to path through a temporary file in the same directory and a rename."""
    path = pathlib.Path(path)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f'.{path.name}.',
                                         suffix='.tmp')
    try:
        with os.fdopen(handle, 'w', encoding='utf-8') as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temporary, FILE_MODE)
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise


def save(solution, directory, summary=None, step_deg=PROFILE_STEP_DEG):
    """
    Write a Solution into a solution directory (created if needed).

    :param solution: a Solution, converged or not.
    :param directory: the directory to write; existing solution files are replaced.
    :param summary: `solution.summary()` if already computed (it is computed otherwise).
    :param step_deg: sampling step of profile.csv [deg of K].
    :return: the directory as a pathlib.Path.
    """
    directory = pathlib.Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    summary = solution.summary() if summary is None else summary
    texts = [
        (SPEC_FILE, yaml.safe_dump(json_ready(solution.spec.as_dict()), sort_keys=False)),
        (SUMMARY_FILE, json.dumps(json_ready(summary), indent=1, allow_nan=False) + '\n'),
        (PROFILE_FILE, format_csv(profile_columns(solution, step_deg))),
    ]
    switching = switching_columns(solution)
    if switching is not None:
        texts.append((SWITCHING_FILE, format_csv(switching)))
    elif (directory / SWITCHING_FILE).exists():
        (directory / SWITCHING_FILE).unlink()
    texts.append((COSTATES_FILE, json.dumps(json_ready(restart_record(solution)), indent=1,
                                            allow_nan=False) + '\n'))
    for name, text in texts:
        write_atomic(directory / name, text)
    return directory


def _read_json(path):
    try:
        with open(path, encoding='utf-8') as stream:
            return json.load(stream)
    except json.JSONDecodeError as error:
        raise SolutionFileError(path, f'not valid JSON: {error}') from None


def load(directory):
    """
    Read a solution directory written by `save`.

    :param directory: the directory.
    :return: a SavedSolution (spec, summary, profile, switching, costates; `.solve()`
        warm-starts a new solve from it).
    :raise SolutionFileError: when a file is missing or malformed (`path` names it).
    """
    directory = pathlib.Path(directory)
    for name in (SPEC_FILE, SUMMARY_FILE, PROFILE_FILE, COSTATES_FILE):
        if not (directory / name).is_file():
            raise SolutionFileError(directory / name, 'missing (not a solution directory?)')
    restart = _read_json(directory / COSTATES_FILE)
    if restart.get('format') != FORMAT:
        raise SolutionFileError(directory / COSTATES_FILE, f'not a {FORMAT} file')
    if restart.get('format_version', 0) > FORMAT_VERSION:
        raise SolutionFileError(directory / COSTATES_FILE,
                                f'format version {restart["format_version"]} is newer than '
                                f'{FORMAT_VERSION}')
    try:
        spec = spec_module.load(directory / SPEC_FILE)
    except spec_module.SpecError as error:
        raise SolutionFileError(directory / SPEC_FILE, str(error)) from None
    profile = read_csv(directory / PROFILE_FILE, PROFILE_UNITS)
    if SWITCHING_COLUMN in profile:
        profile.units[SWITCHING_COLUMN] = SWITCHING_UNITS[SWITCHING_COLUMN]
    switching = None
    if (directory / SWITCHING_FILE).is_file():
        switching = read_csv(directory / SWITCHING_FILE, SWITCHING_UNITS)
    return SavedSolution(directory, spec, _read_json(directory / SUMMARY_FILE), profile,
                         switching, restart)


def profile_thrust_arcs(profile):
    """
    Find the thrust arcs of a constant-thrust profile Table from its samples alone.

    An arc is a run of samples with throttle > 1/2; each end between two samples is refined
    to the zero of a cubic spline of the switching function S in K there (S changes sign at
    a switch), or put half-way when S does not (for example a smoothed throttle).

    :return: list of (K_start, K_end) [rad].
    """
    k, on = profile.k_rad, profile.throttle > 0.5
    spline = CubicSpline(k, profile[SWITCHING_COLUMN]) if SWITCHING_COLUMN in profile else None

    def switch(i):
        if spline is not None:
            roots = [r for r in spline.roots(extrapolate=False) if k[i] <= r <= k[i + 1]]
            if roots:
                return float(roots[0])
        return 0.5 * (k[i] + k[i + 1])
    edges = [switch(i) for i in np.flatnonzero(on[1:] != on[:-1])]
    bounds = ([k[0]] if on[0] else []) + edges + ([k[-1]] if on[-1] else [])
    return list(zip(bounds[0::2], bounds[1::2]))


def control_from_profile(saved, gap=1e-3):
    """
    Rebuild the control history of a saved solution from profile.csv alone.

    Power-limited: the RTN acceleration samples against time
    (`certificate.control_from_acceleration`). Constant thrust: thrust-force arcs
    (`certificate.control_from_thrust_arcs`) on the arcs of `profile_thrust_arcs`, the force
    T along the sampled acceleration direction, time and direction at the switches from
    cubic splines in K, and the mass left to the re-propagation.

    :param saved: a SavedSolution.
    :param gap: samples closer to a switch than this fraction of the sampling step are
        dropped from an arc (a near-double knot would make the quintic spline oscillate).
    :return: a certificate.ControlHistory flown to the final time of the profile.
    """
    profile, spec = saved.profile, saved.spec
    time_s, k = profile.time_s, profile.k_rad
    accel = profile.accel_rtn_m_s2
    if not saved.constant_thrust:
        return certificate.control_from_acceleration(time_s, accel, time_s[-1])
    direction = accel / np.linalg.norm(accel, axis=1)[:, None]
    time_of_k = CubicSpline(k, time_s)
    direction_of_k = CubicSpline(k, direction, axis=0)
    margin = gap * float(np.max(np.diff(k)))
    arcs = []
    for start, end in profile_thrust_arcs(profile):
        index = np.flatnonzero((k > start + margin) & (k < end - margin))
        if len(index) + 2 >= certificate.SPLINE_DEGREE + 1:
            times = np.concatenate([[time_of_k(start)], time_s[index], [time_of_k(end)]])
            unit = np.vstack([direction_of_k(start), direction[index], direction_of_k(end)])
        else:
            points = np.linspace(start, end, certificate.SPLINE_DEGREE + 1)
            times, unit = time_of_k(points), direction_of_k(points)
        unit = unit / np.linalg.norm(unit, axis=1)[:, None]
        arcs.append(certificate.ControlArc(times, spec.spacecraft.thrust_n * unit))
    craft = spec.spacecraft
    return certificate.control_from_thrust_arcs(arcs, time_s[-1], craft.exhaust_velocity_m_s,
                                                craft.mass_kg)


def certify_profile(saved):
    """
    Fly the control of profile.csv (`control_from_profile`) to the target of spec.yaml.

    The departure state is the first row of profile.csv, the target the spec's target orbit
    and the final true longitude the last K of the profile.

    :return: a certificate.Certificate (terminal element errors, longitude error, mass).
    """
    profile, spec = saved.profile, saved.spec
    units = spec.units
    initial = np.array([profile.p_m[0] / units.length_m, profile.ex[0], profile.ey[0],
                        profile.ix[0], profile.iy[0], profile.L_rad[0]])
    target = spec.target_orbit.mee(units.length_m / 1e3)[:5]
    return certificate.certify_control(control_from_profile(saved), units, initial, target,
                                       float(profile.k_rad[-1]))
