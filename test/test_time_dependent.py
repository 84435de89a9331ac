"""
Time as a state: the seam that lets forces depending on time into the K formulation.

The forces here are written for the test (docs/method.md#time-as-a-state): a constant
acceleration whose inertial direction turns uniformly with the time, and a cylindrical shadow
behind the Earth away from a Sun that turns in the equator once a year, each with an
independent inertial (hard) formula.

- The RTN expression of the turning push against its inertial formula at random states and
  times; its drift term against the definition.
- The time costate's equation of the compiled systems against central differences of the
  Hamiltonian in t; t' against dt/dK.
- A list of time-independent forces compiles the equations of before: the same states,
  parameters and expressions as the Hamiltonian written from `dynamics` alone.
- A power-limited transfer under the push with a free flight time: converged with
  l_t(K_f) = 0, certified by the Cartesian flight with the inertial formula in time, and no
  fixed flight time nearby costs less (the transversality condition is the optimum).
- A power-limited transfer through the shadow: the shadow brought in and sharpened stage by
  stage, eclipses counted, the energy cost above the one in sunlight.
- A fuel-optimal transfer through the Earth's conical shadow at the equinox, through the
  spec: certified with pyerfa's Sun and the hard shadow, dearer than in sunlight.
- A power-limited extremal through the conical shadow: its acceleration history, cut at the
  penumbrae, flown in Cartesian coordinates retraces the extremal to its end.
- The new keys of the spec: epoch (ISO 8601 UTC to TDB), third_body, eclipses, refused
  naming the field (the cylindrical shadow with its reason).
"""

import math

import heyoka as hy
import lowthrust_core as lc
from lowthrust_core import (certificate, dynamics, elements, forces, integrators, problems,
                            replay, shadow, storage)
from lowthrust_core import spec as spec_module
from lowthrust_core.constant_thrust import ConstantThrustEnd, ConstantThrustTrajectory, final_path
from lowthrust_core.power_limited import costate_scale, PowerLimitedEnd, PowerLimitedTrajectory
import numpy as np
from numpy.testing import assert_allclose
import pytest
from test_dynamics import random_states
from test_end_conditions import differences, LAMBDA0, SEED_C, spec_of

SEED_A = 'config/transfers/seed_om_20rev.yaml'
PUSH = 2e-4
"""Size of the turning push [DU/TU^2] (4.5e-5 m/s^2, about a tenth of the seed's thrust)."""
RATE = 0.3
"""Turning rate of the push's direction [rad/TU] (a turn in about 3 days)."""


class TurningPush:
    """A constant acceleration in the equatorial plane turning at RATE: (cos wt, sin wt, 0)."""

    name = 'test_turning_push'
    kind = 'acceleration'
    time_dependent = True
    parameters = ('push_accel', 'push_rate')

    @staticmethod
    def values(spec):
        """(size [DU/TU^2], rate [rad/TU])."""
        return (PUSH, RATE)

    @staticmethod
    def rtn(x, K, parameters, t):
        """RTN components: the inertial direction projected on the RTN basis of `dynamics`."""
        size, rate = parameters
        direction = (hy.cos(rate * t), hy.sin(rate * t), 0.0)
        return tuple(size * sum(a * b for a, b in zip(direction, axis))
                     for axis in dynamics.rtn_basis(x, K))

    @staticmethod
    def drift(x, K, primer, parameters, t):
        """Return (p^2/q^3) A.a, the definition (`dynamics.drift_hamiltonian`)."""
        _, q, _, _ = dynamics.orbit_auxiliaries(x, K)
        accel = TurningPush.rtn(x, K, parameters, t)
        return x[0] ** 2 / q ** 3 * sum(a * b for a, b in zip(primer, accel))

    @staticmethod
    def inertial(r, values, t):
        """Inertial acceleration at t [TU]: independent of r."""
        size, rate = values
        return size * np.array([math.cos(rate * t), math.sin(rate * t), 0.0])


forces.register(TurningPush)

EARTH_RADIUS = 6371.0 / 42164.0
"""Radius of the Earth's shadow cylinder [DU]."""
SUN_RATE = 2.0 * math.pi / 2301.5
"""The Sun's turning rate in the equator [rad/TU]: once a year (2301.5 TU)."""


