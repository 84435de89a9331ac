"""
Solution files: write a Solution to a directory, read it back, warm-start from it.

A solution directory holds (`save` writes, `load` reads; `file_names.SOLUTION_FILES` is the
list, which `solve --help` prints):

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
- `trajectory.oem`, `trajectory.oem.xml`, `trajectory.ocm` and `trajectory.ocm.xml`: the
  CCSDS orbit ephemeris and orbit comprehensive messages of the profile in KVN and XML
  (states, thrust arcs, acceleration and mass; see `ccsds` for the frame and the epoch
  convention).
- `costates.json`: the initial costates (canonical units, solver scaling) with the problem,
  the outcome of the solve and the canonical units, everything `lc.solve(spec,
  initial_costates=...)` needs to restart; with K_f and the time costate
  (`restart_costates`), the point a failed solve had reached, from which it resumes.

`save` writes the whole directory at once through a temporary sibling and renames
(`atomic.replace_directory`), so after a crash at any moment the directory is the previous
complete solution, absent, or the new one; `load` puts back a previous one left aside. The
module converts only between files and the objects of `lowthrust_core`: the numbers are
those of the solver. Replaying the control of profile.csv is `replay`.
"""

import json
import math
import pathlib

import numpy as np
import yaml

from . import atomic, ccsds, dynamics, file_names, spec as spec_module
from .file_names import COSTATES_FILE, PROFILE_FILE, SPEC_FILE, SUMMARY_FILE, SWITCHING_FILE
from .profile import Columns, SKY_COLUMNS

FORMAT = 'lowthrust-solution'
"""Name of the solution-directory format, written into costates.json."""
FORMAT_VERSION = 1
"""Version of the solution-directory format."""
PROFILE_STEP_DEG = 1.0
"""Sampling step of profile.csv [deg of K]: 360 samples per revolution, like the certificate."""
PENUMBRA_ROWS = {True: 20, False: 100}
"""Intervals of profile.csv rows across each penumbra, of a constant-thrust extremal (True)
and a power-limited one, whose acceleration falls with the shadow factor: the file alone
then rebuilds the control to 4e-8 and 4e-9 of the target elements (docs/validation.md,
"Solution files flown again")."""
SWITCHING_SAMPLES_PER_REVOLUTION = 360
"""Samples of switching.csv per revolution of K, uniform in s."""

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
SHADOW_COLUMN = 'shadow'
"""Extra profile.csv column of solutions with a shadow (`profile.SKY_COLUMNS`): its smoothed
factor nu, 1 in sunlight and 0 in the umbra."""
SWITCHING_UNITS = {'s_canonical': '1', 'k_rad': 'rad', 'revolutions': '1',
                   SWITCHING_COLUMN: 'TU/DU', 'throttle': '1'}
"""Columns of switching.csv: s, the regularised variable of the solver (dK/ds =
sqrt(S^2 + eps_S), s = 0 at departure), K, revolutions, S and the throttle."""
SKY_UNITS = SKY_COLUMNS
"""Extra profile.csv columns of a transfer with eclipses (`shadow`, the factor nu of the
thrust, 1 in sunlight) or an epoch (`epoch_utc_jd`, the UTC of each sample, Julian date)."""
COSTATE_NAMES = dynamics.COSTATE_NAMES + ('l_m',)
"""Names of the canonical costates, in the order of `Solution.costates`."""


class SolutionFileError(ValueError):
    """A solution directory that cannot be read; `path` is the file at fault."""

    def __init__(self, path, reason):
        super().__init__(f'{path}: {reason}')
        self.path = str(path)
        self.reason = reason


