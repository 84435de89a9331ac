"""
The third-body acceleration of the dynamics against independent inertial formulas.

The RTN expressions of `third_body` (Battin's form, projected on the orbit frame of the
modified equinoctial state) are compiled and rotated to the inertial frame with the numpy
conversions of `elements`; they must equal the direct difference of the two pulls, computed
in extended precision, to 1e-12 relative at random states and body positions. The drift term
against its definition (p^2/q^3) A.a_rtn (`dynamics.drift_hamiltonian`). The Sun and the Moon
classes with heyoka's theories against their `inertial` with pyerfa's positions, at a bound
derived from the difference of the two ephemerides (test/test_ephemeris.py).
"""

from types import SimpleNamespace

import heyoka as hy
from lowthrust_core import dynamics, elements, ephemeris, epochs, third_body
from lowthrust_core.units import CanonicalUnits
import numpy as np
import pytest

UNITS = CanonicalUnits(42164e3, 3.986004418e14)
RNG_SEED = 20270320


def _random_states(rng, count):
    """Random orbits: p in [0.15, 1.6] DU, e < 0.75, i < 70 deg, any angles; K and L_K."""
    a_e = rng.uniform(0.0, 0.75, count)
    p = rng.uniform(0.15, 1.6, count)
    i = rng.uniform(0.0, np.radians(70.0), count)
    raan, lon_peri, L = (rng.uniform(0.0, 2 * np.pi, count) for _ in range(3))
    K = rng.uniform(-20.0, 20.0, count)
    x = np.array([p, a_e * np.cos(lon_peri), a_e * np.sin(lon_peri),
                  np.tan(i / 2) * np.cos(raan), np.tan(i / 2) * np.sin(raan), L - K])
    return x, K


def _random_bodies(rng, count, low, high):
    direction = rng.normal(size=(3, count))
    return direction / np.linalg.norm(direction, axis=0) * rng.uniform(low, high, count)


def _variables():
    x, lam = dynamics.state_variables()
    K = hy.make_vars('K')
    body = hy.make_vars('sx', 'sy', 'sz')
    return list(x), list(lam), K, list(body)


def _direct_long_double(r, s, gm):
    """Pull on the spacecraft minus pull on the Earth, in numpy's extended precision."""
    r, s = r.astype(np.longdouble), s.astype(np.longdouble)
    d = s - r
    d3 = np.sum(d * d, axis=0) ** 1.5
    s3 = np.sum(s * s, axis=0) ** 1.5
    return gm * (d / d3 - s / s3)


@pytest.mark.parametrize('body, low, high, gm', [
    ('moon', 8.0, 10.0, third_body.MOON_GM_M3_S2 / UNITS.mu_m3_s2),
    ('sun', 3400.0, 3600.0, third_body.SUN_GM_M3_S2 / UNITS.mu_m3_s2),
    ('close', 1.7, 3.0, 0.1),
])
def test_rtn_acceleration_against_the_direct_inertial_formula(body, low, high, gm):
    rng = np.random.default_rng(RNG_SEED)
    count = 400
    x_num, K_num = _random_states(rng, count)
    s_num = _random_bodies(rng, count, low, high)
    x, _, K, s = _variables()
    rtn = hy.cfunc(list(third_body.battin_rtn(x, K, s, gm)), x + [K] + s)
    a_rtn = rtn(np.vstack([x_num, K_num, s_num]))
    r, v = elements.mee_to_cartesian(np.vstack([x_num[:5], x_num[5] + K_num]), 1.0)
    direct = _direct_long_double(r, s_num, gm)
    battin = third_body.battin_inertial(r, s_num, gm)
    worst, worst_battin = 0.0, 0.0
    for k in range(count):
        basis = elements.rtn_basis(r[:, k], v[:, k])
        inertial = basis.T @ a_rtn[:, k]
        scale = float(np.linalg.norm(direct[:, k]))
        worst = max(worst, float(np.linalg.norm(inertial - direct[:, k])) / scale)
        worst_battin = max(worst_battin,
                           float(np.linalg.norm(battin[:, k] - direct[:, k])) / scale)
    print(f'{body}: RTN expression vs direct formula, worst relative {worst:.2e}; '
          f'numpy Battin vs direct {worst_battin:.2e}')
    assert worst < 1e-12
    assert worst_battin < 1e-13


def test_the_direct_formula_in_double_loses_digits_battin_does_not():
    """Why Battin's form: for the Sun at GEO the two pulls agree to 4 digits."""
    rng = np.random.default_rng(RNG_SEED)
    r = _random_bodies(rng, 200, 0.9, 1.1)
    s = _random_bodies(rng, 200, 3500.0, 3550.0)
    gm = third_body.SUN_GM_M3_S2 / UNITS.mu_m3_s2
    exact = _direct_long_double(r, s, gm)
    d = s - r
    double = gm * (d / np.sum(d * d, axis=0) ** 1.5 - s / np.sum(s * s, axis=0) ** 1.5)

    def error(a):
        return float(np.max(np.linalg.norm(a - exact, axis=0) / np.linalg.norm(exact, axis=0)))

    print(f'Sun at GEO: direct formula in double {error(double):.1e}, Battin '
          f'{error(third_body.battin_inertial(r, s, gm)):.1e} (relative)')
    assert error(third_body.battin_inertial(r, s, gm)) < 1e-14 < error(double)


