"""
The node's parameters: the transfer schema of lowthrust_core as typed ROS 2 parameters.

Every key of the transfer YAML schema (`lowthrust_core.spec`) is one parameter of the same
dotted name (`initial_orbit.perigee_altitude_km`), typed, with a descriptor that states the
unit and, where the schema has one, the range. The node adds three parameters of its own:
`request_id`, `sample_step_deg` and `trajectory_frame_id` (NODE_PARAMETERS).

Defaults come from the installed `config/optimiser.yaml` (the default transfer, one copy)
and, for `solver.*`, from `lowthrust_core.spec.SOLVER_DEFAULTS`. Keys that the schema makes
optional and that neither the defaults nor the params file give (the orbit form not used,
`spacecraft.power_w`) are not declared at all: a statically typed ROS parameter can be
neither unset nor read while uninitialised, so the params file chooses the orbit form once.
"""

from dataclasses import dataclass
import os

from lowthrust_core import limits as core_limits, spec as core_spec
from lowthrust_ros import PACKAGE
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.parameter import Parameter
import yaml

DEFAULT_PARAMS_FILE = 'optimiser.yaml'
SAMPLE_STEP_RANGE_DEG = (0.01, 90.0)
"""Allowed sampling steps of the published profiles [deg of auxiliary longitude]."""


@dataclass(frozen=True)
class ParameterSpec:
    """
    One declared parameter.

    :ivar name: dotted name, the YAML schema path for transfer keys.
    :ivar value_type: Python type of the value (float, int, str).
    :ivar description: meaning and unit.
    :ivar limits: (low, high) for numbers, a tuple of choices for strings, or None.
    :ivar transfer: True for keys of the transfer schema (passed to lowthrust_core.parse).

    """

    name: str
    value_type: type
    description: str
    limits: tuple = None
    transfer: bool = True

    @property
    def ros_type(self):
        """Return the rclpy Parameter.Type of the value."""
        return {float: Parameter.Type.DOUBLE, int: Parameter.Type.INTEGER,
                str: Parameter.Type.STRING, bool: Parameter.Type.BOOL}[self.value_type]

    def descriptor(self):
        """Build the ParameterDescriptor: type, description, range or choices."""
        descriptor = ParameterDescriptor(name=self.name, type=self.ros_type.value,
                                         description=self.description)
        if self.limits and self.value_type is float:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(self.limits[0]), to_value=float(self.limits[1]), step=0.0)]
        elif self.limits and self.value_type is int:
            descriptor.integer_range = [IntegerRange(
                from_value=int(self.limits[0]), to_value=int(self.limits[1]), step=1)]
        elif self.limits and self.value_type is str:
            descriptor.additional_constraints = 'one of: ' + ', '.join(self.limits)
        return descriptor


_ORBIT_DESCRIPTIONS = {
    'perigee_altitude_km': ('perigee altitude above the central body [km], >= 0', None),
    'apogee_altitude_km': ('apogee altitude above the central body [km], >= the perigee '
                           'altitude', None),
    'semi_major_axis_km': ('semi-major axis [km] (with eccentricity, instead of the '
                           'altitudes)', None),
    'eccentricity': ('eccentricity [1], in [0, 1) (with semi_major_axis_km)', (0.0, 1.0)),
    'inclination_deg': ('inclination to the equator [deg], in [0, 180)', (0.0, 180.0)),
    'raan_deg': ('right ascension of the ascending node [deg]', None),
    'arg_perigee_deg': ('argument of perigee [deg]', None),
    'true_longitude_deg': ('true longitude at departure [deg] (raan + argument of perigee + '
                           'true anomaly)', None),
}

_SOLVER_DESCRIPTIONS = {
    'integrator_tolerance': 'Taylor integrator tolerance [1]',
    'residual_tolerance': 'terminal-condition tolerance at the end of the continuation '
                          '[canonical units]',
    'corrector_tolerance': 'Newton corrector tolerance along the continuation '
                           '[canonical units]',
    'initial_step': 'first continuation step in tau [1]',
    'min_step': 'smallest continuation step before the solve stalls [1]',
    'max_newton_iterations': 'Newton iterations per continuation step [1]',
    'time_budget_s': 'wall-clock budget of one solve [s]',
    'smoothing_function': 'smoothing of the bang-bang throttle (constant thrust)',
    'smoothing': 'smoothing width of the throttle switch in the first constant-thrust '
                 'stage [1]',
    'final_smoothing': 'smoothing width reached in the last constant-thrust stage [1]',
    'eps_s': 'regularisation of the switching function near zero [canonical units]',
    'eclipse_smoothing': 'half-width of the shadow edge reached in the last eclipse stage '
                         '[apparent solar radii]',
}


