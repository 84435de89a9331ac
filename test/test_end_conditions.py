"""
End conditions past the paper's: free final longitude, free angular range, fixed flight time.

Derivatives: the terminal residual's Jacobian (with the K_f column and the time costate)
against central differences, for the power-limited system in K and the constant-thrust
systems in s and in K. Solutions on case A (20 revolutions, power-limited): a freed end
cannot do worse than the paper's, each transversality condition holds, the flight time
fixed at the free-time optimum gives the free-time solution back with a zero time costate
(Petukhov 2019, conclusion), and the certificate checks the conditions imposed.
"""

import math

import lowthrust_core as lc
from lowthrust_core import certificate, continuation, end_conditions, problems
from lowthrust_core import spec as spec_module
from lowthrust_core.constant_thrust import ConstantThrustEnd, final_path
from lowthrust_core.power_limited import costate_scale, PowerLimitedEnd
import numpy as np
from numpy.testing import assert_allclose
import pytest

SEED_A = 'config/transfers/seed_om_20rev.yaml'
SEED_C = 'config/transfers/seed_ot_20rev.yaml'
LAMBDA0 = np.array([0.391, 0.439, 0.00529, -0.586, -0.00354, -0.0705])
"""Initial costates near the 20-revolution case A solution (sigma = T c scaling)."""


def spec_of(path, **keys):
    return spec_module.parse({**lc.load(path).as_dict(), **keys})


def differences(shoot, z, step=1e-6):
    """Central differences of the residual of shoot(z) -> (R, dR/dz)."""
    columns = []
    for j in range(len(z)):
        h = step * max(1.0, abs(z[j]))
        plus, minus = z.copy(), z.copy()
        plus[j] += h
        minus[j] -= h
        columns.append((shoot(plus)[0] - shoot(minus)[0]) / (2.0 * h))
    return np.array(columns).T


@pytest.mark.parametrize('keys', [
    {'angular_range': 'free', 'time_of_flight_days': 3.0},
    {'angular_range': 'free', 'final_longitude': 'free', 'time_of_flight_days': 3.0},
    {'final_longitude': 'free'},
])
def test_power_limited_end_jacobian_matches_central_differences(keys):
    spec = spec_of(SEED_A, revolutions=1.5, **keys)
    problem = PowerLimitedEnd(spec)
    z = problem.conditions.join(LAMBDA0, problem.geometry.kf + 0.02, 0.01)
    value, jacobian = problem.shoot(z)
    assert len(value) == len(z) == len(problem.conditions.rows)
    expected = differences(problem.shoot, z)
    assert np.max(np.abs(expected)) > 1e-2  # the check is not vacuous
    assert_allclose(jacobian, expected, rtol=2e-6, atol=2e-8 * np.max(np.abs(expected)))


@pytest.mark.parametrize('problem_name, keys', [
    ('fuel_optimal', {'angular_range': 'free', 'time_of_flight_days': 3.0}),
    pytest.param('fuel_optimal', {'final_longitude': 'free'}, marks=pytest.mark.slow),
    ('min_time', {'angular_range': 'free', 'final_longitude': 'free'}),
])
def test_constant_thrust_end_jacobian_matches_central_differences(problem_name, keys):
    """In s with the moving end point (fuel-optimal) and in K (minimum time)."""
    spec = spec_of(SEED_C, problem=problem_name, revolutions=1.5, **keys)
    kind = problems.get(problem_name)(spec)
    problem = ConstantThrustEnd(spec, costate_scale(spec), kind.throttle_form(),
                                kind.regularised, final_path(kind.stages()[0][1]))
    costates = np.array([0.14, 0.13, 0.002, -0.17, -0.003, -0.03, -0.13])
    z = problem.conditions.join(costates, problem.geometry.kf + 0.02, 0.01)
    value, jacobian = problem.shoot(z)
    assert len(value) == len(z)
    expected = differences(problem.shoot, z)
    assert np.max(np.abs(expected)) > 1e-2
    assert_allclose(jacobian, expected, rtol=2e-5, atol=2e-7 * np.max(np.abs(expected)))