class TurningShadow:
    """The cylindrical shadow of a Sun at (cos wt, sin wt, 0), smoothed by tanh of eps [DU]."""

    name = 'test_turning_shadow'
    kind = 'thrust_factor'
    time_dependent = True
    parameters = ('test_shadow_smoothing',)

    @staticmethod
    def values(spec):
        """(smoothing [DU],): solver.eclipse_smoothing in units of 0.01 DU (420 km)."""
        return (0.01 * spec.solver['eclipse_smoothing'],)

    @staticmethod
    def _along_off(x, K, t):
        """Distances [DU] along the Sun's direction and off its line through the Earth."""
        r = dynamics.position(x, K)
        sun = (hy.cos(SUN_RATE * t), hy.sin(SUN_RATE * t), 0.0)
        along = sum(a * b for a, b in zip(r, sun))
        return along, hy.sqrt(sum(a * a for a in r) - along ** 2)

    @classmethod
    def factor(cls, x, K, parameters, t):
        """Return 1 - behind x inside, each a tanh step of width eps [DU]."""
        (eps,) = parameters
        along, off = cls._along_off(x, K, t)
        behind = 0.5 * (1.0 + hy.tanh(-along / eps))
        inside = 0.5 * (1.0 + hy.tanh((EARTH_RADIUS - off) / eps))
        return 1.0 - behind * inside

    @classmethod
    def edges(cls, x, K, parameters, t):
        """Levels +-EDGE_LEVEL eps of both tanh arguments: a step ends there (`forces`)."""
        (eps,) = parameters
        along, off = cls._along_off(x, K, t)
        level = shadow.EDGE_LEVEL * eps
        return (along - level, along + level, EARTH_RADIUS - off - level,
                EARTH_RADIUS - off + level)

    @staticmethod
    def hard(r, values, t):
        """Return 0 behind the Earth inside the cylinder, else 1."""
        sun = np.array([math.cos(SUN_RATE * t), math.sin(SUN_RATE * t), 0.0])
        along = r @ sun
        return 0.0 if along < 0.0 and r @ r - along ** 2 < EARTH_RADIUS ** 2 else 1.0


forces.register(TurningShadow)


ACTIVE = forces.active
"""The forces of a spec, before any test adds its own."""


def with_push(monkeypatch):
    """Make every spec fly under the turning push besides its own forces."""
    monkeypatch.setattr(forces, 'active', lambda spec: ACTIVE(spec) + (TurningPush,))


# ---- the RTN expression against the inertial formula --------------------------------------

@pytest.fixture(scope='module')
def push_function():
    """Compiled (a_r, a_t, a_n, drift, definition) of the push over (x, lambda, t)."""
    x, lam = dynamics.state_variables()
    t = hy.make_vars('t')
    accel = TurningPush.rtn(x, hy.time, (hy.par[0], hy.par[1]), t)
    primer, _ = dynamics.primer_vector(x, lam, hy.time)
    outputs = [*accel, TurningPush.drift(x, hy.time, primer, (hy.par[0], hy.par[1]), t),
               dynamics.drift_hamiltonian(x, lam, hy.time, accel)]
    return hy.cfunc(outputs, vars=list(x) + list(lam) + [t])


def test_rtn_basis_carries_the_inertial_push_into_rtn(push_function):
    x, lam, k, _ = random_states(40)
    times = np.linspace(0.0, 40.0, len(k))
    for n in range(len(k)):
        got = push_function(np.concatenate([x[n], lam[n], [times[n]]]), pars=[PUSH, RATE],
                            time=k[n])
        mee = np.array([*x[n, :5], k[n] + x[n, 5]])
        r, v = elements.mee_to_cartesian(mee, 1.0)
        expected = elements.rtn_basis(r, v) @ TurningPush.inertial(r, (PUSH, RATE), times[n])
        assert_allclose(got[:3], expected, rtol=0, atol=1e-12 * PUSH)
        assert_allclose(got[3], got[4], rtol=1e-13, atol=0)


