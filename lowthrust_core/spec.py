"""
Transfer specifications: the YAML schema shared by the CLI and the ROS node, validated.

Schema (SI, km and degrees; every unit is in the key's name):

    name: seed-om-20rev
    problem: power_limited        # power_limited | fuel_optimal | min_time
    revolutions: 20               # angular range dK / 2 pi (arrival at L0 + 360 deg x this;
                                  # with both ends free a guess, optional: the solver's pick)
    final_longitude: fixed        # fixed | free (optional: arrive anywhere on the target orbit)
    angular_range: fixed          # fixed | free (optional: K_f free, the physical problem)
    time_of_flight_days: 120      # optional: a fixed flight time (absent: free, optimal)
    central_body: {mu_km3_s2: 398600.44, radius_km: 6371.0,   # j2 optional (default 0)
                   j2: 1.08262668e-3, j2_radius_km: 6378.137}
    initial_orbit: {perigee_altitude_km: 10000, apogee_altitude_km: 60000,
                    inclination_deg: 30, raan_deg: 0, arg_perigee_deg: 0,
                    true_longitude_deg: 150}
    target_orbit:  {perigee_altitude_km: 35793, apogee_altitude_km: 35793,
                    inclination_deg: 0, raan_deg: 0, arg_perigee_deg: 0}
    spacecraft: {mass_kg: 1000, thrust_n: 0.29, isp_s: 1800}   # power_w optional
    epoch_utc: 2027-03-20T12:00:00   # departure epoch, ISO 8601 UTC (required by the sky)
    third_body: {sun: false, moon: false}   # optional: the Sun's and the Moon's gravity
    eclipses: none                # none | conical (cylindrical: refused, `_sky`)
    solver: {}                    # optional, see SOLVER_DEFAULTS

The elements are referred to the mean equator and equinox of J2000 (EME2000); the dynamics
run in TDB, the epoch is given in UTC and converted once (`epoch_tdb_jd`).

An orbit may instead give `semi_major_axis_km` and `eccentricity`. Every error is a
`SpecError` whose `field` is the dotted path of the offending key.
"""

from dataclasses import dataclass, field, replace
import datetime
import math
import re

import erfa
import numpy as np
import yaml

from . import elements, ephemeris, epochs, forces, problems, shadow, third_body
from .limits import MAX_REVOLUTIONS, MIN_REVOLUTIONS
from .units import CanonicalUnits, G0_M_S2

PROBLEMS = tuple(problems.REGISTRY)
J2_LIMIT = 0.1
"""Largest accepted J2 (the giant planets have about 0.015; the Earth 1.08e-3)."""
J2_RADIUS_KM = 6378.137
"""Default reference radius of J2 [km]: the Earth's equatorial radius (WGS 84, EGM96)."""
MIN_MASS_KG = 1e-3
"""Smallest spacecraft mass accepted [kg] (a chip-sized probe is a few grams); the mass is
the canonical mass unit, and at 5e-324 kg the unit of force underflows to zero
(ZeroDivisionError in the costate scale)."""
MU_LIMITS_KM3_S2 = (1e-3, 1e12)
"""Range of the central body's GM [km^3/s^2] (a small moon to beyond the Sun's 1.3e11); at
1e-300 or 1e300 the canonical units overflow (ZeroDivisionError in the solver)."""
MAX_BODY_RADIUS_KM = 1e7
"""Largest central body radius [km] (the Sun's is 6.96e5)."""
MAX_ORBIT_RADIUS_KM = 1e9
"""Largest apogee radius of an orbit [km] (6.7 au); at 1e300 km the integrator overflows."""
GEO_RADIUS_KM = 6371.0 + 35793.0
"""The solver's length unit [km] (Petukhov 2019), whatever the request."""

