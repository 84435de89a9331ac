"""
Independent check of a solution: fly its control history in Cartesian coordinates in time.

The solver integrates equinoctial elements in the auxiliary longitude K with a Taylor method.
A certificate takes only the control the solver produced, as a history in time of the thrust
(acceleration, or force with a mass to integrate) in the radial / transverse / normal frame,
interpolates it with a quintic spline per stretch of smooth control (a thrust arc, or the
power-limited transfer, cut where
it crosses the penumbra of the Earth's shadow), and integrates the two-body motion

    dr/dt = v,    dv/dt = -mu r / |r|^3 + g_p(r) + R(r, v)^T a_rtn(t)
    [dm/dt = -|F_rtn(t)| / c,   a_rtn = F_rtn / m      when a thrust force is given]

in inertial Cartesian coordinates with scipy's DOP853, where R(r, v) is the RTN frame of the
state being integrated (rows r/|r|, n x r/|r|, n = r x v / |r x v|) and g_p the perturbing
accelerations of the spec (`forces`: J2, the Sun, the Moon), each from its own inertial
formula, never from the RTN expressions the solver integrates (the Sun and the Moon from an
ephemeris independent of the solver's, at the time t since the epoch). A thrust factor (the
Earth's shadow) multiplies a thrust force (and the mass flow) by its hard, unsmoothed model
nu(r, t) in [0, 1]; an acceleration history (power-limited) is flown as given, with the
solver's smoothed shadow in it. Between and around the
thrust arcs the motion is Keplerian; arcs are integrated one by one, so a bang-bang control
keeps its discontinuities exact. The terminal state is converted to modified equinoctial
elements and compared with the target.

Integration runs in the canonical units of the transfer (mu = 1, DU, TU, m0); the control
histories and the results cross this module's boundary in SI, units in the names.
"""

from dataclasses import dataclass
import math

import numpy as np

from . import elements, forces

SAMPLES_PER_REVOLUTION = 360
"""Control samples per revolution of K taken from a solution (one per degree)."""
SPLINE_DEGREE = 5
"""Degree of the interpolating spline of the control in time (quintic)."""
RTOL = 1e-12
"""Relative tolerance of the DOP853 re-propagation."""
ATOL = 1e-13
"""Absolute tolerance of the DOP853 re-propagation [canonical units: DU, DU/TU, m0]."""
ELEMENT_NAMES = ('p', 'ex', 'ey', 'ix', 'iy')
PASS_TOLERANCE = 1e-6
"""Largest terminal element error [canonical: DU for p] of a certificate that passes: the
verdict of `Certificate.passes()` and of the summary's `certificate_passes`."""
PENUMBRA_FLATNESS = 1e-12
"""A shadow factor within this of 0 or 1 at an integrator step is outside the penumbra (at
the steps that end at the edge levels it is within 1e-13 of them: `shadow.EDGE_LEVEL`)."""
PENUMBRA_SAMPLES = 20
"""Fewest control samples of a thrust direction's piece in a penumbra (`stretch_samples`;
constant thrust, `ConstantThrustTrajectory.control_history`): case F at the equinox
certifies to 3.5e-8, 2.6e-8, 2.0e-8 and 2.1e-8 with 6, 10, 20 and 50 to 400 of them
(docs/validation.md, "The Earth's shadow in the seed cases")."""
MIN_STRETCH = 1e-9
"""Shortest piece of a thrust arc [rad of K] the certificate's control is cut into: a cut at a
penumbra's bound nearer an arc's end is dropped (the spline's knots stay distinct)."""


@dataclass(frozen=True)
class ControlArc:
    """
    A stretch of smooth control: samples of one RTN vector at increasing times.

    :ivar time_s: (n,) times since departure [s], strictly increasing, n >= SPLINE_DEGREE + 1.
    :ivar rtn: (n, 3) radial, transverse, normal components: the thrust acceleration [m/s^2]
        or, in a ControlHistory with a mass model, the thrust force [N].
    """

    time_s: np.ndarray
    rtn: np.ndarray


@dataclass(frozen=True)
class ControlHistory:
    """
    A control to fly: thrust arcs in time, Keplerian coast elsewhere, until `duration_s`.

    :ivar arcs: ControlArc tuple, in time order, not overlapping.
    :ivar duration_s: time of flight [s]; the propagation ends there.
    :ivar exhaust_velocity_m_s: None when the arcs hold accelerations; otherwise they hold
        thrust forces [N] and the mass is integrated with dm/dt = -|F| / c.
    :ivar initial_mass_kg: initial mass [kg], required with exhaust_velocity_m_s.
    """

    arcs: tuple
    duration_s: float
    exhaust_velocity_m_s: float = None
    initial_mass_kg: float = None

    @property
    def has_mass(self):
        """Tell whether the arcs are thrust forces with a mass to integrate."""
        return self.exhaust_velocity_m_s is not None


