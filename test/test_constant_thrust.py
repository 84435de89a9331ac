"""
Constant-thrust problems: fuel-optimal (case C) and minimum-time, closing every loop.

Derivatives: the symbolic canonical equations against the complex step of a Hamiltonian
written here in numpy, and the variational Jacobian of the shooting function (with the
moving-end-point correction in s) against central differences. Solutions: the bang-bang
control flown in Cartesian coordinates in time (certificate), the mass against the thrust
arcs, the fuel-optimal mass against the minimum-time one, independence of the integrator
tolerance and of eps_S, clean failures.
"""

import math
import pathlib

import lowthrust_core as lc
from lowthrust_core import certificate, integrators, problems, spec as spec_module
import numpy as np
from numpy.testing import assert_allclose
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SEED_C = ROOT / 'config/transfers/seed_ot_20rev.yaml'


def hamiltonian_numpy(x, m, lam, l_m, k, throttle, thrust, c, sigma, weight):
    """(1 - w) H1 + w H2 (docs/method.md, sections 1-4), written independently of dynamics.py."""
    p, ex, ey, ix, iy, lk = x
    l_p, l_ex, l_ey, l_ix, l_iy, l_lk = lam
    lon = k + lk
    q = 1 + ex * np.cos(lon) + ey * np.sin(lon)
    xi = ix * np.sin(lon) - iy * np.cos(lon)
    s2 = 1 + ix ** 2 + iy ** 2
    a_r = q * (np.sin(lon) * l_ex - np.cos(lon) * l_ey)
    a_t = (2 * p * l_p + ((q + 1) * np.cos(lon) + ex) * l_ex
           + ((q + 1) * np.sin(lon) + ey) * l_ey)
    a_n = xi * (-ey * l_ex + ex * l_ey + l_lk) + s2 / 2 * (np.cos(lon) * l_ix + np.sin(lon) * l_iy)
    a2 = a_r ** 2 + a_t ** 2 + a_n ** 2
    switching = np.sqrt(p) / (q * m) * np.sqrt(a2) - (l_m + 1) / c
    h1 = sigma * p ** 2.5 / (2 * q ** 4) * a2
    h2 = throttle * thrust * p ** 1.5 / q ** 2 * switching
    return (1 - weight) * h1 + weight * h2, switching


SMOOTHINGS = {
    'atan': lambda s, eps: 0.5 * (1 + 2 / math.pi * math.atan(s / eps)),       # eq. 26
    'rational': lambda s, eps: 0.5 * (s / (abs(s) + eps) + 1),                  # eq. 25
    'logistic': lambda s, eps: 1 / (1 + math.exp(-s / eps)),                    # eq. 27
    'tanh': lambda s, eps: 0.5 * (1 + math.tanh(s / eps)),                      # eq. 28
}
"""The smoothed throttles of Petukhov (2019), written from the paper's equations."""


def complex_step_rhs(state, k, eps, thrust, c, sigma, weight, form):
    """dz/dK = (dH/dlambda, -dH/dx) by the complex step, delta(S) frozen at the point."""
    def h(z, throttle):
        return hamiltonian_numpy(z[:6], z[6], z[7:13], z[13], k, throttle, thrust, c, sigma,
                                 weight)
    _, switching = h(state, 1.0)
    throttle = 1.0 if form == 'full' else SMOOTHINGS[form](switching, eps)
    gradient = np.empty(14)
    for i in range(14):
        z = state.astype(complex)
        z[i] += 1e-30j
        gradient[i] = h(z, throttle)[0].imag / 1e-30
    return np.concatenate([gradient[7:14], -gradient[:7]])


@pytest.fixture(scope='module')
def seed_spec():
    return lc.load(SEED_C)


@pytest.fixture(scope='module')
def seed_solution(seed_spec):
    return lc.solve(seed_spec)


def first_stage(spec):
    """Return the shooting function of the spec's constant-thrust problem, at its first stage."""
    kind = problems.get(spec.problem)(spec)
    problem = kind.shooting(spec)
    problem.set_stage(*kind.stages()[0][1])
    return problem


def sample_point(spec):
    problem = first_stage(spec)
    state = np.concatenate([problem.geometry.x0 + [0.01, 0.02, -0.01, 0.03, 0.02, 0.001],
                            [0.93], [0.14, 0.13, 0.01, -0.17, -0.02, -0.03], [-0.12]])
    return problem, state


@pytest.mark.parametrize('form, tau', [('atan', 0.0), ('atan', 0.4), ('atan', 1.0),
                                       ('rational', 0.4), ('logistic', 0.4), ('tanh', 0.4)])