class Table(Columns):
    """
    Columns of a CSV file as numpy arrays, by name (`table.time_s` or `table['time_s']`).

    :ivar columns: dict name -> (n,) float array, in file order.
    :ivar units: dict name -> unit of that column.
    """

    def __init__(self, columns, units):
        self.columns = columns
        self.units = units

    def __getitem__(self, name):
        return self.columns[name]

    def __contains__(self, name):
        return name in self.columns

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

    def warm_start(self, spec):
        """
        Return the initial costates a solve of `spec` starts from (`solver.solve`).

        The saved `restart_costates` (costates, then K_f and the time costate: the point a
        failed solve had reached) when `spec` frees the same end quantities as the saved
        spec, else the costates alone. A constant-thrust solve stopped before its first
        constant-thrust step (6 costates, or 7 with l_m = 0: the power-limited solution the
        constant-thrust stages start from) gives its six power-limited costates, from which
        the power-limited stage restarts and the constant-thrust stages follow; None (a
        start from zero costates) when `spec` frees both the range and the final longitude,
        whose path starts from zero costates only (`solver.solve`). None too when such a
        spec fixes the flight time and the failed solve stopped at a point without a time
        costate: a step of its path (the blend over the power-limited guide's range, the
        fastest transfer), not a point of its end conditions, which a warm start with nine
        values is taken for.
        """
        restart = self.restart.get('restart_costates')
        count = len(dynamics.COSTATE_NAMES)
        free_end = spec.angular_range == 'free' == spec.final_longitude
        if spec.problem != 'power_limited':
            if len(self.costates) == count or self.costates[count] == 0.0:
                return None if free_end else self.costates[:count]
            if (free_end and spec.time_of_flight_days is not None and not self.converged
                    and self.restart.get('time_costate', 0.0) is None):
                return None
        if restart is None or _end_unknowns(spec) != _end_unknowns(self.spec):
            return self.costates
        return np.array(restart, dtype=float)

    def resume(self, spec):
        """
        Return where the saved point of a stopped solve of `spec` was, or None.

        {'stage': the stage that was running when it was stopped, 'smoothing': the throttle
        smoothing eps the point was at} (`solver.solve`'s `resume`), for a solve of the
        saved problem with the same end unknowns, stopped from outside at a smoothed
        constant-thrust point; None for a converged solve (a neighbour), another problem,
        or a directory saved before costates.json recorded them.
        """
        stage, smoothing = self.restart.get('stopped_in'), self.restart.get('smoothing')
        if (self.converged or stage is None or smoothing is None
                or spec.problem != self.spec.problem
                or _end_unknowns(spec) != _end_unknowns(self.spec)):
            return None
        return {'stage': stage, 'smoothing': float(smoothing)}


def _end_unknowns(spec):
    """Unknowns past the costates of a spec: (K_f of a free range, l_t of a fixed time)."""
    return spec.angular_range == 'free', spec.time_of_flight_days is not None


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


def profile_longitudes(trajectory, k):
    """
    Return the longitudes K [rad] of profile.csv: k, and PENUMBRA_ROWS across each penumbra.

    :param trajectory: a `contract.Extremal`.
    :param k: the uniform grid [rad] (`Solution.longitudes`).
    """
    penumbrae = trajectory.penumbrae()
    if not penumbrae:
        return k
    rows = PENUMBRA_ROWS[trajectory.thrust_arcs() is not None]
    return np.union1d(k, np.concatenate([np.linspace(k_in, k_out, rows + 1)
                                         for k_in, k_out in penumbrae]))


def profile_columns(solution, step_deg=PROFILE_STEP_DEG):
    """
    Sample a Solution uniformly in K for profile.csv, and densely across each penumbra.

    Across a penumbra, minutes long, the shadow factor goes from 1 to 0 and the thrust
    direction turns: each passage adds PENUMBRA_ROWS intervals of rows
    (`profile_longitudes`), so that the file alone rebuilds the control there
    (`replay.control_from_profile`).

    :param solution: a Solution.
    :param step_deg: largest step between samples [deg of K].
    :return: dict column name -> (n,) array, the columns of PROFILE_UNITS (and
        SWITCHING_COLUMN for constant thrust), in file order.
    """
    k = profile_longitudes(solution.trajectory, solution.longitudes(step_deg))
    samples = solution.trajectory.sample(k)  # once: the profile and S come from the same run
    history = solution.trajectory.profile_of(samples)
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
    if 'switching' in samples:  # an extremal with a switching function (constant thrust)
        columns[SWITCHING_COLUMN] = samples['switching']
    for name in SKY_UNITS:  # the shadow factor, the UTC epoch: of transfers that have them
        if name in history.columns:
            columns[name] = history.columns[name]
    return columns


def switching_columns(solution, samples_per_revolution=SWITCHING_SAMPLES_PER_REVOLUTION):
    """
    Sample S uniformly in the regularised variable s for switching.csv (fuel-optimal only).

    :return: dict column name -> (n,) array in the order of SWITCHING_UNITS, or None when the
        solution has no regularised variable (power-limited, minimum-time).
    """
    geometry = solution.trajectory.geometry  # the range flown (a free range's optimised one)
    revolutions = (geometry.kf - geometry.k0) / (2.0 * math.pi)
    count = max(2, int(math.ceil(samples_per_revolution * revolutions)) + 1)
    samples = solution.trajectory.sample_in_s(count)
    if samples is None:
        return None
    k0 = geometry.k0
    return {'s_canonical': samples['s'], 'k_rad': samples['k'],
            'revolutions': (samples['k'] - k0) / (2.0 * math.pi),
            SWITCHING_COLUMN: samples['switching'], 'throttle': samples['throttle']}