def test_position_expression_is_the_cartesian_position():
    x, _, k, _ = random_states(20)
    xs = dynamics.state_variables()[0]
    function = hy.cfunc(list(dynamics.position(xs, hy.time)), vars=list(xs))
    for n in range(len(k)):
        r, _ = elements.mee_to_cartesian(np.array([*x[n, :5], k[n] + x[n, 5]]), 1.0)
        assert_allclose(function(x[n], time=k[n]), r, rtol=0, atol=1e-14 * np.linalg.norm(r))


# ---- the time costate's equation ----------------------------------------------------------

KEY = ('j2', TurningPush.name)
"""A clocked force list: J2 (steady) and the push (time-dependent)."""
SHADOWED = KEY + (TurningShadow.name,)
"""The same with the shadow."""


def _power_limited_functions(key):
    x, lam, par, parameters, system, clock = integrators._power_limited_system(key, False)
    hamiltonian, _ = integrators.power_limited_hamiltonian(x, lam, hy.time, key, False, clock)
    variables = list(x) + list(lam) + list(clock)
    assert [v for v, _ in system] == variables
    return (hy.cfunc([hamiltonian], vars=variables),
            hy.cfunc([rhs for _, rhs in system], vars=variables), parameters)


def _constant_thrust_functions(key):
    system, _, _, _, _, _, hamiltonian, _ = integrators._constant_thrust_system(
        'atan', False, 'hamiltonian', key)
    variables = [v for v, _ in system]
    assert [str(v) for v in variables[-2:]] == ['t', 'l_t']
    return (hy.cfunc([hamiltonian], vars=variables),
            hy.cfunc([rhs for _, rhs in system], vars=variables),
            integrators.constant_thrust_parameters(key))


@pytest.mark.parametrize('key', [KEY, SHADOWED], ids=['push', 'push_and_shadow'])
@pytest.mark.parametrize('build', [_power_limited_functions, _constant_thrust_functions],
                         ids=['power_limited', 'constant_thrust'])
def test_time_costate_rate_is_minus_the_time_derivative_of_the_hamiltonian(build, key):
    """l_t' = -dH/dt (central differences, H with the throttle delta(S): S has no t)."""
    h_function, rhs_function, parameters = build(key)
    values = {'sigma': 1.3, 'j2_r2': 1e-3, 'push_accel': PUSH, 'push_rate': RATE,
              'test_shadow_smoothing': 0.05,
              'tau': 0.6, 'thrust': 2e-3, 'exhaust_velocity': 2.0, 'w0': 0.0, 'w1': 1.0,
              'eps0': 0.3, 'eps1': -0.2, 'eps_s0': 0.0, 'eps_s1': 0.0, 'k_final': 0.0}
    pars = np.array([values[name] for name in parameters])
    x, lam, k, _ = random_states(12)
    step = 1e-3
    for n in range(len(k)):
        body = ([x[n], lam[n]] if 'tau' not in parameters
                else [x[n], [0.9], lam[n], [-0.2]])
        state = np.concatenate(body + [[5.0 + n, 0.3]])  # t, l_t
        rates = rhs_function(state, pars=pars, time=k[n])

        def hamiltonian(t):
            shifted = state.copy()
            shifted[-2] = t
            return h_function(shifted, pars=pars, time=k[n])[0]
        central = (hamiltonian(state[-2] + step) - hamiltonian(state[-2] - step)) / (2 * step)
        assert abs(central) > 1e-8  # the Hamiltonian does depend on t here
        assert_allclose(rates[-1], -central, rtol=1e-6)
        p, ex, ey, _, _, lk = x[n]
        lon = k[n] + lk
        assert_allclose(rates[-2], p ** 1.5 / (1 + ex * np.cos(lon) + ey * np.sin(lon)) ** 2,
                        rtol=1e-13)


# ---- nothing changes when nothing depends on time -----------------------------------------