def test_fuel_optimal_canonical_equations_match_complex_step(seed_spec, form, tau):
    problem, state = sample_point(seed_spec)
    k = problem.geometry.k0 + 1.3
    pars = np.array(problem.parameters(tau))
    rhs = integrators.constant_thrust_variational(1e-14, form, True).functions['rhs']
    values = rhs(np.append(state, k), pars=pars[:rhs.nparams])
    in_k = values[:14] / values[14]
    p = problem.pars
    eps = p['eps0'] + p['eps1'] * tau
    expected = complex_step_rhs(state, k, eps, p['thrust'], p['exhaust_velocity'], p['sigma'],
                                tau, form)
    assert_allclose(in_k, expected, rtol=1e-11, atol=1e-13)
    _, switching = hamiltonian_numpy(state[:6], state[6], state[7:13], state[13], k, 1.0,
                                     p['thrust'], p['exhaust_velocity'], p['sigma'], tau)
    assert_allclose(values[14], math.sqrt(switching ** 2 + p['eps_s0'] + p['eps_s1'] * eps ** 2),
                    rtol=1e-13)


def test_min_time_canonical_equations_match_complex_step(seed_spec):
    spec = spec_module.parse({**seed_spec.as_dict(), 'problem': 'min_time'})
    problem, state = sample_point(spec)
    k = problem.geometry.k0 + 2.1
    tau = 0.7
    rhs = integrators.constant_thrust_variational(1e-14, 'full', False).functions['rhs']
    pars = np.array(problem.parameters(tau))[:rhs.nparams]
    values = rhs(state, pars=pars, time=k)
    p = problem.pars
    expected = complex_step_rhs(state, k, None, p['thrust'], p['exhaust_velocity'], p['sigma'],
                                tau, 'full')
    assert_allclose(values, expected, rtol=1e-11, atol=1e-13)


@pytest.mark.parametrize('problem_name, tau', [('fuel_optimal', 0.5), ('fuel_optimal', 1.0),
                                               ('min_time', 0.6)])
def test_shooting_jacobian_matches_central_differences(seed_spec, problem_name, tau):
    """Variational Jacobian (with the moving end point in s) vs differences, 1.5 revolutions."""
    spec = spec_module.parse({**seed_spec.as_dict(), 'problem': problem_name,
                              'revolutions': 1.5})
    problem = first_stage(spec)
    z = np.array([0.14, 0.13, 0.002, -0.17, -0.003, -0.03, -0.13])[problem.free]
    y, jac, y_tau = problem.shoot(z, tau)
    differences = np.empty_like(jac)
    for j in range(len(z)):
        h = 1e-6 * max(1.0, abs(z[j]))
        plus, minus = z.copy(), z.copy()
        plus[j] += h
        minus[j] -= h
        differences[:, j] = (problem.shoot(plus, tau)[0] - problem.shoot(minus, tau)[0]) / (2 * h)
    assert_allclose(jac, differences, rtol=2e-6, atol=2e-8)
    h = 1e-6
    tau_difference = (problem.shoot(z, tau + h)[0] - problem.shoot(z, tau - h)[0]) / (2 * h)
    assert_allclose(y_tau, tau_difference, rtol=2e-6, atol=2e-8)
    assert_allclose(problem.terminal(z, tau), y, rtol=1e-12, atol=1e-14)


@pytest.mark.slow
def test_case_c_converges_bang_bang(seed_solution):
    assert seed_solution.converged, seed_solution.message
    assert seed_solution.max_residual <= 1e-9
    assert seed_solution.tau == 1.0
    throttle = seed_solution.profile(1.0).throttle
    assert np.mean((throttle > 0.01) & (throttle < 0.99)) < 0.01
    summary = seed_solution.summary()
    assert summary['thrust_arc_count'] == len(summary['thrust_arcs']) > 1
    for key in ('final_mass_kg', 'propellant_kg', 'thrust_arcs'):
        assert summary[key] is not None


@pytest.mark.slow
def test_case_c_certificate_flies_the_bang_bang_control_to_geo(seed_solution):
    cert = seed_solution.certificate
    assert cert['max_element_error'] <= certificate.PASS_TOLERANCE
    final_mass = seed_solution.profile(5.0).mass_kg[-1]
    assert abs(cert['final_mass_kg'] - final_mass) <= 0.01


@pytest.mark.slow
def test_120_thrust_arcs_certify_at_the_default_final_smoothing():
    """
    Case A's data over 80 revolutions, fuel-optimal: its on/off control flown passes.

    The longest of the paper's fuel-optimal cases in `make test` (120 thrust arcs): at
    solver.final_smoothing 1e-8 it missed the target by 2.1e-6 (docs/validation.md, "The
    certificate at the default final smoothing").
    """
    solution = lc.solve(lc.load(ROOT / 'config/transfers/seed_mintime_80rev.yaml',
                                ['problem=fuel_optimal']))
    assert solution.converged, solution.message
    summary = solution.summary()
    assert summary['thrust_arc_count'] > 100
    assert summary['certificate_passes'], summary['certificate']
    assert abs(summary['certificate']['final_mass_kg'] - summary['final_mass_kg']) <= 1e-3