def _transfer_parameters():
    rows = [
        ParameterSpec('name', str, 'name of the transfer, echoed in the summary'),
        ParameterSpec('problem', str, 'optimal control problem', tuple(core_spec.PROBLEMS)),
        ParameterSpec('revolutions', float, 'angular range of the transfer dK / 2 pi [rev] '
                      '(the guess when angular_range is free)',
                      (core_limits.MIN_REVOLUTIONS, core_limits.MAX_REVOLUTIONS)),
        ParameterSpec('final_longitude', str, 'arrival true longitude: fixed (L0 + 360 deg x '
                      'revolutions) or free', core_spec.END_CHOICES),
        ParameterSpec('angular_range', str, "range of K: fixed (the paper's) or free",
                      core_spec.END_CHOICES),
        ParameterSpec('time_of_flight_days', float, 'fixed flight time [days], > 0 (optional: '
                      'absent, the flight time is free and optimal)'),
        ParameterSpec('central_body.mu_km3_s2', float,
                      'gravitational parameter of the central body [km^3/s^2], > 0'),
        ParameterSpec('central_body.radius_km', float,
                      'radius of the central body [km], > 0 (altitudes are above it)'),
        ParameterSpec('central_body.j2', float, 'zonal J2 of the central body [1], in [0, '
                      f'{core_spec.J2_LIMIT:g}] (0: Keplerian; the Earth 1.08262668e-3)',
                      (0.0, core_spec.J2_LIMIT)),
        ParameterSpec('central_body.j2_radius_km', float,
                      'reference radius of J2 [km], > 0 (the Earth 6378.137)'),
        ParameterSpec('epoch_utc', str, 'departure epoch, ISO 8601 UTC (2027-03-20T12:00:00); '
                      'required by third_body and eclipses (frame EME2000, dynamics in TDB)'),
        ParameterSpec('third_body.sun', bool, "the Sun's gravity (third body), default false"),
        ParameterSpec('third_body.moon', bool, "the Moon's gravity (third body), default false"),
        ParameterSpec('eclipses', str, "the Earth's shadow cuts the thrust: none or conical "
                      '(cylindrical is refused: its sharpening stalls)', core_spec.ECLIPSE_MODELS),
    ]
    for orbit, with_longitude in (('initial_orbit', True), ('target_orbit', False)):
        which = 'departure' if with_longitude else 'target'
        for key in core_spec.ORBIT_KEYS:
            if key == 'true_longitude_deg' and not with_longitude:
                continue
            text, limits = _ORBIT_DESCRIPTIONS.get(key, (key, None))
            rows.append(ParameterSpec(f'{orbit}.{key}', float, f'{which} orbit: {text}',
                                      limits))
    rows += [
        ParameterSpec('spacecraft.mass_kg', float, 'initial mass [kg], > 0'),
        ParameterSpec('spacecraft.thrust_n', float, 'maximum thrust [N], > 0'),
        ParameterSpec('spacecraft.isp_s', float, 'specific impulse [s], > 0 (g0 = 9.80665)'),
        ParameterSpec('spacecraft.power_w', float, 'jet power [W], > 0 (optional)'),
    ]
    for key, default in core_spec.SOLVER_DEFAULTS.items():
        rows.append(ParameterSpec(f'solver.{key}', type(default),
                                  'solver: ' + _SOLVER_DESCRIPTIONS.get(
                                      key, f'{key} [see lowthrust_core.spec.SOLVER_DEFAULTS]'),
                                  tuple(core_spec.SOLVER_LIMITS.get(key, ())) or None))
    return tuple(rows)


TRANSFER_PARAMETERS = _transfer_parameters()
"""The transfer schema as parameters, in declaration order."""