def restart_record(solution):
    """
    Return the dict of costates.json: costates and what a restart needs to use them.

    The costates are canonical (units below) in the solver's scaling (sigma = T c, see
    `dynamics.power_limited_hamiltonian`); 6 for power_limited, 7 (with l_m) otherwise.
    `restart_costates` follows them with K_f [rad] (a free range) and the time costate (a
    fixed time): `Solution.restart_costates`, for a failed solve those of the last point
    it reached (a constant-thrust solve stopped in its power-limited stages: 6 costates).
    `smoothing` is the throttle smoothing of that point and `stopped_in` the stage that was
    running when the solve was stopped: what `SavedSolution.resume` gives a resume.
    """
    units = solution.spec.units
    geometry = solution.trajectory.geometry
    costates = [float(c) for c in solution.costates]
    time_costate = solution.trajectory.time_costate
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
        'time_costate': None if time_costate is None else float(time_costate),
        'restart_costates': [float(c) for c in solution.restart_costates()],
        'smoothing': solution.trajectory.smoothing,
        'stopped_in': solution.stats.get('stopped_in'),
        'canonical_units': {'length_m': units.length_m, 'time_s': units.time_s,
                            'mass_kg': units.mass_kg, 'mu_m3_s2': units.mu_m3_s2},
        'solver': dict(solution.spec.solver),
        'restart': 'lowthrust_core.solve(spec, initial_costates=restart_costates) resumes '
                   '(solve --warm-start DIR): 6 costates restart the power-limited '
                   'continuation from them, 7 are corrected by Newton on the final '
                   'constant-thrust problem, 7 followed by K_f and the time costate continue '
                   'the end conditions from there (a stopped solve: from the stage stopped_in '
                   'at the smoothing of the point)',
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
        try:
            header = stream.readline().strip().split(',')
            values = np.loadtxt(stream, delimiter=',', ndmin=2)
        except (ValueError, UnicodeDecodeError) as error:
            raise SolutionFileError(path, f'malformed values: {error}') from None
    missing = [name for name in units if name not in header]
    if missing:
        raise SolutionFileError(path, 'missing columns: ' + ', '.join(missing))
    if values.shape[1] != len(header):
        raise SolutionFileError(path, f'{values.shape[1]} values per row for '
                                      f'{len(header)} columns')
    columns = {name: values[:, i].copy() for i, name in enumerate(header)}
    return Table(columns, {name: units.get(name) for name in header})


def save(solution, directory, summary=None, step_deg=PROFILE_STEP_DEG,
         epoch=ccsds.DEFAULT_EPOCH):
    """
    Write a Solution into a solution directory, replacing it whole (crash-safe).

    Every file is formatted first, then written into a temporary sibling directory that
    replaces `directory` by renames (`atomic.replace_directory`): after a crash at any
    moment `directory` is the previous complete solution, absent, or the new one (a
    previous one left aside is put back by `load`).

    :param solution: a Solution, converged or not.
    :param directory: the directory to write (created with its parents if needed); an
        existing one must be empty or a solution directory, and is replaced with everything
        in it (figures included).
    :param summary: `solution.summary()` if already computed (it is computed otherwise).
    :param step_deg: sampling step of profile.csv [deg of K].
    :param epoch: departure epoch of the CCSDS messages (datetime, TT; see `ccsds`).
    :return: the directory as a pathlib.Path.
    :raise SolutionFileError: when `directory` holds other files than a solution's.
    """
    directory = pathlib.Path(directory)
    atomic.restore_directory(directory)
    if directory.exists() and directory.resolve() == pathlib.Path.cwd().resolve():
        raise SolutionFileError(directory, 'is the current folder, which cannot be replaced; '
                                           'save from another folder')
    if directory.exists() and any(directory.iterdir()) \
            and not (directory / COSTATES_FILE).is_file():
        raise SolutionFileError(directory, 'exists and is not a solution directory (no '
                                           f'{COSTATES_FILE}); not replaced')
    texts = solution_texts(solution, summary, step_deg, epoch)

    def fill(staging):
        for name, text in texts:
            atomic.write_atomic(staging / name, text)
    atomic.replace_directory(directory, fill)
    return directory