@pytest.mark.parametrize('key, timed', [((), False), (('j2',), True)])
def test_time_independent_forces_compile_the_equations_of_before(key, timed):
    """The systems of a steady force list are those of the Hamiltonian written here."""
    assert not integrators.clocked(key)
    x, lam = dynamics.state_variables()
    names = ('sigma',) + (('l_t',) if timed else ()) + (('j2_r2',) if key else ())
    par = {name: hy.par[i] for i, name in enumerate(names)}
    reference = dynamics.power_limited_hamiltonian(x, lam, hy.time, par['sigma'])
    if key:
        reference = reference + forces.J2.drift(
            x, hy.time, dynamics.primer_vector(x, lam, hy.time)[0], (par['j2_r2'],))
    if timed:
        reference = reference + par['l_t'] * dynamics.time_rate(x, hy.time)
    _, _, _, parameters, system, clock = integrators._power_limited_system(key, timed)
    assert clock is None and parameters == names
    assert system == dynamics.canonical_equations(reference, x, lam)
    layout = integrators.power_limited_variational(1e-12, key, timed).layout
    time_state = ('t',) if timed else ()
    assert layout.states == integrators.STATES + integrators.COSTATES + time_state
    ct_names = integrators.CT_PARAMETERS + names[1:]
    assert integrators.constant_thrust_parameters(key, timed) == ct_names
    ct_layout = integrators.constant_thrust_layout(True, key, timed=timed)
    assert ct_layout.states[-1] == ('t' if timed else 'K')
    system, _, _, _, _, _, _, factor = integrators._constant_thrust_system(
        'atan', True, 'hamiltonian', key, timed)
    assert factor is None and len(system) == 15
    assert not {'l_t'} & {str(v) for v, _ in system}


# ---- the shooting Jacobians of a clocked system -------------------------------------------

def test_explicit_jacobian_variations_equal_heyokas():
    """A clocked system's variational equations from its Jacobian are heyoka's var_ode_sys."""
    _, lam, _, parameters, system, clock = integrators._power_limited_system(SHADOWED, False)
    arguments = list(lam) + [clock[1]]
    explicit = integrators.variational_equations(system, arguments)
    reference = hy.var_ode_sys(system, arguments, order=1)
    assert [v for v, _ in explicit][:len(system)] == [v for v, _ in system]
    values = {'sigma': 1.3, 'j2_r2': 1e-3, 'push_accel': PUSH, 'push_rate': RATE,
              'test_shadow_smoothing': 0.05}
    pars = [values[name] for name in parameters]
    start = np.array([1.0, 0.1, -0.05, 0.1, 0.05, 0.2,  # x: an inclined ellipse
                      0.3, -0.2, 0.1, 0.05, -0.1, 0.02, 5.0, 0.3])  # lambda, t, l_t
    ends = []
    for variational in (explicit, reference):
        integrator = hy.taylor_adaptive(variational, [0.0] * len(explicit), tol=1e-15,
                                        compact_mode=True, pars=pars)
        seeds = np.zeros((len(system), len(arguments)))
        seeds[6:12, :6] = np.eye(6)  # lambda and l_t at departure
        seeds[13, 6] = 1.0
        integrator.state[:] = np.concatenate([start, seeds.ravel()])
        integrators.check_outcome(integrator.propagate_until(2.0), 'variations')
        ends.append(integrator.state.copy())
    assert np.max(np.abs(ends[0][len(system):])) > 1.0  # the sensitivities grew
    assert_allclose(ends[0], ends[1], rtol=1e-11, atol=1e-12 * np.max(np.abs(ends[1])))


def _both(monkeypatch):
    monkeypatch.setattr(forces, 'active',
                        lambda spec: ACTIVE(spec) + (TurningPush, TurningShadow))


@pytest.mark.parametrize('keys', [
    {},
    {'angular_range': 'free', 'final_longitude': 'free', 'time_of_flight_days': 3.0},
])
def test_clocked_power_limited_jacobian_matches_central_differences(keys, monkeypatch):
    """The l_t(K0) column and the l_t(K_f) = 0 or t(K_f) = T row, with the shadow on."""
    _both(monkeypatch)
    spec = spec_of(SEED_A, revolutions=1.5, solver={'eclipse_smoothing': 2.0}, **keys)
    problem = PowerLimitedEnd(spec)
    assert problem.conditions.unknowns[-1] == 'l_t'
    assert problem.conditions.rows[-1] == ('t' if keys else 'l_t')
    z = problem.conditions.join(LAMBDA0, problem.geometry.kf + 0.02, 0.01)
    value, jacobian = problem.shoot(z)
    expected = differences(problem.shoot, z)
    assert np.max(np.abs(expected[:, -1])) > 1e-3  # l_t(K0) moves the end
    assert_allclose(jacobian, expected, rtol=2e-6, atol=2e-8 * np.max(np.abs(expected)))