@pytest.fixture(scope='module')
def paper():
    return lc.solve(lc.load(SEED_A))


def energy(solution):
    return solution.summary()['energy_cost_m2_s3']


def final_costates(solution):
    g = solution.trajectory.geometry
    return solution.trajectory.sample([g.kf])['costates'][-1]


def test_free_final_longitude_does_not_cost_more_and_frees_l_lk(paper):
    solution = lc.solve(lc.load(SEED_A, ['final_longitude=free']))
    assert solution.converged, solution.message
    assert energy(solution) <= energy(paper)
    assert abs(final_costates(solution)[5]) <= 1e-10
    assert solution.certificate is None
    cert = certificate.certify_solution(solution)
    assert cert.max_element_error <= 1e-6
    assert abs(cert.longitude_error_rad) <= 1e-6  # against its own arrival longitude


def test_fixed_arrival_longitude_with_a_free_range(paper):
    """K_f + L_K(K_f) = L0 + 360 deg x 20 and H(K_f) + l_LK(K_f) = 0: J not above the paper's."""
    solution = lc.solve(lc.load(SEED_A, ['angular_range=free']))
    assert solution.converged, solution.message
    summary = solution.summary()
    assert summary['energy_cost_m2_s3'] <= energy(paper)
    arrival = paper.trajectory.geometry.arrival_longitude
    assert_allclose(math.radians(summary['final_true_longitude_deg']), arrival, rtol=0,
                    atol=1e-10)
    assert summary['revolutions'] != 20.0  # L_K(K_f) no longer zero: K_f moved
    cert = certificate.certify_solution(solution)
    assert cert.max_element_error <= 1e-6
    assert abs(cert.longitude_error_rad) <= 1e-6


def test_flight_time_fixed_at_the_free_time_optimum_gives_it_back(paper):
    """The paper's claim: with K as variable the free flight time is optimal by itself."""
    days = paper.summary()['time_of_flight_days']
    solution = lc.solve(lc.load(SEED_A, [f'time_of_flight_days={days!r}']))
    assert solution.converged, solution.message
    summary = solution.summary()
    assert_allclose(summary['energy_cost_m2_s3'], energy(paper), rtol=1e-9)
    assert abs(summary['time_costate']) <= 1e-8
    # the row t(K_f) = T is relative to T (end_conditions.EndConditions.time_scale): met to
    # the residual tolerance of the solve, relative
    tolerance = solution.spec.solver['residual_tolerance']
    assert_allclose(summary['time_of_flight_days'], days, rtol=tolerance)


def test_free_end_names_its_unknowns_and_conditions():
    spec = lc.load(SEED_A, ['angular_range=free', 'time_of_flight_days=30'])
    problem = problems.get(spec.problem)(spec)
    assert problem.unknown_names()[-2:] == (end_conditions.K_FINAL, 'l_t')
    assert problem.condition_names()[-3:] == ('L', end_conditions.HAMILTONIAN_ROW, 't')


@pytest.mark.parametrize('overrides, field', [
    (['final_longitude=free', 'angular_range=free'], 'time_of_flight_days'),
    (['problem=fuel_optimal', 'final_longitude=free', 'angular_range=free'],
     'time_of_flight_days'),
    (['problem=min_time', 'final_longitude=free', 'angular_range=free',
      'time_of_flight_days=90'], 'time_of_flight_days'),
    (['final_longitude=anywhere'], 'final_longitude'),
    (['angular_range=3'], 'angular_range'),
    (['time_of_flight_days=-1'], 'time_of_flight_days'),
    (['time_of_flight_days=.nan'], 'time_of_flight_days'),
    (['initial_orbit.inclination_deg=0', 'target_orbit.inclination_deg=0',
      'angular_range=free'], 'angular_range'),
])
def test_invalid_end_conditions_name_the_field(overrides, field):
    with pytest.raises(lc.SpecError) as error:
        lc.load(SEED_A, overrides)
    assert error.value.field == field


