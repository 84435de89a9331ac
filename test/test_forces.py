"""
The J2 force model, each formula checked against an independent one.

- The RTN expression of `forces.J2` (heyoka, in equinoctial elements) against its inertial
  formula (the gradient of the potential) rotated into the RTN frame of the same state; the
  drift term of the Hamiltonian in its cheap form against its definition.
- The canonical equations of the compiled J2 systems against the complex step of a
  Hamiltonian written here in numpy: H of the Keplerian problem plus lambda . dx/dK of the J2
  acceleration, with dx/dK from the Gauss equations in time (`test_dynamics`) and the J2
  acceleration from the potential in Cartesian coordinates rotated to RTN.
- A thrust-free arc against the secular theory of the node and the perigee (Vallado,
  Fundamentals of Astrodynamics and Applications, the J2 secular rates) and against the
  certificate's Cartesian integrator.
- J2 = 0 gives the Keplerian results; invalid J2 data are refused naming the field.
"""

import math

import heyoka as hy
import lowthrust_core as lc
from lowthrust_core import certificate, dynamics, elements, forces, integrators
from lowthrust_core import spec as spec_module
from lowthrust_core.power_limited import PowerLimitedProblem
import numpy as np
from numpy.testing import assert_allclose
import pytest
from scipy.integrate import simpson
from test_constant_thrust import eq30_rates_numpy, first_stage, hamiltonian_numpy, SMOOTHINGS
from test_dynamics import gauss_rates_in_time, LAMBDA0, random_states

SEED_A = 'config/transfers/seed_om_20rev.yaml'
SEED_C = 'config/transfers/seed_ot_20rev.yaml'
EARTH_J2 = 1.08262668e-3
"""J2 of the Earth (EGM96), with its reference radius 6378.137 km (the spec's default)."""
J2_R2 = EARTH_J2 * (6378.137 / 42164.0) ** 2
"""The runtime parameter J2 (R/DU)^2 of the Earth in the canonical units (DU = 42164 km)."""


def with_j2(path, j2=EARTH_J2):
    return lc.load(path, [f'central_body.j2={j2!r}'])


# ---- numpy references, complex-safe ------------------------------------------------------

def j2_inertial(r, j2_r2):
    """-grad U of U = j2_r2/|r|^3 (3 z^2/|r|^2 - 1)/2 (mu = 1), complex-safe."""
    x, y, z = r
    r2 = x * x + y * y + z * z
    factor = -1.5 * j2_r2 / r2 ** 2.5
    w = 5.0 * z * z / r2
    return factor * np.array([x * (1.0 - w), y * (1.0 - w), z * (3.0 - w)])


def rtn_rows(r, v):
    """Rows r^, t^ = n^ x r^, n^ of the orbit at (r, v), without abs (complex-safe)."""
    r_hat = r / np.sqrt(r @ r)
    h = np.cross(r, v)
    n_hat = h / np.sqrt(h @ h)
    return np.array([r_hat, np.cross(n_hat, r_hat), n_hat])


def j2_rtn_numpy(x, k, j2_r2):
    """J2 acceleration in RTN at the equinoctial state x at K: Cartesian, then rotated."""
    mee = np.array([*x[:5], k + x[5]])
    r, v = elements.mee_to_cartesian(mee, 1.0)
    return rtn_rows(r, v) @ j2_inertial(r, j2_r2)


def drift_rates_numpy(x, k, j2_r2):
    """Return dx/dK under J2: the Gauss equations in time (test_dynamics) over dK/dt."""
    p, ex, ey = x[:3]
    lon = k + x[5]
    mee = (*x[:5], lon)
    accel = j2_rtn_numpy(x, k, j2_r2)
    # The rates are linear in the acceleration; scaled to a unit one, the Keplerian part of
    # dL/dt cancels without losing the small J2 part of L_K to rounding.
    size = np.sqrt(accel @ accel)
    in_time = (gauss_rates_in_time(mee, accel / size)
               - gauss_rates_in_time(mee, np.zeros(3))) * size
    dk_dt = np.sqrt(p) * ((1.0 + ex * np.cos(lon) + ey * np.sin(lon)) / p) ** 2
    return in_time / dk_dt


def drift_numpy(x, lam, k, j2_r2):
    """Return lambda . dx/dK of J2, the term the Hamiltonian gains."""
    return lam @ drift_rates_numpy(x, k, j2_r2)


def complex_gradient(function, z, step=1e-30):
    """Gradient of a real-analytic numpy function by the complex step."""
    gradient = np.empty(len(z))
    for i in range(len(z)):
        zc = z.astype(complex)
        zc[i] += 1j * step
        gradient[i] = function(zc).imag / step
    return gradient