@pytest.mark.slow
def test_case_c_propellant_is_thrust_over_c_times_thrusting_time(seed_spec, seed_solution):
    """The mass equation closes on the thrust arcs: m0 - mf = T/c sum(arc durations)."""
    summary = seed_solution.summary()
    on_time_s = 86400.0 * sum(a['end_time_days'] - a['start_time_days']
                              for a in summary['thrust_arcs'])
    craft = seed_spec.spacecraft
    expected = craft.thrust_n / craft.exhaust_velocity_m_s * on_time_s
    assert_allclose(summary['propellant_kg'], expected, rtol=1e-6)


@pytest.mark.slow
def test_min_time_thrusts_throughout_and_uses_more_propellant(seed_spec, seed_solution):
    spec = spec_module.parse({**seed_spec.as_dict(), 'problem': 'min_time'})
    solution = lc.solve(spec)
    assert solution.converged, solution.message
    assert solution.max_residual <= 1e-9
    profile = solution.profile(2.0)
    assert np.all(profile.throttle == 1.0)
    craft = spec.spacecraft
    expected_mass = craft.mass_kg - craft.thrust_n / craft.exhaust_velocity_m_s * profile.time_s
    assert_allclose(profile.mass_kg, expected_mass, rtol=1e-10)
    assert solution.summary()['thrust_arc_count'] == 1
    assert solution.certificate['max_element_error'] <= 1e-5
    fuel_optimal_mass = seed_solution.profile(5.0).mass_kg[-1]
    assert fuel_optimal_mass > profile.mass_kg[-1]
    assert seed_solution.profile(5.0).time_s[-1] > profile.time_s[-1]


@pytest.mark.slow
@pytest.mark.parametrize('settings', [{'integrator_tolerance': 1e-12}, {'eps_s': 1e-12}])
def test_final_mass_is_numerically_settled(seed_spec, seed_solution, settings):
    """Warm-started from the reference solution on other numerics: same mass to 1e-4 kg."""
    spec = seed_spec.with_solver(**settings)
    solution = lc.solve(spec, initial_costates=seed_solution.costates)
    assert solution.converged, solution.message
    assert solution.stats['propagations'] <= 4
    assert abs(solution.profile(5.0).mass_kg[-1] - seed_solution.profile(5.0).mass_kg[-1]) \
        <= 1e-4


def test_thrust_too_low_fails_cleanly_within_budget(seed_spec):
    spec = spec_module.parse({**seed_spec.as_dict(),
                              'spacecraft': {'mass_kg': 1000.0, 'thrust_n': 0.01,
                                             'isp_s': 1800.0},
                              'solver': {'time_budget_s': 60.0}})
    solution = lc.solve(spec)
    assert not solution.converged
    assert solution.status == 'infeasible'
    assert 'spacecraft.thrust_n' in solution.message
    assert solution.stats['wall_time_s'] < 60.0
    assert solution.summary()['converged'] is False


@pytest.mark.slow
def test_time_budget_stops_a_hard_solve_on_time(seed_spec):
    spec = spec_module.parse({**seed_spec.as_dict(),
                              'spacecraft': {'mass_kg': 1000.0, 'thrust_n': 0.5,
                                             'isp_s': 1800.0},
                              'solver': {'time_budget_s': 6.0}})
    solution = lc.solve(spec)
    assert not solution.converged
    assert solution.status == 'time_budget'
    assert 'solver.time_budget_s' in solution.message
    assert solution.stats['wall_time_s'] < 6.0 + 1.0


def test_cancellation_hook_stops_the_solve(seed_spec):
    calls = []

    def cancel():
        calls.append(1)
        return len(calls) > 200
    solution = lc.solve(seed_spec, cancel=cancel)
    assert solution.status == 'cancelled'
    assert not solution.converged


@pytest.mark.parametrize('key, value', [('thrust_n', 0.0), ('thrust_n', -1.0), ('isp_s', 0.0),
                                        ('isp_s', -5.0), ('mass_kg', 0.0), ('thrust_n', None),
                                        ('isp_s', float('nan'))])
def test_bad_spacecraft_data_name_the_field(seed_spec, key, value):
    data = seed_spec.as_dict()
    data['spacecraft'] = {**data['spacecraft'], key: value}
    with pytest.raises(lc.SpecError) as error:
        spec_module.parse(data)
    assert error.value.field == f'spacecraft.{key}'