SOLVER_DEFAULTS = {
    'integrator_tolerance': 1e-14,
    'residual_tolerance': 1e-10,
    'corrector_tolerance': 1e-7,
    'initial_step': 0.25,
    'min_step': 1e-4,
    'max_newton_iterations': 8,
    'time_budget_s': 600.0,
    'smoothing_function': 'atan',
    'smoothing': 1e-5,
    'final_smoothing': 1e-9,
    'eps_s': 1e-10,
    'homotopy': 'hamiltonian',
    'eclipse_smoothing': 0.005,
}
"""Numerical settings (dimensionless, canonical units; time_budget_s in wall-clock seconds)."""

SOLVER_LIMITS = {
    'integrator_tolerance': (1e-16, 1e-6),
    'residual_tolerance': (1e-14, 1e-3),
    'corrector_tolerance': (1e-14, 1e-2),
    'initial_step': (1e-6, 1.0),
    'min_step': (1e-12, 1.0),
    'max_newton_iterations': (1, 100),
    'time_budget_s': (0.1, 7 * 86400.0),
    'smoothing_function': ('atan', 'rational', 'logistic', 'tanh'),
    'smoothing': (1e-12, 1.0),
    'final_smoothing': (1e-12, 1.0),
    'eps_s': (1e-20, 1e-4),
    'homotopy': ('hamiltonian', 'petukhov_eq30'),
    'eclipse_smoothing': (shadow.MIN_SMOOTHING, 10.0),
}
for _model in (third_body.Sun, third_body.Moon, shadow.Cylindrical, shadow.Conical):
    forces.register(_model)  # the forces third_body and eclipses switch on (forces.active)
ECLIPSE_MODELS = ('none', 'cylindrical', 'conical')
"""Values of `eclipses`: no shadow, the cylindrical or the conical shadow of the Earth."""
THIRD_BODIES = ('sun', 'moon')
"""Keys of `third_body`."""


class SpecError(ValueError):
    """An invalid transfer specification; `field` is the dotted key that is wrong."""

    def __init__(self, field_name, reason):
        super().__init__(f'{field_name}: {reason}')
        self.field = field_name
        self.reason = reason


@dataclass(frozen=True)
class Orbit:
    """A Keplerian orbit: semi-major axis [km], eccentricity, angles [deg]."""

    semi_major_axis_km: float
    eccentricity: float
    inclination_deg: float
    raan_deg: float
    arg_perigee_deg: float
    true_longitude_deg: float = 0.0

    def mee(self, length_unit_km):
        """Return the modified equinoctial elements (p [length unit], ex, ey, ix, iy, L [rad])."""
        raan, argp = math.radians(self.raan_deg), math.radians(self.arg_perigee_deg)
        nu = math.radians(self.true_longitude_deg) - raan - argp
        return elements.classical_to_mee(
            self.semi_major_axis_km / length_unit_km, self.eccentricity,
            math.radians(self.inclination_deg), raan, argp, nu)


@dataclass(frozen=True)
class Spacecraft:
    """Initial mass [kg], thrust [N], specific impulse [s], jet power [W] (None if not given)."""

    mass_kg: float
    thrust_n: float = None
    isp_s: float = None
    power_w: float = None

    @property
    def exhaust_velocity_m_s(self):
        """Exhaust velocity c = Isp g0 [m/s], None without an Isp."""
        return None if self.isp_s is None else self.isp_s * G0_M_S2

    @property
    def jet_power_w(self):
        """Jet power [W]: power_w if given, else T c / 2, else None."""
        if self.power_w is not None:
            return self.power_w
        if self.thrust_n is not None and self.isp_s is not None:
            return 0.5 * self.thrust_n * self.exhaust_velocity_m_s
        return None