@dataclass(frozen=True)
class Certificate:
    """
    Terminal errors of a control history re-propagated in Cartesian coordinates in time.

    :ivar element_errors: absolute terminal errors {p [DU], ex, ey, ix, iy} against the target.
    :ivar max_element_error: the largest of element_errors.
    :ivar longitude_error_rad: final true longitude minus the target one, in (-pi, pi].
    :ivar final_time_s: time of flight flown [s].
    :ivar final_mass_kg: mass at the end [kg] (None without a mass model).
    :ivar final_mee: terminal (p [DU], ex, ey, ix, iy, L [rad]) reached, L unwrapped to the
        target's revolution.
    :ivar evaluations: right-hand-side evaluations of the re-propagation.
    """

    element_errors: dict
    max_element_error: float
    longitude_error_rad: float
    final_time_s: float
    final_mass_kg: float
    final_mee: np.ndarray
    evaluations: int

    def passes(self, element_tolerance=PASS_TOLERANCE, longitude_tolerance_rad=None):
        """Tell whether the terminal errors are within the tolerances (PASS_TOLERANCE)."""
        ok = self.max_element_error <= element_tolerance
        if longitude_tolerance_rad is not None:
            ok = ok and abs(self.longitude_error_rad) <= longitude_tolerance_rad
        return bool(ok)

    def as_dict(self):
        """Return the certificate as a JSON-ready dict (units in the key names)."""
        return {
            'element_errors': {key: float(value) for key, value in self.element_errors.items()},
            'max_element_error': float(self.max_element_error),
            'longitude_error_rad': float(self.longitude_error_rad),
            'final_time_s': float(self.final_time_s),
            'final_mass_kg': None if self.final_mass_kg is None else float(self.final_mass_kg),
            'evaluations': int(self.evaluations),
            'tolerance': PASS_TOLERANCE,
            'passes': self.passes(),
        }


def control_from_acceleration(time_s, accel_rtn_m_s2, duration_s=None):
    """Build a one-arc ControlHistory from sampled RTN accelerations [m/s^2] at times [s]."""
    time_s = np.asarray(time_s, dtype=float)
    arc = ControlArc(time_s, np.asarray(accel_rtn_m_s2, dtype=float))
    return ControlHistory((arc,), float(time_s[-1] if duration_s is None else duration_s))


def control_from_thrust_arcs(arcs, duration_s, exhaust_velocity_m_s, initial_mass_kg):
    """Build a ControlHistory of thrust-force arcs [N] whose mass is integrated (c in m/s)."""
    return ControlHistory(tuple(arcs), float(duration_s), float(exhaust_velocity_m_s),
                          float(initial_mass_kg))


def penumbra_passages(k_grid, nu):
    """
    List the passages through a penumbra [(K_in, K_out)] [rad] from nu at integrator steps.

    The steps of an extremal with a shadow end at the levels just outside each contact of the
    smoothed factor (`integrators.edge_events`), where nu is 0 or 1 to 1e-13: a passage runs
    from the last step before nu leaves 0 or 1 to the first step after it is back at 0 or 1
    (PENUMBRA_FLATNESS).

    :param k_grid: K at the integrator's steps [rad], increasing.
    :param nu: the shadow factor at those steps.
    """
    nu = np.asarray(nu, dtype=float)
    inside = np.flatnonzero((nu > PENUMBRA_FLATNESS) & (nu < 1.0 - PENUMBRA_FLATNESS))
    runs = np.split(inside, np.flatnonzero(np.diff(inside) > 1) + 1) if len(inside) else []
    last = len(k_grid) - 1
    return [(float(k_grid[max(run[0] - 1, 0)]), float(k_grid[min(run[-1] + 1, last)]))
            for run in runs]