def test_saved_spec_round_trips_the_end_conditions():
    spec = lc.load(SEED_A, ['final_longitude=free', 'angular_range=free',
                            'time_of_flight_days=30.5'])
    again = spec_module.parse(spec.as_dict())
    assert (again.final_longitude, again.angular_range, again.time_of_flight_days) == (
        'free', 'free', 30.5)


@pytest.mark.slow
def test_case_c_fixed_arrival_longitude_gains_mass():
    """Case C: the physical fixed-arrival problem ends heavier than the paper's (904.3991 kg)."""
    paper_c = lc.solve(lc.load(SEED_C))
    free = lc.solve(lc.load(SEED_C, ['angular_range=free']))
    assert free.converged, free.message
    gain_kg = free.summary()['final_mass_kg'] - paper_c.summary()['final_mass_kg']
    assert gain_kg >= 0.0
    assert free.certificate['max_element_error'] <= 1e-6
    assert abs(free.certificate['longitude_error_rad']) <= 1e-6


def test_free_range_optimum_is_the_minimum_over_fixed_ranges():
    """
    The transversality condition H + l_LK = 0 picks the best K_f: an independent scan.

    At K_f fixed near the free-range optimum (the H row and the K_f column dropped), Newton
    meets the same arrival longitude; J is higher on both sides, and the vertex of the
    parabola through three values, extrapolated to a zero step, is the free-range K_f.
    """
    spec = lc.load(SEED_A, ['revolutions=3', 'angular_range=free'])
    free = lc.solve(spec)
    assert free.converged, free.message
    problem = PowerLimitedEnd(spec)
    conditions = problem.conditions
    k_best = free.trajectory.geometry.kf
    keep = [i for i, row in enumerate(conditions.rows) if row != end_conditions.HAMILTONIAN_ROW]
    column = conditions.unknowns.index(end_conditions.K_FINAL)
    start = free.costates[problem.geometry.free]

    def energy_at(k_final):
        costates = start.copy()
        for _ in range(20):
            value, jacobian = problem.shoot(conditions.join(costates, k_final, 0.0))
            value, jacobian = value[keep], np.delete(jacobian[keep], column, axis=1)
            if np.max(np.abs(value)) < 1e-12:
                break
            costates = costates - np.linalg.solve(jacobian, value)
        assert np.max(np.abs(value)) < 1e-12
        trajectory = problems.get(spec.problem)(spec).trajectory(
            problem.full_costates(costates), k_final)
        return trajectory.sample([trajectory.geometry.k0, k_final])['energy'][-1]

    def vertex(step):
        j_minus, j_best, j_plus = (energy_at(k_best + d) for d in (-step, 0.0, step))
        assert j_minus > j_best < j_plus
        return k_best + 0.5 * step * (j_minus - j_plus) / (j_minus - 2.0 * j_best + j_plus)

    # The parabola's vertex is off by O(step^2) (the cubic term): Richardson removes it.
    coarse, fine = vertex(0.01), vertex(0.005)
    assert abs(fine - k_best) < abs(coarse - k_best)
    assert abs((4.0 * fine - coarse) / 3.0 - k_best) < 1e-5