@dataclass(frozen=True)
class TransferSpec:
    """A validated transfer request (see the module docstring for the schema)."""

    name: str
    problem: str
    revolutions: float
    mu_km3_s2: float
    body_radius_km: float
    initial_orbit: Orbit
    target_orbit: Orbit
    spacecraft: Spacecraft
    solver: dict = field(default_factory=lambda: dict(SOLVER_DEFAULTS))
    j2: float = 0.0
    j2_radius_km: float = J2_RADIUS_KM
    final_longitude: str = 'fixed'
    angular_range: str = 'fixed'
    time_of_flight_days: float = None
    epoch_utc: str = None
    third_body: tuple = ()
    eclipses: str = 'none'

    @property
    def time_dependent(self):
        """Tell whether a force of the spec depends on time (a third body or the shadow)."""
        return bool(self.third_body) or self.eclipses != 'none'

    @property
    def epoch_tdb_jd(self):
        """Return the departure epoch as a TDB Julian date [days], None without an epoch."""
        return None if self.epoch_utc is None else epoch_tdb_jd(self.epoch_utc)

    @property
    def units(self):
        """Canonical units of this transfer (length = GEO radius, mu = 1, mass = m0)."""
        return CanonicalUnits(GEO_RADIUS_KM * 1e3, self.mu_km3_s2 * 1e9, self.spacecraft.mass_kg)

    @property
    def paper_end_conditions(self):
        """Tell whether the end is Petukhov's: fixed K range, L_K(K_f) = 0, free flight time."""
        return (self.final_longitude == 'fixed' == self.angular_range
                and self.time_of_flight_days is None)

    @property
    def coplanar(self):
        """Tell whether both orbits are equatorial (the out-of-plane problem is trivial)."""
        return self.initial_orbit.inclination_deg == 0.0 == self.target_orbit.inclination_deg

    def with_fixed_range(self, revolutions):
        """Return a copy over the fixed angular range `revolutions` [revolutions]."""
        return replace(self, revolutions=float(revolutions), angular_range='fixed')

    def with_solver(self, **settings):
        """Return a copy with some solver settings replaced (validated)."""
        solver = dict(self.solver)
        solver.update(settings)
        return replace(self, solver=_solver_settings(solver, 'solver'))

    def as_dict(self):
        """Return the specification as a dict in the YAML schema (round-trips through parse)."""
        def orbit(o, with_longitude):
            d = {'semi_major_axis_km': o.semi_major_axis_km, 'eccentricity': o.eccentricity,
                 'inclination_deg': o.inclination_deg, 'raan_deg': o.raan_deg,
                 'arg_perigee_deg': o.arg_perigee_deg}
            if with_longitude:
                d['true_longitude_deg'] = o.true_longitude_deg
            return d
        craft = {k: v for k, v in vars(self.spacecraft).items() if v is not None}
        timed = ({} if self.time_of_flight_days is None
                 else {'time_of_flight_days': self.time_of_flight_days})
        sky = {}
        if self.epoch_utc is not None:
            sky['epoch_utc'] = self.epoch_utc
        if self.third_body:
            sky['third_body'] = {body: body in self.third_body for body in THIRD_BODIES}
        if self.eclipses != 'none':
            sky['eclipses'] = self.eclipses
        return {'name': self.name, 'problem': self.problem, 'revolutions': self.revolutions,
                'final_longitude': self.final_longitude, 'angular_range': self.angular_range,
                **timed,
                'central_body': {'mu_km3_s2': self.mu_km3_s2, 'radius_km': self.body_radius_km,
                                 'j2': self.j2, 'j2_radius_km': self.j2_radius_km},
                'initial_orbit': orbit(self.initial_orbit, True),
                'target_orbit': orbit(self.target_orbit, False),
                'spacecraft': craft, **sky, 'solver': dict(self.solver)}


def _number(value, name, low=None, high=None, low_open=False, high_open=False):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise SpecError(name, f'must be a number, got {value!r}')
    try:
        value = float(value)
    except OverflowError:  # an integer beyond the range of a float
        raise SpecError(name, f'must be finite, got an integer of {len(str(value))} '
                              'digits') from None
    if not math.isfinite(value):
        raise SpecError(name, f'must be finite, got {value!r}')
    if low is not None and (value < low or (low_open and value == low)):
        raise SpecError(name, f'must be {">" if low_open else ">="} {low:g}, got {value:g}')
    if high is not None and (value > high or (high_open and value == high)):
        raise SpecError(name, f'must be {"<" if high_open else "<="} {high:g}, got {value:g}')
    return value