# ---- the RTN expression against the inertial formula --------------------------------------

@pytest.fixture(scope='module')
def rtn_function():
    """Compiled (a_r, a_t, a_n) of J2.rtn, J2.drift, drift_hamiltonian of J2.rtn; par j2_r2."""
    x, lam = dynamics.state_variables()
    accel = forces.J2.rtn(x, hy.time, (hy.par[0],))
    primer, _ = dynamics.primer_vector(x, lam, hy.time)
    outputs = [*accel, forces.J2.drift(x, hy.time, primer, (hy.par[0],)),
               dynamics.drift_hamiltonian(x, lam, hy.time, accel)]
    return hy.cfunc(outputs, vars=list(x) + list(lam))


def test_rtn_expression_is_the_potential_gradient_rotated_into_rtn(rtn_function):
    x, lam, k, _ = random_states(40)
    shares = []
    for n in range(len(k)):
        got = rtn_function(np.concatenate([x[n], lam[n]]), pars=[J2_R2], time=k[n])[:3]
        mee = np.array([*x[n, :5], k[n] + x[n, 5]])
        r, v = elements.mee_to_cartesian(mee, 1.0)
        expected = elements.rtn_basis(r, v) @ forces.J2.inertial(r, (J2_R2,))
        assert_allclose(got, expected, rtol=0, atol=2e-14 * np.linalg.norm(expected))
        shares.append(np.abs(expected) / np.linalg.norm(expected))
    assert np.all(np.max(shares, axis=0) > 0.3)  # every component is tested where it is large


def test_drift_term_is_lambda_dot_the_gauss_rates_of_the_acceleration(rtn_function):
    """J2.drift (compiled systems) = drift_hamiltonian of J2.rtn = the numpy Gauss form."""
    x, lam, k, _ = random_states(40)
    for n in range(len(k)):
        _, _, _, cheap, definition = rtn_function(np.concatenate([x[n], lam[n]]),
                                                  pars=[J2_R2], time=k[n])
        rates = drift_rates_numpy(x[n], k[n], J2_R2)
        scale = np.abs(lam[n]) @ np.abs(rates)  # the size of the terms of the dot product
        assert_allclose(definition, lam[n] @ rates, rtol=0, atol=1e-14 * scale)
        assert_allclose(cheap, lam[n] @ rates, rtol=0, atol=1e-14 * scale)


# ---- the canonical equations of the compiled J2 systems -----------------------------------

def compiled_rates(compiled):
    """Compiled right-hand side of an integrator's own equations, over its state variables."""
    pairs = compiled.integrator.sys
    return hy.cfunc([rhs for _, rhs in pairs], vars=[v for v, _ in pairs])


def test_power_limited_j2_equations_match_complex_step_of_h():
    compiled = integrators.power_limited_extremal(1e-14, ('j2',))
    rates = compiled_rates(compiled)
    sigma = 0.8
    pars = compiled.layout.par_values({'sigma': sigma, 'j2_r2': J2_R2})
    x, lam, k, _ = random_states(15)

    def hamiltonian(z, kk):
        h1, _ = hamiltonian_numpy(z[:6], 1.0, z[6:], 0.0, kk, 0.0, 0.0, 1.0, sigma, 0.0)
        return h1 + drift_numpy(z[:6], z[6:], kk, J2_R2)
    for n in range(len(k)):
        z = np.concatenate([x[n], lam[n]])
        got = rates(np.concatenate([z, [0.0, 0.0]]), pars=pars, time=k[n])[:12]
        gradient = complex_gradient(lambda zc: hamiltonian(zc, k[n]), z)
        expected = np.concatenate([gradient[6:], -gradient[:6]])
        assert_allclose(got, expected, rtol=1e-11, atol=1e-13 * np.max(np.abs(expected)))
    # The drift is visible at this precision: the Keplerian equations differ.
    keplerian = compiled_rates(integrators.power_limited_extremal(1e-14))
    z = np.concatenate([x[0], lam[0], [0.0, 0.0]])
    assert np.max(np.abs(rates(z, pars=pars, time=k[0])[:12]
                         - keplerian(z, pars=[sigma], time=k[0])[:12])) > 1e-6


@pytest.fixture(scope='module')
def seed_c_j2():
    return with_j2(SEED_C)