@pytest.mark.slow  # compiles the clocked constant-thrust systems with the shadow
def test_clocked_fuel_optimal_jacobian_matches_central_differences(monkeypatch):
    """In s with the moving end point, the clock after K among the states; fixed time."""
    _both(monkeypatch)
    spec = spec_of(SEED_C, revolutions=1.5, solver={'eclipse_smoothing': 2.0},
                   angular_range='free', time_of_flight_days=3.0)
    kind = problems.get('fuel_optimal')(spec)
    problem = ConstantThrustEnd(spec, costate_scale(spec), kind.throttle_form(),
                                kind.regularised, final_path(kind.stages()[0][1]))
    costates = np.array([0.14, 0.13, 0.002, -0.17, -0.003, -0.03, -0.13])
    z = problem.conditions.join(costates, problem.geometry.kf + 0.02, 0.01)
    value, jacobian = problem.shoot(z)
    expected = differences(problem.shoot, z)
    assert np.max(np.abs(expected[:, -1])) > 1e-3
    assert_allclose(jacobian, expected, rtol=2e-5, atol=2e-7 * np.max(np.abs(expected)))


# ---- a transfer under the push: free time, l_t(K_f) = 0 -----------------------------------

@pytest.fixture(scope='module')
def pushed():
    """Power-limited 3-revolution transfer of case A under the push, free flight time."""
    patch = pytest.MonkeyPatch()
    with_push(patch)
    spec = lc.load(SEED_A, ['revolutions=3'])
    solution = lc.solve(spec)
    yield spec, solution, patch
    patch.undo()


@pytest.mark.slow
def test_free_time_transfer_under_a_turning_push_is_certified(pushed):
    spec, solution, _ = pushed
    assert solution.converged, solution.message
    trajectory = solution.trajectory
    assert trajectory.clocked and trajectory.time_costate is not None
    end = trajectory.sample([trajectory.geometry.k0, trajectory.geometry.kf])
    final = trajectory.states([trajectory.geometry.k0, trajectory.geometry.kf])[-1]
    assert abs(final[trajectory.compiled.layout.index('l_t')]) < 1e-9  # transversality
    assert end['t'][-1] > 0.0
    cert = certificate.certify_solution(solution)
    assert cert.max_element_error < 1e-6
    # The push is not small: without it the same certificate misses by far more.
    control = trajectory.control_history(certificate.SAMPLES_PER_REVOLUTION)
    g = trajectory.geometry
    initial = np.concatenate([g.x0[:5], [g.k0]])
    without = certificate.certify_control(control, spec.units, initial, g.xf[:5],
                                          g.arrival_longitude,
                                          perturbations=certificate.spec_perturbations(spec)[:0])
    assert without.max_element_error > 1e3 * cert.max_element_error


@pytest.mark.slow
def test_no_fixed_flight_time_nearby_costs_less_than_the_free_one(pushed):
    """l_t(K_f) = 0 is the optimum over the flight time: J1(T* (1 +- 1%)) > J1(T*)."""
    spec, solution, _ = pushed
    assert solution.converged
    days = solution.summary()['time_of_flight_days']
    energy = solution.summary()['energy_cost_m2_s3']
    costs = []
    for factor in (0.99, 1.01):
        fixed = lc.parse({**spec.as_dict(), 'time_of_flight_days': days * factor})
        other = lc.solve(fixed)
        assert other.converged, other.message
        costs.append(other.summary()['energy_cost_m2_s3'])
    assert min(costs) > energy


# ---- the spec keys ------------------------------------------------------------------------

def base_dict(**keys):
    data = lc.load(SEED_A).as_dict()
    data.update(keys)
    return data


def test_epoch_is_converted_to_tdb_once():
    """The J2000 epoch, 2000-01-01T12:00:00 TT, is 11:58:55.816 UTC; |TDB - TT| < 1.7 ms."""
    jd = spec_module.epoch_tdb_jd('2000-01-01T11:58:55.816')
    assert abs(jd - 2451545.0) * 86400.0 < 2e-3