def _section(data, name, allowed):
    if not isinstance(data, dict):
        raise SpecError(name, f'must be a mapping, got {type(data).__name__}')
    for key in data:
        if key not in allowed:
            label = str(key) if str(key).strip() else repr(str(key))  # an empty key reads ''
            raise SpecError(f'{name}.{label}' if name else label,
                            'unknown key (allowed: ' + ', '.join(allowed) + ')')
    return data


def _require(data, key, name):
    if key not in data or data[key] is None:
        raise SpecError(f'{name}.{key}' if name else key, 'is required')
    return data[key]


ORBIT_KEYS = ('perigee_altitude_km', 'apogee_altitude_km', 'semi_major_axis_km',
              'eccentricity', 'inclination_deg', 'raan_deg', 'arg_perigee_deg',
              'true_longitude_deg')


def _orbit(data, name, radius_km, with_longitude):
    keys = ORBIT_KEYS if with_longitude else ORBIT_KEYS[:-1]
    data = _section(data, name, keys)
    by_apsides = 'perigee_altitude_km' in data or 'apogee_altitude_km' in data
    by_axis = 'semi_major_axis_km' in data or 'eccentricity' in data
    if by_apsides and by_axis:
        raise SpecError(name, 'give either perigee/apogee altitudes or semi-major axis and '
                              'eccentricity, not both')
    if by_axis:
        a = _number(_require(data, 'semi_major_axis_km', name), name + '.semi_major_axis_km',
                    0.0, low_open=True)
        e = _number(_require(data, 'eccentricity', name), name + '.eccentricity',
                    0.0, 1.0, high_open=True)
        if a * (1.0 - e) < radius_km:
            raise SpecError(name + '.semi_major_axis_km',
                            f'perigee radius {a * (1.0 - e):.6g} km is below the central '
                            f'body radius {radius_km:g} km')
    else:
        hp = _number(_require(data, 'perigee_altitude_km', name), name + '.perigee_altitude_km',
                     0.0)
        ha = _number(_require(data, 'apogee_altitude_km', name), name + '.apogee_altitude_km',
                     0.0)
        if ha < hp:
            raise SpecError(name + '.apogee_altitude_km',
                            f'apogee altitude {ha:g} km is below the perigee altitude {hp:g} km')
        rp, ra = hp + radius_km, ha + radius_km
        a, e = 0.5 * (rp + ra), (ra - rp) / (ra + rp)
    if a * (1.0 + e) > MAX_ORBIT_RADIUS_KM:
        raise SpecError(name + ('.semi_major_axis_km' if by_axis else '.apogee_altitude_km'),
                        f'apogee radius {a * (1.0 + e):.6g} km is above '
                        f'{MAX_ORBIT_RADIUS_KM:g} km')
    angles = {key: _number(data.get(key, 0.0), f'{name}.{key}')
              for key in ('raan_deg', 'arg_perigee_deg')}
    inclination = _number(data.get('inclination_deg', 0.0), name + '.inclination_deg',
                          0.0, 180.0, high_open=True)
    longitude = 0.0
    if with_longitude:
        longitude = _number(_require(data, 'true_longitude_deg', name),
                            name + '.true_longitude_deg')
    return Orbit(a, e, inclination, angles['raan_deg'], angles['arg_perigee_deg'], longitude)


def _spacecraft(data, problem):
    name = 'spacecraft'
    data = _section(data, name, ('mass_kg', 'thrust_n', 'isp_s', 'power_w'))
    mass = _number(_require(data, 'mass_kg', name), 'spacecraft.mass_kg', MIN_MASS_KG)
    values = {}
    for key in ('thrust_n', 'isp_s', 'power_w'):
        if data.get(key) is None:
            if problems.get(problem).requires_thruster and key != 'power_w':
                raise SpecError(f'spacecraft.{key}', f'is required for problem {problem}')
            values[key] = None
        else:
            values[key] = _number(data[key], f'spacecraft.{key}', 0.0, low_open=True)
    return Spacecraft(mass, **values)