@pytest.mark.parametrize('homotopy, tau', [('hamiltonian', 0.4), ('petukhov_eq30', 0.4)])
def test_fuel_optimal_j2_equations_match_complex_step(seed_c_j2, homotopy, tau):
    spec = seed_c_j2.with_solver(homotopy=homotopy)
    problem = first_stage(spec)
    assert problem.geometry.perturbations == ('j2',)
    state = np.concatenate([problem.geometry.x0 + [0.01, 0.02, -0.01, 0.03, 0.02, 0.001],
                            [0.93], [0.14, 0.13, 0.01, -0.17, -0.02, -0.03], [-0.12]])
    k = problem.geometry.k0 + 1.3
    rhs = problem.compiled.functions['rhs']
    pars = np.array(problem.parameters(tau))
    values = rhs(np.append(state, k), pars=integrators.function_pars(rhs, pars))
    in_k = values[:14] / values[14]
    p = problem.pars
    assert p['j2_r2'] == pytest.approx(J2_R2, rel=1e-12)
    eps = p['eps0'] + p['eps1'] * tau

    def drift(z):
        return drift_numpy(z[:6], z[6:], k, J2_R2)
    g = complex_gradient(drift, np.concatenate([state[:6], state[7:13]]))
    drift_rates = np.concatenate([g[6:], [0.0], -g[:6], [0.0]])
    if homotopy == 'hamiltonian':
        def blended(z, throttle):
            return hamiltonian_numpy(z[:6], z[6], z[7:13], z[13], k, throttle, p['thrust'],
                                     p['exhaust_velocity'], p['sigma'], tau)
        switching = blended(state, 1.0)[1]
        throttle = SMOOTHINGS['atan'](switching, eps)
        gradient = complex_gradient(lambda z: blended(z, throttle)[0], state)
        expected = np.concatenate([gradient[7:], -gradient[:7]]) + drift_rates
    else:
        expected = eq30_rates_numpy(state, k, eps, p['thrust'], p['exhaust_velocity'],
                                    p['sigma'], tau) + drift_rates
    assert np.max(np.abs(drift_rates)) > 1e-6
    assert_allclose(in_k, expected, rtol=1e-11, atol=1e-13 * np.max(np.abs(expected)))


# ---- a thrust-free arc against theory and against the Cartesian integrator ---------------

ARC_REVOLUTIONS = 10


@pytest.fixture(scope='module')
def coasting_arc():
    """Thrust-free arc of case A's initial orbit with J2, in K (heyoka), on a dense grid."""
    spec = with_j2(SEED_A)
    j2_r2 = forces.J2.values(spec)[0]
    x, _ = dynamics.state_variables()
    t = hy.make_vars('t')
    accel = dynamics.perturbing_acceleration(x, hy.time, (forces.J2,), {'j2_r2': hy.par[0]})
    system = (list(zip(x, dynamics.state_rates(x, hy.time, accel)))
              + [(t, dynamics.time_rate(x, hy.time))])
    mee0 = spec.initial_orbit.mee(spec.units.length_m / 1e3)
    ta = hy.taylor_adaptive(system, [*mee0[:5], 0.0, 0.0], time=float(mee0[5]), tol=1e-15,
                            compact_mode=True, pars=[j2_r2])
    per_revolution = 720
    k = mee0[5] + np.linspace(0.0, 2.0 * np.pi * ARC_REVOLUTIONS,
                              per_revolution * ARC_REVOLUTIONS + 1)
    outcome = ta.propagate_grid(k)
    assert outcome[0] == hy.taylor_outcome.time_limit
    return spec, j2_r2, mee0, k, outcome[-1], per_revolution


def revolution_means(values, k, states, per_revolution):
    """Time averages of values over each revolution of K (Simpson in K with weights dt/dK)."""
    p, ex, ey, lk = states[:, 0], states[:, 1], states[:, 2], states[:, 5]
    lon = k + lk
    dt_dk = p ** 1.5 / (1.0 + ex * np.cos(lon) + ey * np.sin(lon)) ** 2
    means, times = [], []
    for j in range(ARC_REVOLUTIONS):
        s = slice(j * per_revolution, (j + 1) * per_revolution + 1)
        duration = simpson(dt_dk[s], x=k[s])
        means.append(simpson(values[s] * dt_dk[s], x=k[s]) / duration)
        times.append(simpson(states[s, 6] * dt_dk[s], x=k[s]) / duration)
    return np.array(means), np.array(times)