def eq30_rates_numpy(state, k, eps, thrust, c, sigma, weight):
    """Petukhov's eq. 30 (with the mass equations restored), pieces by the complex step."""
    x, m, lam, l_m = state[:6], state[6], state[7:13], state[13]

    def pieces(xx, ll, mm):
        p, ex, ey, ix, iy, lk = xx
        lon = k + lk
        q = 1 + ex * np.cos(lon) + ey * np.sin(lon)
        xi = ix * np.sin(lon) - iy * np.cos(lon)
        s2 = 1 + ix ** 2 + iy ** 2
        a_r = q * (np.sin(lon) * ll[1] - np.cos(lon) * ll[2])
        a_t = (2 * p * ll[0] + ((q + 1) * np.cos(lon) + ex) * ll[1]
               + ((q + 1) * np.sin(lon) + ey) * ll[2])
        a_n = (xi * (-ey * ll[1] + ex * ll[2] + ll[5])
               + s2 / 2 * (np.cos(lon) * ll[3] + np.sin(lon) * ll[4]))
        return {'G': (a_r ** 2 + a_t ** 2 + a_n ** 2) / 2,
                'k': sigma * p ** 2.5 / (2 * q ** 4), 'k1': p ** 1.5 / q ** 2,
                'k2': np.sqrt(p) / (q * mm)}

    def d(name, wrt, i):
        xx, ll = x.astype(complex), lam.astype(complex)
        (xx if wrt == 'x' else ll)[i] += 1e-30j
        return pieces(xx, ll, m)[name].imag / 1e-30
    v = pieces(x, lam, m)
    a_norm = math.sqrt(2 * v['G'])
    switching = v['k2'] * a_norm - (l_m + 1) / c
    delta = SMOOTHINGS['atan'](switching, eps)
    denominator = 1 - weight + weight * a_norm
    coefficient = ((1 - weight) * v['k'] + weight * delta * thrust * v['k1'] * v['k2'])
    dx = [coefficient / denominator * d('G', 'l', i) for i in range(6)]
    dl = [-((1 - weight) * (d('k', 'x', i) * v['G'] + v['k'] * d('G', 'x', i))
            + weight * delta * thrust * (d('k1', 'x', i) * switching * a_norm
                                         + v['k1'] * (d('k2', 'x', i) * 2 * v['G']
                                                      + v['k2'] * d('G', 'x', i))))
          / denominator for i in range(6)]
    mass_weight = weight * a_norm / denominator
    dm = -mass_weight * delta * thrust * v['k1'] / c
    dlm = mass_weight * delta * thrust * v['k1'] * v['k2'] * a_norm / m
    return np.array(dx + [dm] + dl + [dlm])


def k_rates(spec, homotopy, state, k, tau):
    """Right-hand side in K of a fuel-optimal homotopy system at one point and tau."""
    problem = first_stage(spec)
    rhs = integrators.constant_thrust_variational(1e-14, 'atan', True, homotopy).functions['rhs']
    values = rhs(np.append(state, k), pars=np.array(problem.parameters(tau))[:rhs.nparams])
    return values[:14] / values[14], problem


@pytest.mark.parametrize('tau', [0.3, 0.8])
def test_petukhov_eq30_rates_match_complex_step(seed_spec, tau):
    _, state = sample_point(seed_spec)
    k = 2.9
    rates, problem = k_rates(seed_spec, 'petukhov_eq30', state, k, tau)
    p = problem.pars
    eps = p['eps0'] + p['eps1'] * tau
    expected = eq30_rates_numpy(state, k, eps, p['thrust'], p['exhaust_velocity'], p['sigma'],
                                tau)
    assert_allclose(rates, expected, rtol=1e-11, atol=1e-13)


def test_petukhov_eq30_meets_the_hamiltonian_homotopy_at_both_ends(seed_spec):
    """
    Compare eq. 30 with the Hamiltonian blend at w = 1 and w = 0.

    At w = 1 both are the constant-thrust extremals; at w = 0 eq. 30 is the power-limited
    extremal of H = sigma k A.A / 2, i.e. ours with twice the costates.
    """
    _, state = sample_point(seed_spec)
    k = 1.7
    ours, _ = k_rates(seed_spec, 'hamiltonian', state, k, 1.0)
    theirs, _ = k_rates(seed_spec, 'petukhov_eq30', state, k, 1.0)
    assert_allclose(theirs, ours, rtol=1e-12, atol=1e-15)
    ours, _ = k_rates(seed_spec, 'hamiltonian', state, k, 0.0)
    doubled = state.copy()
    doubled[7:13] *= 2.0
    theirs, _ = k_rates(seed_spec, 'petukhov_eq30', doubled, k, 0.0)
    assert_allclose(theirs[:6], ours[:6], rtol=1e-12, atol=1e-15)
    assert_allclose(theirs[7:13], 2.0 * ours[7:13], rtol=1e-12, atol=1e-15)
    assert theirs[6] == 0.0 and theirs[13] == 0.0