def _solver_settings(data, name):
    data = _section(data or {}, name, tuple(SOLVER_DEFAULTS))
    settings = dict(SOLVER_DEFAULTS)
    for key, value in data.items():
        if isinstance(SOLVER_DEFAULTS[key], str):
            if value not in SOLVER_LIMITS[key]:
                raise SpecError(f'{name}.{key}', f'must be one of '
                                f'{", ".join(SOLVER_LIMITS[key])}, got {value!r}')
            settings[key] = value
            continue
        low, high = SOLVER_LIMITS[key]
        number = _number(value, f'{name}.{key}', low, high)
        if isinstance(SOLVER_DEFAULTS[key], int):
            if number != int(number):
                raise SpecError(f'{name}.{key}', f'must be a whole number, got {value!r}')
            number = int(number)
        settings[key] = number
    if settings['min_step'] > settings['initial_step']:
        raise SpecError(f'{name}.min_step', 'must not exceed solver.initial_step')
    if settings['final_smoothing'] > settings['smoothing']:
        raise SpecError(f'{name}.final_smoothing', 'must not exceed solver.smoothing')
    return settings


TOP_KEYS = ('name', 'problem', 'revolutions', 'final_longitude', 'angular_range',
            'time_of_flight_days', 'central_body', 'initial_orbit', 'target_orbit', 'spacecraft',
            'epoch_utc', 'third_body', 'eclipses', 'solver')


def epoch_tdb_jd(epoch_utc):
    """Return the TDB Julian date [days] of an ISO 8601 UTC epoch (`epochs.parse_utc`)."""
    return epochs.parse_utc(epoch_utc).tdb


def epoch_tt(epoch_utc):
    """Return the TT date and time (datetime, microseconds) of an ISO 8601 UTC epoch."""
    year, month, day, (hour, minute, second, fraction) = erfa.d2dtf(
        'TT', 6, *epochs.parse_utc(epoch_utc).tt_jd)
    return datetime.datetime(int(year), int(month), int(day), int(hour), int(minute),
                             int(second), int(fraction))


def _epoch(value, days):
    """
    Validate epoch_utc (ISO 8601 UTC text, or the datetime YAML reads from it): its text.

    The epoch and, with a fixed flight time `days`, the arrival must lie in the range of the
    ephemerides (`epochs.EPOCH_RANGE_UTC`).
    """
    if isinstance(value, datetime.datetime) and value.utcoffset() in (None, datetime.timedelta(0)):
        value = value.replace(tzinfo=None).isoformat()
    elif isinstance(value, datetime.date) and not isinstance(value, datetime.datetime):
        value = value.isoformat()
    if not isinstance(value, str):
        raise SpecError('epoch_utc', f'must be an ISO 8601 UTC date and time such as '
                        f'2027-03-20T12:00:00, got {value!r}')
    try:
        epoch = epochs.parse_utc(value)
        if days is not None:
            epochs.check_span(epoch, days * 86400.0)
    except ValueError as error:
        raise SpecError('epoch_utc', str(error)) from None
    return value.strip()


def _sky(data, days):
    """Validate epoch_utc, third_body and eclipses: (epoch text or None, bodies, model)."""
    bodies = data.get('third_body')
    bodies = _section({} if bodies is None else bodies, 'third_body', THIRD_BODIES)
    for body, on in bodies.items():
        if not isinstance(on, bool):
            raise SpecError(f'third_body.{body}', f'must be true or false, got {on!r}')
    bodies = tuple(body for body in THIRD_BODIES if bodies.get(body, False))
    eclipses = data.get('eclipses', 'none')
    if eclipses not in ECLIPSE_MODELS:
        raise SpecError('eclipses', f'must be one of {", ".join(ECLIPSE_MODELS)}, '
                        f'got {eclipses!r}')
    if eclipses == 'cylindrical':
        raise SpecError('eclipses', 'cylindrical is not available: its sharpening stalls where '
                        'an orbit grazes the shadow cylinder (docs/validation.md, "The Earth\'s '
                        'shadow in the seed cases"); use conical (umbra and penumbra, Montenbruck '
                        '& Gill 3.4)')
    epoch = data.get('epoch_utc')
    if epoch is None:
        if bodies or eclipses != 'none':
            raise SpecError('epoch_utc', 'is required with third_body or eclipses (the Sun '
                            'and the Moon move: the forces depend on the date)')
        return None, bodies, eclipses
    if days is not None and days > ephemeris.FIT_DAYS and ('sun' in bodies or eclipses != 'none'):
        raise SpecError('time_of_flight_days', f'must be at most {ephemeris.FIT_DAYS:g} days with '
                        f'the Sun or the shadow, got {days:g}: the Sun of the dynamics is fitted '
                        'over that window from the epoch and drifts past it (docs/method.md)')
    return _epoch(epoch, days), bodies, eclipses