def test_drift_is_the_primer_product():
    rng = np.random.default_rng(RNG_SEED + 1)
    count = 300
    x_num, K_num = _random_states(rng, count)
    lam_num = rng.normal(size=(6, count))
    s_num = _random_bodies(rng, count, 8.0, 10.0)
    x, lam, K, s = _variables()
    gm = 0.0123
    primer, _ = dynamics.primer_vector(x, lam, K)
    drift = third_body.battin_drift(x, K, primer, s, gm)
    definition = dynamics.drift_hamiltonian(x, lam, K, third_body.battin_rtn(x, K, s, gm))
    both = hy.cfunc([drift, definition], x + lam + [K] + s)
    values = both(np.vstack([x_num, lam_num, K_num, s_num]))
    scale = np.abs(values[1]) + 1e-300
    worst = float(np.max(np.abs(values[0] - values[1]) / scale))
    print(f'drift vs (p^2/q^3) A.a_rtn: worst relative {worst:.2e}')
    assert worst < 1e-12


def test_position_is_the_numpy_conversion():
    rng = np.random.default_rng(RNG_SEED + 2)
    x_num, K_num = _random_states(rng, 100)
    x, _, K, _ = _variables()
    position = hy.cfunc(third_body.position(x, K), x + [K])(np.vstack([x_num, K_num]))
    r, _ = elements.mee_to_cartesian(np.vstack([x_num[:5], x_num[5] + K_num]), 1.0)
    assert np.max(np.abs(position - r)) < 1e-15 * 4


@pytest.mark.parametrize('force, position_error_km, distance_km', [
    (third_body.Moon, 11.8 + 31.7 + 1.0, 356000.0 - 42164.0 * 1.6),
    (third_body.Sun, 2.5e-7 * 1.52e8, 1.47e8),  # test_ephemeris.SUN_ANGLE_RAD
])
def test_the_bodies_against_their_inertial_formula_with_erfa(force, position_error_km,
                                                             distance_km):
    """
    The class's RTN acceleration (heyoka's theory) against `inertial` (pyerfa's positions).

    They differ because the positions do: a change ds of the body changes the tidal
    acceleration by at most 3 |ds| / |s - r| of itself (its gradient in s, to first order),
    with |ds| the bound of test_ephemeris and |s - r| the least distance of the body.
    """
    epoch = epochs.parse_utc('2027-03-20T12:00:00')
    spec = SimpleNamespace(epoch_tdb_jd=epoch.tdb, units=UNITS)
    values = force.values(spec)
    assert force.parameters[:3] == ephemeris.TIME_PARAMETERS
    rng = np.random.default_rng(RNG_SEED + 3)
    count = 200
    x_num, K_num = _random_states(rng, count)
    t_num = rng.uniform(0.0, 300 * 86400.0 / UNITS.time_s, count)
    x, _, K, _ = _variables()
    t = hy.make_vars('t')
    par = [hy.par[i] for i in range(len(force.parameters))]
    rtn = hy.cfunc(list(force.rtn(x, K, par, t)), x + [K, t])
    pars = np.repeat(np.array(values)[:, None], count, axis=1)
    a_rtn = rtn(np.vstack([x_num, K_num, t_num]), pars=pars)
    r, v = elements.mee_to_cartesian(np.vstack([x_num[:5], x_num[5] + K_num]), 1.0)
    worst = 0.0
    for k in range(count):
        inertial = force.inertial(r[:, k], values, t_num[k])
        ours = elements.rtn_basis(r[:, k], v[:, k]).T @ a_rtn[:, k]
        worst = max(worst, float(np.linalg.norm(ours - inertial) / np.linalg.norm(inertial)))
    bound = 3.0 * position_error_km / distance_km
    print(f'{force.name}: heyoka theory vs erfa, worst relative {worst:.2e} (bound {bound:.1e})')
    assert worst < bound


@pytest.mark.parametrize('table, direct', [
    (third_body.SUN_TABLE, third_body.erfa_sun_km),
    (third_body.MOON_TABLE, third_body.erfa_moon_km),
])
def test_the_erfa_tables_interpolate_erfa_to_a_metre(table, direct):
    """Degree-5 interpolation between nodes: error ~ amplitude (omega h)^6, below a metre."""
    days = 9940.0 + np.arange(0.0, 3.0, 137.0 / 86400.0)
    interpolated = np.array([table(day) for day in days])
    assert np.max(np.linalg.norm(interpolated - direct(days), axis=1)) < 1e-3
    node = 9941.0
    assert np.allclose(table(node), direct([node])[0], rtol=0.0, atol=1e-6)
