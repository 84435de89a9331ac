"""
Dynamics in K: Gauss equations, the Kepler limit, the canonical equations, the Jacobian.

Independent references used here: the Gauss equations in time (docs/method.md, section 1)
written in numpy; 2 pi sqrt(a^3) for the Kepler period; central differences of the compiled
Hamiltonian; and a complex-step Jacobian of the extremal flow integrated with scipy's DOP853,
whose right-hand side is derived by hand below (dH/dx from the partial derivatives of the
Gauss matrix M), not by heyoka's symbolic differentiation.
"""

import heyoka as hy
from lowthrust_core import dynamics, spec as spec_module
from lowthrust_core.power_limited import costate_scale, PowerLimitedProblem
import numpy as np
from numpy.testing import assert_allclose
import pytest
from scipy.integrate import solve_ivp

RNG = np.random.default_rng(2019)


def random_states(count):
    """Random (x, lambda, K, accel): elliptic, inclined, moderate costates."""
    x = np.column_stack([RNG.uniform(0.3, 1.5, count), RNG.uniform(-0.5, 0.5, count),
                         RNG.uniform(-0.5, 0.5, count), RNG.uniform(-0.6, 0.6, count),
                         RNG.uniform(-0.6, 0.6, count), RNG.uniform(-0.3, 0.3, count)])
    lam = RNG.uniform(-1.0, 1.0, (count, 6))
    k = RNG.uniform(-10.0, 10.0, count)
    accel = RNG.uniform(-1e-3, 1e-3, (count, 3))
    return x, lam, k, accel


# ---- the Gauss equations in time (docs/method.md, section 1), mu = 1, in numpy -----------

def gauss_rates_in_time(mee, accel):
    """Return d(p, ex, ey, ix, iy, L)/dt under accel (a_r, a_t, a_n), mu = 1."""
    p, ex, ey, ix, iy, L = mee
    a_r, a_t, a_n = accel
    c, s = np.cos(L), np.sin(L)
    q = 1.0 + ex * c + ey * s
    xi = ix * s - iy * c
    s2 = 1.0 + ix ** 2 + iy ** 2
    root = np.sqrt(p)
    return np.array([
        root * 2.0 * p / q * a_t,
        root * (s * a_r + ((q + 1.0) * c + ex) / q * a_t - ey * xi / q * a_n),
        root * (-c * a_r + ((q + 1.0) * s + ey) / q * a_t + ex * xi / q * a_n),
        root * s2 / (2.0 * q) * c * a_n,
        root * s2 / (2.0 * q) * s * a_n,
        root * (q / p) ** 2 + root * xi / q * a_n,
    ])


@pytest.fixture(scope='module')
def rates_function():
    """Compiled (state_rates, time_rate) of dynamics with accel = (par0, par1, par2)."""
    x, _ = dynamics.state_variables()
    accel = (hy.par[0], hy.par[1], hy.par[2])
    rates = dynamics.state_rates(x, hy.time, accel) + [dynamics.time_rate(x, hy.time)]
    return hy.cfunc(rates, vars=list(x))


def test_state_rates_are_the_gauss_equations_divided_by_dk_dt(rates_function):
    x, _, k, accel = random_states(50)
    got = rates_function(x.T.copy(), pars=accel.T.copy(), time=k)
    for n in range(len(k)):
        L = k[n] + x[n, 5]
        in_time = gauss_rates_in_time((*x[n, :5], L), accel[n])
        p, ex, ey = x[n, :3]
        q = 1.0 + ex * np.cos(L) + ey * np.sin(L)
        dk_dt = np.sqrt(p) * (q / p) ** 2
        expected = np.concatenate([in_time[:5] / dk_dt, [(in_time[5] - dk_dt) / dk_dt],
                                   [1.0 / dk_dt]])
        assert_allclose(got[:, n], expected, rtol=1e-12, atol=1e-15)


# ---- zero thrust: constant elements, Kepler period ---------------------------------------