END_CHOICES = ('fixed', 'free')
"""Values of final_longitude and angular_range."""


def _choice(data, key):
    value = data.get(key, 'fixed')
    if value not in END_CHOICES:
        raise SpecError(key, f'must be one of {", ".join(END_CHOICES)}, got {value!r}')
    return value


def _end_conditions(data, problem, coplanar):
    """Validate final_longitude, angular_range and time_of_flight_days together."""
    final_longitude = _choice(data, 'final_longitude')
    angular_range = _choice(data, 'angular_range')
    days = data.get('time_of_flight_days')
    if days is not None:
        days = _number(days, 'time_of_flight_days', 0.0, 1e5, low_open=True)
    kind = problems.get(problem)
    if angular_range == 'free' and final_longitude == 'fixed' and coplanar:
        raise SpecError('angular_range', 'free with a fixed final longitude leaves nothing free '
                        'for a coplanar transfer (the arrival longitude is K_f itself): use '
                        'angular_range: fixed')
    if angular_range == 'free' and final_longitude == 'free':
        if kind.minimises_time and days is not None:
            raise SpecError('time_of_flight_days', f'{problem} with a free final longitude and '
                            'a free angular range minimises the flight time: it cannot be fixed')
        if not kind.minimises_time and days is None:
            raise SpecError('time_of_flight_days', f'{problem} with a free final longitude and '
                            'a free angular range has no optimum (every revolution added lowers '
                            'the cost): fix time_of_flight_days, or the final longitude')
    return final_longitude, angular_range, days


def parse(data):
    """Validate a specification given as a dict in the YAML schema; return a TransferSpec."""
    data = _section(data, '', TOP_KEYS)
    name = data.get('name', 'transfer')
    if not isinstance(name, str) or not name:
        raise SpecError('name', f'must be a non-empty string, got {name!r}')
    problem = data.get('problem')
    if problem not in PROBLEMS:
        raise SpecError('problem', f'must be one of {", ".join(PROBLEMS)}, got {problem!r}')
    body = _section(data.get('central_body') or {}, 'central_body',
                    ('mu_km3_s2', 'radius_km', 'j2', 'j2_radius_km'))
    mu = _number(body.get('mu_km3_s2', 398600.44), 'central_body.mu_km3_s2', *MU_LIMITS_KM3_S2)
    radius = _number(body.get('radius_km', 6371.0), 'central_body.radius_km', 0.0,
                     MAX_BODY_RADIUS_KM, low_open=True)
    j2 = _number(body.get('j2', 0.0), 'central_body.j2', 0.0, J2_LIMIT)
    j2_radius = _number(body.get('j2_radius_km', J2_RADIUS_KM), 'central_body.j2_radius_km',
                        0.0, MAX_BODY_RADIUS_KM, low_open=True)
    initial = _orbit(_require(data, 'initial_orbit', ''), 'initial_orbit', radius, True)
    target = _orbit(_require(data, 'target_orbit', ''), 'target_orbit', radius, False)
    spacecraft = _spacecraft(_require(data, 'spacecraft', ''), problem)
    solver = _solver_settings(data.get('solver'), 'solver')
    coplanar = initial.inclination_deg == 0.0 == target.inclination_deg
    final_longitude, angular_range, days = _end_conditions(data, problem, coplanar)
    revolutions = None  # both ends free: the search over revolutions picks its start
    if data.get('revolutions') is not None or not angular_range == 'free' == final_longitude:
        revolutions = _number(_require(data, 'revolutions', ''), 'revolutions', MIN_REVOLUTIONS,
                              MAX_REVOLUTIONS)
    epoch, bodies, eclipses = _sky(data, days)
    return TransferSpec(name, problem, revolutions, mu, radius, initial, target, spacecraft,
                        solver, j2, j2_radius, final_longitude, angular_range, days, epoch,
                        bodies, eclipses)