def test_sky_keys_round_trip_and_default_off():
    spec = lc.parse(base_dict(epoch_utc='2027-03-20T12:00:00', third_body={'sun': True}))
    assert spec.third_body == ('sun',) and spec.eclipses == 'none' and spec.time_dependent
    assert lc.parse(spec.as_dict()) == spec
    plain = lc.load(SEED_A)
    assert not plain.time_dependent and plain.epoch_utc is None
    assert plain.solver['eclipse_smoothing'] == spec_module.SOLVER_DEFAULTS['eclipse_smoothing']
    dated = lc.load(SEED_A, ['epoch_utc=2027-06-21T12:00:00'])  # YAML reads a datetime
    assert dated.epoch_utc == '2027-06-21T12:00:00'


def test_the_cylindrical_shadow_is_refused_with_its_reason():
    """Its sharpening stalls where an orbit grazes the cylinder (docs/validation.md)."""
    with pytest.raises(lc.SpecError) as error:
        lc.parse(base_dict(epoch_utc='2027-03-20T12:00:00', eclipses='cylindrical'))
    assert error.value.field == 'eclipses' and 'stalls' in error.value.reason


@pytest.mark.parametrize('keys, field', [
    ({'third_body': {'sun': True}}, 'epoch_utc'),
    ({'eclipses': 'conical'}, 'epoch_utc'),
    ({'epoch_utc': '2027-13-40T12:00:00'}, 'epoch_utc'),
    ({'epoch_utc': 'tomorrow'}, 'epoch_utc'),
    ({'epoch_utc': 20270320}, 'epoch_utc'),
    ({'epoch_utc': '2150-01-01T00:00:00'}, 'epoch_utc'),
    ({'epoch_utc': '2027-03-20T12:00:00+02:00'}, 'epoch_utc'),
    ({'third_body': {'sun': 'yes'}}, 'third_body.sun'),
    ({'third_body': {'jupiter': True}}, 'third_body.jupiter'),
    ({'eclipses': 'penumbral'}, 'eclipses'),
    ({'solver': {'eclipse_smoothing': 0.0}}, 'solver.eclipse_smoothing'),
    ({'solver': {'eclipse_smoothing': 0.002}}, 'solver.eclipse_smoothing'),  # MIN_SMOOTHING
    ({'solver': {'eclipse_smoothing': 20.0}}, 'solver.eclipse_smoothing'),
    ({'epoch_utc': '2027-03-20T12:00:00', 'third_body': {'sun': True},
      'time_of_flight_days': 401.0}, 'time_of_flight_days'),  # past ephemeris.FIT_DAYS
])
def test_invalid_sky_keys_name_the_field(keys, field):
    with pytest.raises(lc.SpecError) as error:
        lc.parse(base_dict(**keys))
    assert error.value.field == field


# ---- a transfer through the shadow --------------------------------------------------------

@pytest.mark.slow
def test_power_limited_transfer_through_a_turning_shadow(monkeypatch):
    """The shadow enters at 0.08 DU and is sharpened to 0.01 DU; eclipses cost energy."""
    monkeypatch.setattr(forces, 'active', lambda spec: ACTIVE(spec) + (TurningShadow,))
    # The polish at 1e-14: before the steps ended at the edges (`integrators.edge_events`)
    # it stopped at a residual of 7e-4 (docs/validation.md, "Time as a state").
    spec = lc.load(SEED_A, ['revolutions=3', 'solver.eclipse_smoothing=1.0'])
    solution = lc.solve(spec)
    assert solution.converged, solution.message
    summary = solution.summary()
    stages = [stage['stage'] for stage in summary['stages']]
    assert stages.count('sharpen_eclipses') == 2 and stages[-1] == 'polish'  # 8 -> 2 -> 1
    assert summary['max_residual'] < 1e-10
    assert summary['eclipse_count'] >= 1 and summary['time_in_shadow_days'] > 0.0
    profile = solution.profile(1.0)
    trajectory = solution.trajectory
    hard = [TurningShadow.hard(r / spec.units.length_m, (), t / spec.units.time_s)
            for r, t in zip(profile.position_m, profile.time_s)]
    # At 0.01 DU (420 km) the smoothed shadow is the hard one away from its edges, and the
    # passages counted are those of the hard shadow.
    hard = np.array(hard)
    assert np.mean(np.abs(profile.shadow - hard) < 1e-3) > 0.9
    dark = hard < 0.5
    assert summary['eclipse_count'] == np.count_nonzero(dark[1:] & ~dark[:-1]) + dark[0]
    monkeypatch.setattr(forces, 'active', ACTIVE)
    sunlit = lc.solve(spec)
    assert summary['energy_cost_m2_s3'] > sunlit.summary()['energy_cost_m2_s3']
    assert trajectory.clocked