NODE_PARAMETERS = (
    ParameterSpec('request_id', str, 'identifier of the request the transfer parameters '
                  'describe; set it with them; ~/optimise refuses an empty id or one already '
                  'solved', transfer=False),
    ParameterSpec('sample_step_deg', float, 'sampling of the published profiles: one sample '
                  'every this many degrees of auxiliary longitude K [deg]',
                  SAMPLE_STEP_RANGE_DEG, transfer=False),
    ParameterSpec('trajectory_frame_id', str, 'frame id of ~/trajectory: the inertial frame '
                  'of the elements (Earth equator and equinox, origin at the centre)',
                  transfer=False),
)

ALL_PARAMETERS = TRANSFER_PARAMETERS + NODE_PARAMETERS
BY_NAME = {row.name: row for row in ALL_PARAMETERS}

_ORBIT_FORMS = (('semi_major_axis_km', 'eccentricity'),
                ('perigee_altitude_km', 'apogee_altitude_km'))


def flatten(data, prefix=''):
    """Flatten nested mappings to dotted keys: {'a': {'b': 1}} -> {'a.b': 1}."""
    flat = {}
    for key, value in data.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, dict):
            flat.update(flatten(value, name))
        else:
            flat[name] = value
    return flat


def default_params_file():
    """Locate the installed config/optimiser.yaml (the source tree's when not installed)."""
    try:
        from ament_index_python.packages import get_package_share_directory
        share = get_package_share_directory(PACKAGE)
        path = os.path.join(share, 'config', DEFAULT_PARAMS_FILE)
        if os.path.exists(path):
            return path
    except (ImportError, LookupError, OSError, ValueError):
        pass
    return os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                        'config', DEFAULT_PARAMS_FILE)


def params_files(argv):
    """Return the `--params-file` paths among the ROS arguments of a command line."""
    paths, in_ros_args = [], False
    for index, arg in enumerate(argv):
        if arg == '--ros-args':
            in_ros_args = True
        elif arg == '--':
            in_ros_args = False
        elif in_ros_args and arg == '--params-file' and index + 1 < len(argv):
            paths.append(argv[index + 1])
    return paths


def read_params_file(path):
    """Read the parameters of a ROS params file (keys `/**`, node names) into a flat dict."""
    with open(path, encoding='utf-8') as stream:
        data = yaml.safe_load(stream) or {}
    flat = {}
    for section in data.values():
        if isinstance(section, dict) and isinstance(section.get('ros__parameters'), dict):
            flat.update(flatten(section['ros__parameters']))
    return flat


def defaults(path=None):
    """Return the default values: SOLVER_DEFAULTS, then the default params file, typed."""
    values = {f'solver.{key}': value for key, value in core_spec.SOLVER_DEFAULTS.items()}
    if path is None:
        path = default_params_file()
    if os.path.exists(path):
        values.update(read_params_file(path))
    typed = {}
    for name, value in values.items():
        row = BY_NAME.get(name)
        if row is not None and value is not None:
            typed[name] = row.value_type(value) if row.value_type is float and isinstance(
                value, int) and not isinstance(value, bool) else value
    return typed


def declare(node, default_values):
    """
    Declare ALL_PARAMETERS on `node`; return the names declared.

    A value given by the params file (a parameter override) wins over `default_values`.
    Rows without any value are left undeclared, and an orbit given in the params file by
    semi-major axis and eccentricity does not receive the default altitudes.

    :param node: the rclpy Node.
    :param default_values: flat dict of defaults (see `defaults`).
    :raises: rclpy exceptions for an override of the wrong type or out of range.
    """
    declared = []

    def declare_one(row, default):
        if default is None:
            node.declare_parameter(row.name, row.ros_type, row.descriptor())
            if node.get_parameter_or(row.name).type_ == Parameter.Type.NOT_SET:
                node.undeclare_parameter(row.name)
                return False
        else:
            node.declare_parameter(row.name, default, row.descriptor())
        declared.append(row.name)
        return True

    orbit_rows = {}
    for row in ALL_PARAMETERS:
        section, _, key = row.name.rpartition('.')
        if section.endswith('_orbit') and any(key in form for form in _ORBIT_FORMS):
            orbit_rows.setdefault(section, []).append(row)
            continue
        declare_one(row, default_values.get(row.name))
    for section, rows in orbit_rows.items():
        by_key = {row.name.rpartition('.')[2]: row for row in rows}
        axis_given = [declare_one(by_key[key], None) for key in _ORBIT_FORMS[0]]
        for key in _ORBIT_FORMS[1]:
            default = None if any(axis_given) else default_values.get(by_key[key].name)
            declare_one(by_key[key], default)
    return declared