def departure_epoch(spec, epoch):
    """Return the CCSDS departure epoch [TT]: the spec's epoch_utc unless another is given."""
    if epoch is ccsds.DEFAULT_EPOCH and spec.epoch_utc is not None:
        return spec_module.epoch_tt(spec.epoch_utc)
    return epoch


def solution_texts(solution, summary=None, step_deg=PROFILE_STEP_DEG,
                   epoch=ccsds.DEFAULT_EPOCH):
    """Return [(file name, text)] of a solution directory in the order of SOLUTION_FILES."""
    summary = json_ready(solution.summary() if summary is None else summary)
    profile = profile_columns(solution, step_deg)
    texts = {
        SPEC_FILE: yaml.safe_dump(json_ready(solution.spec.as_dict()), sort_keys=False),
        SUMMARY_FILE: json.dumps(summary, indent=1, allow_nan=False) + '\n',
        PROFILE_FILE: format_csv(profile),
        **dict(ccsds.message_texts(solution.spec, summary, profile,
                                   departure_epoch(solution.spec, epoch))),
        COSTATES_FILE: json.dumps(json_ready(restart_record(solution)), indent=1,
                                  allow_nan=False) + '\n',
    }
    switching = switching_columns(solution)
    if switching is not None:
        texts[SWITCHING_FILE] = format_csv(switching)
    return [(name, texts[name]) for name, _ in file_names.SOLUTION_FILES if name in texts]


def _read_json(path):
    try:
        with open(path, encoding='utf-8') as stream:
            value = json.load(stream)
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise SolutionFileError(path, f'not valid JSON: {error}') from None
    if not isinstance(value, dict):
        raise SolutionFileError(path, f'not a JSON object but {type(value).__name__}')
    return value


def load(directory):
    """
    Read a solution directory written by `save`.

    :param directory: the directory.
    :return: a SavedSolution (spec, summary, profile, switching, costates; a new solve
        warm-starts with `solver.solve(saved.spec, initial_costates=saved.costates)`).
    :raise SolutionFileError: when a file is missing or malformed (`path` names it).
    """
    directory = pathlib.Path(directory)
    atomic.restore_directory(directory)
    for name in (SPEC_FILE, SUMMARY_FILE, PROFILE_FILE, COSTATES_FILE):
        if not (directory / name).is_file():
            raise SolutionFileError(directory / name, 'missing (not a solution directory?)')
    restart = _read_json(directory / COSTATES_FILE)
    if restart.get('format') != FORMAT:
        raise SolutionFileError(directory / COSTATES_FILE, f'not a {FORMAT} file')
    version, costates = restart.get('format_version', 0), restart.get('costates')
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise SolutionFileError(directory / COSTATES_FILE,
                                f'format version {version!r} is not {FORMAT_VERSION} or older')
    if not isinstance(costates, list) or len(costates) not in (6, 7) or not all(
            isinstance(c, (int, float)) and not isinstance(c, bool) for c in costates):
        raise SolutionFileError(directory / COSTATES_FILE, 'costates: not a list of 6 or 7 '
                                                           'numbers')
    try:
        spec = spec_module.load(directory / SPEC_FILE)
    except spec_module.SpecError as error:
        raise SolutionFileError(directory / SPEC_FILE,
                                str(error) if error.field else error.reason) from None
    profile = read_csv(directory / PROFILE_FILE, PROFILE_UNITS)
    if SWITCHING_COLUMN in profile:
        profile.units[SWITCHING_COLUMN] = SWITCHING_UNITS[SWITCHING_COLUMN]
    for name in SKY_UNITS:
        if name in profile:
            profile.units[name] = SKY_UNITS[name]
    switching = None
    if (directory / SWITCHING_FILE).is_file():
        switching = read_csv(directory / SWITCHING_FILE, SWITCHING_UNITS)
    return SavedSolution(directory, spec, _read_json(directory / SUMMARY_FILE), profile,
                         switching, restart)


def export_messages(saved, epoch=ccsds.DEFAULT_EPOCH):
    """
    Write the CCSDS OEM and OCM of a saved solution into its directory (`ccsds`).

    :param saved: a SavedSolution.
    :param epoch: departure epoch (datetime, TT).
    :return: the paths written.
    """
    paths = []
    for name, text in ccsds.message_texts(saved.spec, saved.summary, saved.profile,
                                          departure_epoch(saved.spec, epoch)):
        atomic.write_atomic(saved.directory / name, text)
        paths.append(saved.directory / name)
    return paths