def test_node_and_perigee_drift_at_the_secular_j2_rates(coasting_arc):
    """
    Compare the mean drifts of the node and the perigee with the secular J2 rates, to 1 %.

    Over 10 revolutions: -3/2 n J2 (R/p)^2 cos i (node) and 3/4 n J2 (R/p)^2 (5 cos^2 i - 1)
    (perigee), n = sqrt(mu/a^3); measured 1.5e-4 and 1.6e-4 relative (2026-12-15).
    """
    _, j2_r2, mee0, k, states, per_revolution = coasting_arc
    a, e, inclination, *_ = elements.mee_to_classical(*mee0)
    p = mee0[0]
    n = a ** -1.5
    node_rate = -1.5 * n * j2_r2 / p ** 2 * math.cos(inclination)
    perigee_rate = 0.75 * n * j2_r2 / p ** 2 * (5.0 * math.cos(inclination) ** 2 - 1.0)
    node = np.unwrap(np.arctan2(states[:, 4], states[:, 3]))
    perigee = np.unwrap(np.arctan2(states[:, 2], states[:, 1])) - node
    measured = {}
    for name, angle in (('node', node), ('perigee', perigee)):
        means, times = revolution_means(angle, k, states, per_revolution)
        measured[name] = np.polyfit(times, means, 1)[0]
    assert abs(measured['node'] * (times[-1] - times[0])) > 1e-3  # a drift of 0.1 deg or more
    assert measured['node'] == pytest.approx(node_rate, rel=1e-2)
    assert measured['perigee'] == pytest.approx(perigee_rate, rel=1e-2)


def test_coasting_arc_agrees_with_the_cartesian_integrator(coasting_arc):
    spec, j2_r2, mee0, k, states, _ = coasting_arc
    units = spec.units
    control = certificate.ControlHistory((), float(states[-1, 6]) * units.time_s)
    r0, v0 = elements.mee_to_cartesian(mee0, 1.0)
    final, _ = certificate.propagate_cartesian(control, units, r0, v0,
                                               perturbations=((forces.J2, (j2_r2,)),))
    mee = elements.cartesian_to_mee(final[:3], final[3:6], 1.0)
    assert_allclose(mee[:5], states[-1, :5], rtol=0, atol=1e-9)
    assert abs(certificate.wrap_angle(mee[5] - (k[-1] + states[-1, 5]))) <= 1e-9
    # Without J2 the Cartesian arc ends measurably elsewhere: the check sees the force.
    keplerian, _ = certificate.propagate_cartesian(control, units, r0, v0)
    mee_k = elements.cartesian_to_mee(keplerian[:3], keplerian[3:6], 1.0)
    assert np.max(np.abs(mee_k[:5] - states[-1, :5])) > 1e-4


# ---- J2 = 0 is the Keplerian problem -----------------------------------------------------

def test_j2_system_with_zero_coefficient_reproduces_the_keplerian_shooting():
    keplerian = PowerLimitedProblem(lc.load(SEED_A))
    oblate = PowerLimitedProblem(with_j2(SEED_A))
    assert oblate.compiled is not keplerian.compiled
    index = oblate.compiled.layout.parameters.index('j2_r2')
    y_j2, _ = oblate.shoot(LAMBDA0)
    oblate.pars[index] = 0.0
    y, jac = oblate.shoot(LAMBDA0)
    y_ref, jac_ref = keplerian.shoot(LAMBDA0)
    assert np.max(np.abs(y_j2 - y_ref)) > 1e-4  # with the coefficient, it differs
    assert_allclose(y, y_ref, rtol=1e-12, atol=1e-14)
    assert_allclose(jac, jac_ref, rtol=0, atol=1e-12 * np.max(np.abs(jac_ref)))


def test_explicit_zero_j2_solves_to_the_keplerian_cost():
    spec = with_j2(SEED_A, 0)
    assert spec.j2 == 0.0 and forces.active(spec) == ()
    j2_zero, plain = lc.solve(spec), lc.solve(lc.load(SEED_A))
    assert j2_zero.converged and plain.converged
    assert_allclose(j2_zero.summary()['energy_cost_m2_s3'], plain.summary()['energy_cost_m2_s3'],
                    rtol=1e-12)


# ---- invalid J2 data ------------------------------------------------------------------------

@pytest.mark.parametrize('key, value', [
    ('j2', -1e-3), ('j2', float('nan')), ('j2', float('inf')), ('j2', 1.0), ('j2', 'big'),
    ('j2', True), ('j2_radius_km', 0.0), ('j2_radius_km', -6378.0),
    ('j2_radius_km', float('nan')), ('j2_radius_km', float('inf')), ('j2_radius_km', 'R'),
])
def test_invalid_j2_data_are_refused_naming_the_field(key, value):
    data = lc.load(SEED_A).as_dict()
    data['central_body'][key] = value
    with pytest.raises(spec_module.SpecError) as error:
        spec_module.parse(data)
    assert error.value.field == f'central_body.{key}'