def set_path(data, dotted_key, value):
    """Set data[a][b][c] = value for dotted_key 'a.b.c', creating mappings on the way."""
    keys = dotted_key.split('.')
    node = data
    for key in keys[:-1]:
        child = node.get(key)
        if child is None:
            child = node[key] = {}
        if not isinstance(child, dict):
            raise SpecError('.'.join(keys[:keys.index(key) + 1]), 'is not a mapping')
        node = child
    node[keys[-1]] = value


class _YamlLoader(yaml.SafeLoader):
    """SafeLoader that also reads 1e-12 as a float (YAML 1.2; PyYAML's 1.1 wants 1.0e-12)."""


_YamlLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)[eE][-+]?[0-9]+$'),
    list('-+0123456789.'))


def read_yaml(text_or_stream):
    """Parse YAML with the float rule of YAML 1.2 (so 1e-12 is a number, not a string)."""
    return yaml.load(text_or_stream, Loader=_YamlLoader)


MAX_FILE_BYTES = 1 << 20
"""Largest specification file read [bytes]; a transfer needs well under a kilobyte."""


def read_document(text, field_name=''):
    """
    Parse one YAML document of a specification, every failure a SpecError.

    :param text: the YAML text.
    :param field_name: the field of the SpecError ('' for a whole file).
    :raise SpecError: when the text is not YAML, nests too deeply, or holds a value PyYAML
        cannot build (an impossible date, an integer of thousands of digits).
    """
    try:
        return read_yaml(text)
    except yaml.YAMLError as error:
        reason = f'not valid YAML: {error}'
    except RecursionError:
        reason = 'YAML nested too deeply'
    except (ValueError, OverflowError) as error:  # raised by PyYAML's value constructors
        reason = f'not valid YAML: {error}'
    raise SpecError(field_name, reason)


def read_file(path):
    """
    Read a specification file as YAML (without validating it).

    :raise SpecError: (field '': the file as a whole) when the file is larger than
        MAX_FILE_BYTES, is not UTF-8 text or is not YAML.
    :raise OSError: when the file cannot be opened or read.
    """
    with open(path, 'rb') as stream:
        raw = stream.read(MAX_FILE_BYTES + 1)
    if len(raw) > MAX_FILE_BYTES:
        raise SpecError('', f'larger than {MAX_FILE_BYTES} bytes (not a transfer '
                            'specification?)')
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError as error:
        raise SpecError('', f'not UTF-8 text (byte 0x{raw[error.start]:02x} at offset '
                            f'{error.start})') from None
    return read_document(text)


def load(path, overrides=()):
    """
    Read a YAML specification file, apply 'key.path=value' overrides, validate it.

    :raise SpecError: on any invalid content: `field` names the key at fault, or is '' for
        the file as a whole (see `read_file`).
    :raise OSError: when the file cannot be opened or read.
    """
    data = read_file(path)
    if data is None and not overrides:
        raise SpecError('', 'empty: no transfer specification in the file')
    data = {} if data is None else data
    if overrides:
        _section(data, '', TOP_KEYS)
    for override in overrides:
        key, sep, text = override.partition('=')
        key = key.strip()
        if not sep or not key or '' in key.split('.'):
            raise SpecError(override, 'an override is written key.path=value')
        set_path(data, key, read_document(text, key))
    return parse(data)