@pytest.mark.slow  # about 30 s: the sky's systems compile, the shadow is sharpened
def test_fuel_optimal_transfer_through_the_earths_shadow_certifies(tmp_path):
    """
    Through the conical shadow at the equinox, as a user asks for it: converged, certified.

    The certificate flies the control in Cartesian coordinates with pyerfa's Sun and the
    hard conical shadow (independent of the solver's fitted Sun and smoothed factor) and
    spends the solver's propellant; the transfer is dearer than in sunlight (a control in
    the shadow is one in sunlight with the throttle nu delta in [0, 1]).
    """
    five = ['spacecraft.thrust_n=4', 'revolutions=5']  # 7 days through 5 eclipses
    spec = lc.load(SEED_C, five + ['epoch_utc=2027-03-20T12:00:00', 'eclipses=conical'])
    solution = lc.solve(spec)
    assert solution.converged, solution.message
    summary = solution.summary()
    assert summary['max_residual'] < 1e-10
    assert summary['eclipse_count'] >= 3 and summary['time_in_shadow_days'] > 0.1
    cert = summary['certificate']
    assert cert['passes'] and cert['max_element_error'] < 1e-6, cert
    assert abs(cert['longitude_error_rad']) < 1e-6, cert
    assert cert['final_mass_kg'] == pytest.approx(summary['final_mass_kg'], abs=1e-5)
    # profile.csv alone (its rows across the penumbrae) flies as well: 4.4e-6 when it had
    # a row a degree only (docs/validation.md, "Solution files flown again").
    flown = replay.certify_profile(storage.load(storage.save(solution, tmp_path / 'shadow')))
    assert flown.max_element_error < 1e-6 and abs(flown.longitude_error_rad) < 1e-6
    assert flown.final_mass_kg == pytest.approx(summary['final_mass_kg'], abs=1e-4)
    sunlit = lc.solve(lc.load(SEED_C, five))
    assert sunlit.converged and summary['final_mass_kg'] < sunlit.summary()['final_mass_kg']


@pytest.mark.slow  # compiles the clocked power-limited extremal with the conical shadow (8 s)
def test_the_power_limited_control_through_the_shadow_retraces_the_extremal():
    """
    A power-limited extremal through 3 eclipses at the equinox, flown from its control alone.

    Its acceleration is nu times that of the full power (the smoothed factor of the solver):
    across a penumbra it falls to zero within minutes, and the history is cut at the
    penumbrae (`PowerLimitedTrajectory.penumbrae`), flown in Cartesian coordinates with no
    force but the Earth's, it reaches the extremal's own end. One spline over the transfer
    missed it by 1.6e-4 (elements) and 2.2e-4 rad, the cut control by 5e-12 and 4e-11 rad
    (docs/validation.md, "The power-limited transfer through the shadow").
    """
    spec = spec_of(SEED_A, revolutions=3, epoch_utc='2027-03-20T12:00:00', eclipses='conical')
    trajectory = PowerLimitedTrajectory(spec, LAMBDA0, costate_scale(spec), None, 0.0)
    assert len(trajectory.penumbrae()) == 6  # an eclipse a revolution: in and out
    control = trajectory.control_history(certificate.SAMPLES_PER_REVOLUTION)
    assert len(control.arcs) == 13
    cert, _ = _fly_to_own_end(trajectory, control, spec)
    assert cert.max_element_error < 1e-10
    assert abs(cert.longitude_error_rad) < 1e-9
    # The rows of profile.csv (a degree of K, and storage.PENUMBRA_ROWS across a penumbra)
    # rebuild it too when cut at the penumbrae; one spline through the same rows cannot.
    g = trajectory.geometry
    k = storage.profile_longitudes(trajectory, np.linspace(g.k0, g.kf, 1081))
    rows = trajectory.profile_at(k)
    penumbrae = certificate.penumbra_passages(k, rows.shadow)
    assert len(penumbrae) == 6
    cut = replay.acceleration_control(rows.time_s, k, rows.accel_rtn_m_s2, penumbrae)
    whole = replay.acceleration_control(rows.time_s, k, rows.accel_rtn_m_s2, [])
    cut_error = _fly_to_own_end(trajectory, cut, spec)[0].max_element_error
    assert cut_error < 1e-8
    assert _fly_to_own_end(trajectory, whole, spec)[0].max_element_error > 100 * cut_error