@pytest.mark.parametrize('path, keys', [
    (SEED_A, {'angular_range': 'free', 'time_of_flight_days': 3.0}),
    (SEED_C, {'angular_range': 'free', 'time_of_flight_days': 3.0}),
    (SEED_C, {'problem': 'min_time', 'angular_range': 'free', 'final_longitude': 'free'}),
])
def test_residual_alone_equals_the_variational_residual(path, keys):
    """The cheap residual (extremal without variations) is the one of the shooting function."""
    spec = spec_of(path, revolutions=1.5, **keys)
    kind = problems.get(spec.problem)(spec)
    if not kind.requires_thruster:  # the power-limited problem
        problem, costates = PowerLimitedEnd(spec), LAMBDA0
        cheap = problem.terminal_residual
    else:
        problem = ConstantThrustEnd(spec, costate_scale(spec), kind.throttle_form(),
                                    kind.regularised, final_path(kind.stages()[0][1]))
        costates = np.array([0.14, 0.13, 0.002, -0.17, -0.003, -0.03, -0.13])
        cheap = problem.terminal_residual
    z = problem.conditions.join(costates, problem.geometry.kf + 0.02, 0.01)
    assert_allclose(cheap(z), problem.shoot(z)[0], rtol=1e-10, atol=1e-12)


def test_a_carried_jacobian_reaches_the_root_without_a_variational_propagation():
    """
    A residual homotopy started from a neighbour's Jacobian solves R = 0 by residuals alone.

    R(z) = A z + z^3 / 10 - b, the Jacobian carried that of another b's root (A + 3 diag(z^2)
    / 10 there, as a sharpening correction carries the last one's): the continuation ends at
    the root Newton finds with the exact Jacobian, R(z_start) propagated once, shoot (the
    propagation with variational equations) never called.
    """
    a = np.array([[3.0, 1.0, 0.2], [0.5, 2.0, -0.4], [0.1, -0.3, 1.5]])
    b_old, b_new = np.array([1.0, -0.5, 0.3]), np.array([1.2, -0.4, 0.45])
    calls = {'shoot': 0, 'residual': 0}

    def residual_of(b):
        return lambda z: a @ z + z ** 3 / 10.0 - b

    def jacobian(z):
        return a + np.diag(3.0 * z ** 2 / 10.0)

    def newton(b, z):
        for _ in range(50):
            z = z - np.linalg.solve(jacobian(z), residual_of(b)(z))
        return z

    def shoot(z):
        calls['shoot'] += 1
        return residual_of(b_new)(z), jacobian(z)

    def residual_only(z):
        calls['residual'] += 1
        return residual_of(b_new)(z)

    z_start = newton(b_old, np.zeros(3))
    system = end_conditions.ResidualHomotopy(shoot, residual_only, z_start,
                                             jacobian=jacobian(z_start))
    settings = continuation.ContinuationSettings(
        initial_step=0.25, min_step=1e-4, corrector_tolerance=1e-9, final_tolerance=1e-12,
        max_newton_iterations=8, time_budget_s=60.0)
    result = continuation.continue_to_one(system, z_start, settings, start=system.carried)
    assert result.converged, result.message
    assert_allclose(result.z, newton(b_new, z_start), rtol=0, atol=1e-11)
    assert calls['shoot'] == 0
    assert calls['residual'] == result.residual_evaluations  # z_start's served twice, once made


@pytest.mark.slow
def test_a_variant_restarts_in_one_stage_from_its_restart_costates():
    """Costates, K_f and l_t of a fixed-time free-range solution warm-start a neighbour."""
    overrides = ['spacecraft.thrust_n=4.0', 'revolutions=5', 'angular_range=free']
    first = lc.solve(lc.load(SEED_C, overrides))
    assert first.converged, first.message
    days = first.summary()['time_of_flight_days'] * 1.005
    spec = lc.load(SEED_C, overrides + [f'time_of_flight_days={days!r}'])
    seed = lc.solve(spec)
    assert seed.converged, seed.message
    restart = seed.restart_costates()
    assert len(restart) == 7 + 2
    neighbour = lc.solve(lc.load(SEED_C, overrides + [f'time_of_flight_days={days * 1.002!r}']),
                         initial_costates=restart)
    assert neighbour.converged, neighbour.message
    assert [stage['stage'] for stage in neighbour.stats['stages']] == ['warm_start']
    assert neighbour.summary()['time_of_flight_days'] == pytest.approx(days * 1.002, rel=1e-10)
    assert neighbour.stats['propagations'] <= 6