def smooth_stretches(arcs, penumbrae):
    """
    Cut thrust arcs at the penumbrae's bounds: [(K_start, K_end, in a penumbra)] [rad].

    Across a penumbra the costates, and so the thrust direction, turn within minutes (with
    the hard shadow they jump at its edge), and a power-limited acceleration falls with nu:
    one spline over the whole arc cannot follow (docs/validation.md, "F's floor"). Cuts
    closer than MIN_STRETCH to an end are dropped.

    :param arcs: the thrust arcs [(K_start, K_end)] (power-limited: the whole transfer).
    :param penumbrae: the passages of `penumbra_passages`.
    """
    cuts = sorted(k for passage in penumbrae for k in passage)
    stretches = []
    for k_start, k_end in arcs:
        bounds = [k_start]
        for k in cuts:
            if bounds[-1] + MIN_STRETCH < k < k_end - MIN_STRETCH:
                bounds.append(k)
        bounds.append(k_end)
        stretches.extend((a, b, any(k_in <= 0.5 * (a + b) <= k_out for k_in, k_out in penumbrae))
                         for a, b in zip(bounds[:-1], bounds[1:]))
    return stretches


def stretch_samples(k_start, k_end, penumbra, samples_per_revolution,
                    penumbra_samples=PENUMBRA_SAMPLES):
    """Return the intervals of K to sample a stretch with: at least penumbra_samples in one."""
    return max(penumbra_samples if penumbra else SPLINE_DEGREE + 1,
               int(math.ceil(samples_per_revolution * (k_end - k_start) / (2 * math.pi))))


def _rtn_to_inertial(r, v, a_rtn):
    """Rotate an RTN vector to the inertial frame with the RTN basis of (r, v)."""
    x, y, z = r
    hx = y * v[2] - z * v[1]
    hy = z * v[0] - x * v[2]
    hz = x * v[1] - y * v[0]
    r_norm = math.sqrt(x * x + y * y + z * z)
    h_norm = math.sqrt(hx * hx + hy * hy + hz * hz)
    ux, uy, uz = x / r_norm, y / r_norm, z / r_norm
    nx, ny, nz = hx / h_norm, hy / h_norm, hz / h_norm
    tx, ty, tz = ny * uz - nz * uy, nz * ux - nx * uz, nx * uy - ny * ux
    a_r, a_t, a_n = a_rtn
    return np.array([a_r * ux + a_t * tx + a_n * nx,
                     a_r * uy + a_t * ty + a_n * ny,
                     a_r * uz + a_t * tz + a_n * nz])


def _gravity_rhs(perturbations):
    """Coast right-hand side: two-body gravity plus the accelerations [(force, values)]."""
    # Sorted out once, not at each of DOP853's evaluations: (inertial formula, values, in t).
    accelerations = [(force.inertial, values, force.time_dependent)
                     for force, values in perturbations if force.kind == 'acceleration']

    def rhs(t, y):
        r = y[:3]
        r_norm = math.sqrt(r @ r)
        rates = np.zeros_like(y)
        rates[:3] = y[3:6]
        rates[3:6] = -r / r_norm ** 3
        for inertial, values, in_time in accelerations:
            rates[3:6] += inertial(r, values, t) if in_time else inertial(r, values)
        return rates
    return rhs


def thrust_factor(perturbations, r, t):
    """Hard factor of the thrust at r [DU], t [TU]: the product of the thrust factors' nu."""
    factor = 1.0
    for force, values in perturbations:
        if force.kind == 'thrust_factor':
            factor *= force.hard(r, values, t)
    return factor


def _thrust_rhs(gravity, spline, has_mass, exhaust_velocity, perturbations):
    # A thrust force is cut by the hard shadow; an acceleration history (power-limited) is
    # flown as the solver gave it, its smoothed shadow included.
    shadowed = has_mass and any(force.kind == 'thrust_factor' for force, _ in perturbations)

    def rhs(t, y):
        rates = gravity(t, y)
        vector = spline(t)
        if shadowed:
            vector = thrust_factor(perturbations, y[:3], t) * vector
        if has_mass:
            rates[6] = -math.sqrt(vector @ vector) / exhaust_velocity
            vector = vector / y[6]
        rates[3:6] += _rtn_to_inertial(y[:3], y[3:6], vector)
        return rates
    return rhs


def _segments(control, units, perturbations):
    """Yield (t0, t1, rhs) in TU: the thrust arcs and the coasts around them."""
    from scipy.interpolate import make_interp_spline  # scipy: imported by certificates only
    gravity = _gravity_rhs(perturbations)
    time_unit = units.time_s
    scale = units.force_n if control.has_mass else units.acceleration_m_s2
    exhaust_velocity = (control.exhaust_velocity_m_s / units.velocity_m_s
                        if control.has_mass else None)
    now, end = 0.0, control.duration_s / time_unit
    for arc in control.arcs:
        t = np.asarray(arc.time_s, dtype=float) / time_unit
        if t[0] > now:
            yield now, t[0], gravity
        spline = make_interp_spline(t, np.asarray(arc.rtn, dtype=float) / scale,
                                    k=SPLINE_DEGREE, axis=0)
        yield t[0], min(t[-1], end), _thrust_rhs(gravity, spline, control.has_mass,
                                                 exhaust_velocity, perturbations)
        now = t[-1]
    if end > now:
        yield now, end, gravity