def _fly_to_own_end(trajectory, control, spec):
    """Certify `control` against the extremal's own end: (Certificate, the end's sample)."""
    g = trajectory.geometry
    end = trajectory.sample([g.kf])
    initial = np.concatenate([g.x0[:5], [g.k0]])
    cert = certificate.certify_control(control, spec.units, initial, end['mee_lk'][0, :5],
                                       g.kf + end['mee_lk'][0, 5],
                                       perturbations=certificate.spec_perturbations(spec))
    return cert, end


class SmoothedTurningShadow(TurningShadow):
    """The turning shadow whose certificate form is its smoothed factor (the solver's own)."""

    name = 'test_smoothed_turning_shadow'

    @staticmethod
    def hard(r, values, t):
        """Evaluate `TurningShadow.factor` in numpy at r [DU] and t [TU]."""
        (eps,) = values
        sun = np.array([math.cos(SUN_RATE * t), math.sin(SUN_RATE * t), 0.0])
        along = r @ sun
        off = math.sqrt(r @ r - along ** 2)
        behind = 0.5 * (1.0 + math.tanh(-along / eps))
        inside = 0.5 * (1.0 + math.tanh((EARTH_RADIUS - off) / eps))
        return 1.0 - behind * inside


forces.register(SmoothedTurningShadow)


@pytest.mark.slow  # compiles the clocked constant-thrust systems with the shadow (6 s)
def test_the_certificate_with_the_solvers_shadow_retraces_the_extremal(monkeypatch):
    """
    Flown with the solver's own factor, a fuel-optimal extremal's control reaches its own end.

    Across the shadow's edge (42 km wide here) the costates and the thrust direction turn
    within seconds; the control is cut at the edges (`ConstantThrustTrajectory.penumbrae`).
    One spline over each whole thrust arc missed this end by 3e-8 (elements) and 9e-8 rad
    (longitude), the cut control by 3e-10 and 5e-10 rad (docs/validation.md, "The Earth's
    shadow in the seed cases": the floor of case F).
    """
    monkeypatch.setattr(forces, 'active',
                        lambda spec: ACTIVE(spec) + (SmoothedTurningShadow,))
    spec = spec_of(SEED_C, revolutions=3.0, solver={'eclipse_smoothing': 0.1})
    kind = problems.get('fuel_optimal')(spec)
    problem = ConstantThrustEnd(spec, costate_scale(spec), kind.throttle_form(),
                                kind.regularised, final_path(kind.stages()[-1][1]))
    costates = np.array([0.14, 0.13, 0.002, -0.17, -0.003, -0.03, -0.13])
    problem = problem.solved(problem.conditions.join(costates[problem.free],
                                                     problem.geometry.kf, 0.01))
    trajectory = ConstantThrustTrajectory(problem, costates)
    control = trajectory.control_history(certificate.SAMPLES_PER_REVOLUTION)
    assert len(control.arcs) > len(trajectory.thrust_arcs())  # penumbrae inside thrust arcs
    cert, end = _fly_to_own_end(trajectory, control, spec)
    assert cert.max_element_error < 2e-9
    assert abs(cert.longitude_error_rad) < 2e-9
    assert cert.final_mass_kg == pytest.approx(end['mass'][0] * spec.units.mass_kg, rel=1e-9)