@pytest.mark.parametrize('a, e, i_deg, raan_deg, argp_deg, l0_deg', [
    (1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (0.8, 0.3, 10.0, 40.0, 70.0, 150.0),
    (0.8318, 0.6411, 30.0, 0.0, 0.0, 150.0),
    (2.5, 0.85, 100.0, 250.0, 300.0, -20.0),
])
def test_zero_thrust_keeps_elements_and_gives_the_kepler_period(
        forward_integrator, a, e, i_deg, raan_deg, argp_deg, l0_deg):
    raan, argp = np.radians(raan_deg), np.radians(argp_deg)
    t_half = np.tan(np.radians(i_deg) / 2.0)
    x0 = [a * (1.0 - e ** 2), e * np.cos(raan + argp), e * np.sin(raan + argp),
          t_half * np.cos(raan), t_half * np.sin(raan), 0.0]
    ta = forward_integrator
    ta.time = np.radians(l0_deg)
    ta.state[:] = x0 + [0.0]
    ta.pars[:] = 0.0
    outcome = ta.propagate_for(2.0 * np.pi)
    assert outcome[0] == hy.taylor_outcome.time_limit
    assert_allclose(ta.state[:6], x0, rtol=0, atol=1e-15)
    assert_allclose(ta.state[6], 2.0 * np.pi * np.sqrt(a ** 3), rtol=1e-13)


def test_tangential_thrust_raises_p_at_the_gauss_rate(forward_integrator):
    """Small constant a_t on a circular orbit: dp/dK = 2 p^3 a_t to first order."""
    ta = forward_integrator
    ta.time = 0.0
    ta.state[:] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    a_t = 1e-7
    ta.pars[:] = [0.0, a_t, 0.0]
    ta.propagate_for(2.0 * np.pi)
    assert_allclose(ta.state[0] - 1.0, 2.0 * a_t * 2.0 * np.pi, rtol=1e-5)


# ---- the canonical equations against finite differences of H -----------------------------

@pytest.fixture(scope='module')
def hamiltonian_functions():
    """Compiled H1 and its canonical right-hand side (heyoka's symbolic derivatives)."""
    x, lam = dynamics.state_variables()
    sigma = hy.par[0]
    hamiltonian = dynamics.power_limited_hamiltonian(x, lam, hy.time, sigma)
    rhs = [rate for _, rate in dynamics.canonical_equations(hamiltonian, x, lam)]
    variables = list(x) + list(lam)
    return hy.cfunc([hamiltonian], vars=variables), hy.cfunc(rhs, vars=variables)


@pytest.mark.parametrize('sigma', [1.0, 0.37])
def test_canonical_equations_match_central_differences_of_h(hamiltonian_functions, sigma):
    h_function, rhs_function = hamiltonian_functions
    x, lam, k, _ = random_states(20)
    for n in range(len(k)):
        z = np.concatenate([x[n], lam[n]])
        rhs = rhs_function(z, pars=[sigma], time=k[n])
        gradient = np.empty(12)
        for j in range(12):
            step = 1e-6 * max(1.0, abs(z[j]))
            plus, minus = z.copy(), z.copy()
            plus[j] += step
            minus[j] -= step
            gradient[j] = (h_function(plus, pars=[sigma], time=k[n])[0]
                           - h_function(minus, pars=[sigma], time=k[n])[0]) / (2.0 * step)
        expected = np.concatenate([gradient[6:], -gradient[:6]])
        scale = np.max(np.abs(expected))
        assert_allclose(rhs, expected, rtol=0, atol=1e-8 * scale)


def test_optimal_acceleration_maximises_the_pontryagin_function(
        hamiltonian_functions, rates_function):
    """H1 = max_a lambda.dx/dK - (1/sigma) 1/2 a^2 dt/dK, reached at sigma sqrt(p)/q A."""
    h_function, _ = hamiltonian_functions
    x, lam, k, _ = random_states(10)
    x_vars, lam_vars = dynamics.state_variables()
    sigma = 0.8
    control = hy.cfunc(list(dynamics.power_limited_acceleration(x_vars, lam_vars, hy.time,
                                                                hy.par[0])),
                       vars=list(x_vars) + list(lam_vars))

    def pontryagin(n, accel):
        rates = rates_function(x[n], pars=accel, time=k[n])
        return lam[n] @ rates[:6] - 0.5 * accel @ accel * rates[6] / sigma

    for n in range(len(k)):
        best = control(np.concatenate([x[n], lam[n]]), pars=[sigma], time=k[n])
        value = pontryagin(n, best)
        assert_allclose(value, h_function(np.concatenate([x[n], lam[n]]), pars=[sigma],
                                          time=k[n])[0], rtol=1e-12)
        for _ in range(5):
            assert pontryagin(n, best + RNG.normal(0.0, 1e-3 * np.linalg.norm(best), 3)) < value


# ---- an independent right-hand side: dH/dx derived by hand -------------------------------

def gauss_matrix(x, k):
    """Return M (6 x 3), q and dM/dx_j (6 x 6 x 3), dq/dx_j (6); complex-safe numpy."""
    p, ex, ey, ix, iy, lk = x
    L = k + lk
    c, s = np.cos(L), np.sin(L)
    q = 1.0 + ex * c + ey * s
    xi = ix * s - iy * c
    s2 = 1.0 + ix ** 2 + iy ** 2
    zero = 0.0 * p
    m = np.array([
        [zero, 2.0 * p, zero],
        [q * s, (q + 1.0) * c + ex, -ey * xi],
        [-q * c, (q + 1.0) * s + ey, ex * xi],
        [zero, zero, 0.5 * s2 * c],
        [zero, zero, 0.5 * s2 * s],
        [zero, zero, xi],
    ])
    dm = np.zeros((6, 6, 3), dtype=m.dtype)
    dm[0, 0, 1] = 2.0                                            # d/dp
    dm[1, 1] = [c * s, c * c + 1.0, zero]                        # d/dex (dq/dex = c)
    dm[1, 2] = [-c * c, c * s, xi]
    dm[2, 1] = [s * s, s * c, -xi]                               # d/dey (dq/dey = s)
    dm[2, 2] = [-s * c, s * s + 1.0, zero]
    dm[3, 1:, 2] = [-ey * s, ex * s, ix * c, ix * s, s]          # d/dix (dxi = s, ds2 = 2ix)
    dm[4, 1:, 2] = [ey * c, -ex * c, iy * c, iy * s, -c]         # d/diy (dxi = -c)
    q_l = -ex * s + ey * c                                       # d/dL_K = d/dL
    xi_l = ix * c + iy * s
    dm[5, 1] = [q_l * s + q * c, q_l * c - (q + 1.0) * s, -ey * xi_l]
    dm[5, 2] = [-q_l * c + q * s, q_l * s + (q + 1.0) * c, ex * xi_l]
    dm[5, 3, 2] = -0.5 * s2 * s
    dm[5, 4, 2] = 0.5 * s2 * c
    dm[5, 5, 2] = xi_l
    dq = np.array([zero, c, s, zero, zero, q_l])
    return m, q, dm, dq


def extremal_rhs(k, y, sigma):
    """d(x, lambda)/dK of H1 = sigma k A.A, k = p^(5/2)/(2 q^4), derived by hand."""
    x, lam = y[:6], y[6:]
    m, q, dm, dq = gauss_matrix(x, k)
    a = m.T @ lam
    gain = x[0] ** 2.5 / (2.0 * q ** 4)
    dgain = gain * (-4.0 * dq / q)
    dgain[0] += gain * 2.5 / x[0]
    dh_dx = sigma * (dgain * (a @ a) + 2.0 * gain * np.einsum('jkc,k,c->j', dm, lam, a))
    return np.concatenate([2.0 * sigma * gain * (m @ a), -dh_dx])


def complex_step_jacobian(x0, lam0, k0, kf, sigma, step=1e-30):
    """Return y(Kf) and d x(Kf)/d lambda0 by the complex step, one DOP853 run per column."""
    columns, final = [], None
    for j in range(6):
        lam = lam0.astype(complex)
        lam[j] += 1j * step
        y0 = np.concatenate([x0.astype(complex), lam])
        sol = solve_ivp(extremal_rhs, (k0, kf), y0, method='DOP853', rtol=1e-13, atol=1e-14,
                        args=(sigma,))
        assert sol.success, sol.message
        columns.append(sol.y[:6, -1].imag / step)
        final = sol.y[:6, -1].real
    return final, np.column_stack(columns)


def short_arc_spec(revolutions, coplanar=False):
    data = {
        'name': 'short-arc', 'problem': 'power_limited', 'revolutions': revolutions,
        'initial_orbit': {'perigee_altitude_km': 10000.0, 'apogee_altitude_km': 60000.0,
                          'inclination_deg': 0.0 if coplanar else 30.0,
                          'true_longitude_deg': 150.0},
        'target_orbit': {'perigee_altitude_km': 35793.0, 'apogee_altitude_km': 35793.0},
        'spacecraft': {'mass_kg': 1000.0, 'thrust_n': 0.29, 'isp_s': 1800.0},
    }
    return spec_module.parse(data)


def test_hand_derived_rhs_agrees_with_heyoka_canonical_equations(hamiltonian_functions):
    _, rhs_function = hamiltonian_functions
    x, lam, k, _ = random_states(10)
    for n in range(len(k)):
        y = np.concatenate([x[n], lam[n]])
        assert_allclose(extremal_rhs(k[n], y, 0.6), rhs_function(y, pars=[0.6], time=k[n]),
                        rtol=1e-11, atol=1e-13)


LAMBDA0 = np.array([0.391, 0.439, 0.00529, -0.586, -0.00354, -0.0705])
"""Initial costates near the 20-revolution seed solution (sigma = T c scaling)."""


@pytest.mark.parametrize('revolutions, coplanar', [(0.5, False), (1.0, False), (0.75, True)])
def test_variational_jacobian_matches_complex_step(revolutions, coplanar):
    spec = short_arc_spec(revolutions, coplanar)
    problem = PowerLimitedProblem(spec)
    g = problem.geometry
    z = LAMBDA0[g.free]
    y, jac = problem.shoot(z)
    final, jac_cs = complex_step_jacobian(g.x0, problem.full_costates(z), g.k0, g.kf,
                                          costate_scale(spec))
    assert_allclose(y, final[g.free], rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(jac_cs)) > 1e-2  # the check is not vacuous
    assert_allclose(jac, jac_cs[np.ix_(g.free, g.free)], rtol=0,
                    atol=1e-10 * np.max(np.abs(jac_cs)))