def propagate_cartesian(control, units, r0, v0, rtol=RTOL, atol=ATOL, perturbations=()):
    """
    Fly a ControlHistory from (r0 [DU], v0 [DU/TU]) in Cartesian coordinates with DOP853.

    :param perturbations: sequence of (force class of `forces`, its canonical values).

    :return: (state, evaluations): state = (r [DU], v [DU/TU]) or (r, v, m [m0]) at the end.
    """
    from scipy.integrate import solve_ivp  # scipy: imported by certificates only
    state = np.concatenate([r0, v0, [1.0] if control.has_mass else []])
    evaluations = 0
    for t0, t1, rhs in _segments(control, units, perturbations):
        if t1 <= t0:
            continue
        result = solve_ivp(rhs, (t0, t1), state, method='DOP853', rtol=rtol, atol=atol)
        if not result.success:
            raise RuntimeError(f'certificate propagation failed at t = {result.t[-1]:g} TU: '
                               f'{result.message}')
        state = result.y[:, -1]
        evaluations += result.nfev
    return state, evaluations


def wrap_angle(angle):
    """Wrap an angle [rad] to (-pi, pi]."""
    return math.pi - (math.pi - angle) % (2.0 * math.pi)


def certify_control(control, units, initial_mee, target_elements, final_longitude_rad,
                    rtol=RTOL, atol=ATOL, perturbations=()):
    """
    Re-propagate a control history and measure its terminal errors against a target.

    :param control: the ControlHistory to fly.
    :param units: CanonicalUnits of the transfer.
    :param initial_mee: departure (p [DU], ex, ey, ix, iy, L [rad]).
    :param target_elements: target (p [DU], ex, ey, ix, iy).
    :param final_longitude_rad: target true longitude at arrival (unwrapped) [rad].
    :param perturbations: sequence of (force class of `forces`, its canonical values).
    :return: a Certificate.
    """
    r0, v0 = elements.mee_to_cartesian(np.asarray(initial_mee, dtype=float), 1.0)
    state, evaluations = propagate_cartesian(control, units, r0, v0, rtol, atol,
                                             perturbations)
    final = elements.cartesian_to_mee(state[:3], state[3:6], 1.0)
    longitude_error = wrap_angle(final[5] - final_longitude_rad)
    final[5] = final_longitude_rad + longitude_error
    errors = {name: abs(float(final[i] - target_elements[i]))
              for i, name in enumerate(ELEMENT_NAMES)}
    mass = float(state[6]) * units.mass_kg if control.has_mass else None
    return Certificate(errors, max(errors.values()), longitude_error, control.duration_s,
                       mass, final, evaluations)


def spec_perturbations(spec):
    """Return the perturbations of a spec as (force class, canonical values) pairs."""
    return tuple((force, force.values(spec)) for force in forces.active(spec))


def certify_solution(solution, samples_per_revolution=SAMPLES_PER_REVOLUTION, rtol=RTOL,
                     atol=ATOL):
    """
    Certify a Solution: fly the control history of its extremal to the target.

    The control is the extremal's `control_history` (power-limited: the acceleration
    history; constant thrust: the bang-bang thrust arcs with the mass integrated), flown in
    the force model of the spec. The arrival true longitude is checked against the one
    imposed (L0 + 360 deg x revolutions) when the final longitude is fixed, else against the
    extremal's own; the flight time is the extremal's (the fixed one when it is fixed).

    :return: a Certificate (element errors against the target orbit, true longitude error,
        time of flight, final mass for constant thrust).
    """
    trajectory = solution.trajectory
    geometry = trajectory.geometry
    control = trajectory.control_history(samples_per_revolution)
    initial = np.concatenate([geometry.x0[:5], [geometry.k0]])
    if solution.spec.final_longitude == 'fixed':
        longitude = geometry.arrival_longitude
    else:
        longitude = geometry.kf + float(trajectory.sample([geometry.kf])['mee_lk'][-1, 5])
    return certify_control(control, solution.spec.units, initial, geometry.xf[:5], longitude,
                           rtol, atol, spec_perturbations(solution.spec))
