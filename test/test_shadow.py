"""
The smoothed shadow of the dynamics against the hard models of Montenbruck & Gill.

A geostationary orbit flown for three days around the March equinox of 2027 (an eclipse
every night, the longest of the season, about 70 minutes) sampled every second: the
smoothed conical shadow against the hard conical one as its smoothing goes to the final one
(largest difference, eclipse entry and exit times at nu = 1/2 and at the penumbra's levels
0.1 and 0.9), its symbolic derivatives against central differences, the smoothed
cylindrical one against the hard cylinder, the thrust factor classes (heyoka's Sun) against
their certificate form (pyerfa's Sun), the steps that end before each edge, and the Taylor
quadrature of nu through an eclipse at the final and the smallest smoothing.
"""

from types import SimpleNamespace

import heyoka as hy
from lowthrust_core import epochs, integrators, shadow, third_body
from lowthrust_core import spec as spec_module
from lowthrust_core.units import CanonicalUnits
import numpy as np
import pytest

UNITS = CanonicalUnits(42164e3, 3.986004418e14)
KM_DU = 1e3 / UNITS.length_m
EARTH_RADIUS = shadow.EARTH_RADIUS_KM * KM_DU
SUN_RADIUS = shadow.SUN_RADIUS_KM * KM_DU
FINAL = spec_module.SOLVER_DEFAULTS[shadow.SMOOTHING]
"""The final eclipse smoothing of the continuation."""
EPOCH = epochs.parse_utc('2027-03-18T00:00:00')
SPEC = SimpleNamespace(epoch_tdb_jd=EPOCH.tdb, units=UNITS,
                       solver={shadow.SMOOTHING: FINAL})
SECONDS = np.arange(0.0, 3 * 86400.0, 1.0)
T = SECONDS / UNITS.time_s
LONGITUDE0 = 1.0
"""True longitude of the geostationary orbit at the epoch [rad]; L = L0 + t (n = 1)."""


def _geo_state():
    """Return the states x = (1, 0, 0, 0, 0, 0) at K = L0 + t, and the positions [DU]."""
    count = T.size
    K = LONGITUDE0 + T
    x = np.vstack([np.ones(count), np.zeros((5, count))])
    r = np.vstack([np.cos(K), np.sin(K), np.zeros(count)])
    return x, K, r


def _sun_dynamics():
    """Return the dynamics' Sun [DU] along T (the class's expression, compiled)."""
    t = hy.make_vars('t')
    par = [hy.par[i] for i in range(len(third_body.Sun.parameters))]
    function = hy.cfunc(third_body.Sun.body(par, t), [t])
    values = third_body.Sun.values(SPEC)
    return function(T[None, :], pars=np.repeat(np.array(values)[:, None], T.size, axis=1))


def _smoothed(model, r, sun, smoothing):
    rv, sv = hy.make_vars('rx', 'ry', 'rz'), hy.make_vars('sx', 'sy', 'sz')
    expression = shadow.smoothed_factor(model, list(rv), list(sv), EARTH_RADIUS, SUN_RADIUS,
                                        smoothing)
    return hy.cfunc([expression], list(rv) + list(sv))(np.vstack([r, sun]))[0]


def _crossings(nu, level):
    """Return the times [s] where nu crosses `level`: (entries, going down; exits, up)."""
    below = nu < level
    change = np.nonzero(below[1:] != below[:-1])[0]
    times = SECONDS[change] + (level - nu[change]) / (nu[change + 1] - nu[change])
    entering = below[change + 1]
    return times[entering], times[~entering]


def _compare(nu, reference, level):
    entries, exits = _crossings(nu, level)
    entries_ref, exits_ref = _crossings(reference, level)
    assert len(entries) == len(entries_ref) == 3 and len(exits) == len(exits_ref) == 3
    return (float(np.max(np.abs(entries - entries_ref))),
            float(np.max(np.abs(exits - exits_ref))), exits_ref - entries_ref)


@pytest.fixture(scope='module')
def orbit():
    x, K, r = _geo_state()
    return x, K, r, _sun_dynamics()


def test_smoothed_conical_converges_to_the_hard_conical(orbit):
    """
    The smoothed conical factor is the hard one inside the penumbra and tends to it as eps^1.5.

    Only the clamp at the contacts differs from the model, by about 0.62 eps^1.5 at most
    (measured 1.6e-3, 6.2e-4 and 2.2e-4 at eps 0.02, 0.01 and 0.005); between nu = 0.1 and
    0.9 the two agree to 7.6e-11 (the hard formula's acos near 1), the entry and exit times
    (nu = 0.5, 0.1, 0.9) to 1e-8 s.
    """
    x, K, r, sun = orbit
    hard = shadow.hard_factor('conical', r, sun, EARTH_RADIUS, SUN_RADIUS)
    worst = {}
    for smoothing in (4 * FINAL, 2 * FINAL, FINAL):
        difference = np.abs(_smoothed('conical', r, sun, smoothing) - hard)
        worst[smoothing] = difference.max()
        print(f'conical, eps {smoothing:g}: largest |nu smoothed - nu hard| '
              f'{worst[smoothing]:.2e}')
        assert worst[smoothing] < 0.7 * smoothing ** 1.5
    assert worst[4 * FINAL] > 5.0 * worst[FINAL], 'about 8 = 4^1.5'
    smooth = _smoothed('conical', r, sun, FINAL)
    inner = (hard > 0.1) & (hard < 0.9)
    print(f'inside the penumbra (0.1 < nu < 0.9) within {np.abs(smooth - hard)[inner].max():.1e}')
    assert np.abs(smooth - hard)[inner].max() < 1e-9
    for level in (0.5, 0.1, 0.9):
        entry, exit_, durations = _compare(smooth, hard, level)
        print(f'conical, eps {FINAL}, nu = {level}: entry within '
              f'{entry:.1e} s, exit within {exit_:.1e} s; eclipses '
              f'{", ".join(f"{d / 60:.2f}" for d in durations)} min')
        assert entry < 1e-3 and exit_ < 1e-3
    penumbra = (hard > 0.0) & (hard < 1.0)
    assert 100 < penumbra.sum() / 6 < 200, 'a penumbra of about 2 minutes at each edge'


def test_the_conical_derivatives_against_central_differences(orbit):
    """The derivatives of nu in r and s (heyoka's) against central differences at the edges."""
    x, K, r, sun = orbit
    hard = shadow.hard_factor('conical', r, sun, EARTH_RADIUS, SUN_RADIUS)
    picks = [np.argmin(np.abs(hard - level) + (hard == level) * 9) for level in
             (1e-3, 0.05, 0.5, 0.95, 1.0 - 1e-3)]
    picks = picks + [picks[0] - 3, picks[-1] + 3]  # just outside the contacts
    rv, sv = hy.make_vars('rx', 'ry', 'rz'), hy.make_vars('sx', 'sy', 'sz')
    variables = list(rv) + list(sv)
    for smoothing in (shadow.MIN_SMOOTHING, FINAL, 0.62):
        nu = shadow.smoothed_factor('conical', list(rv), list(sv), EARTH_RADIUS, SUN_RADIUS,
                                    smoothing)
        function = hy.cfunc([nu] + [hy.diff(nu, v) for v in variables], variables)
        point = np.ascontiguousarray(np.vstack([r, sun])[:, picks])
        exact = function(point)[1:]
        step = np.array([1e-7] * 3 + [1e-4] * 3)[:, None]
        central = np.empty_like(exact)
        for k in range(6):
            shift = np.zeros((6, 1))
            shift[k] = step[k]
            central[k] = (function(point + shift)[0] - function(point - shift)[0]) / (2 * step[k])
        error = np.abs(central - exact) / (np.abs(exact).max(axis=0) + 1.0)
        print(f'eps {smoothing}: largest |d nu/dx - central difference| {error.max():.1e} '
              f'(relative to max |d nu/dx| + 1, {np.abs(exact).max():.1e})')
        assert error.max() < 1e-5


def test_smoothed_cylindrical_tends_to_the_hard_cylinder(orbit):
    x, K, r, sun = orbit
    hard = shadow.hard_factor('cylindrical', r, sun, EARTH_RADIUS, SUN_RADIUS)
    worst = []
    for smoothing in (0.3, 0.1, 0.03):
        entry, exit_, durations = _compare(_smoothed('cylindrical', r, sun, smoothing), hard,
                                           0.5)
        worst.append(max(entry, exit_))
        print(f'cylindrical, eps {smoothing}: entry within {entry:.2f} s, exit within '
              f'{exit_:.2f} s; eclipses {", ".join(f"{d / 60:.2f}" for d in durations)} min')
    assert max(worst) < 2.0
    far = np.abs(_smoothed('cylindrical', r, sun, 0.03) - hard) > 1e-6
    assert far.sum() < 6 * 60, 'the smoothed cylinder differs only within a minute of the edges'


def test_the_mid_penumbra_of_the_conical_is_the_cylinder_to_a_second(orbit):
    """Zero u is c = b; with d = s - r instead of s the cone of the Sun's centre widens."""
    x, K, r, sun = orbit
    conical = shadow.hard_factor('conical', r, sun, EARTH_RADIUS, SUN_RADIUS)
    cylinder = shadow.hard_factor('cylindrical', r, sun, EARTH_RADIUS, SUN_RADIUS)
    entry, exit_, _ = _compare(conical, cylinder, 0.5)
    assert entry < 2.0 and exit_ < 2.0


@pytest.mark.parametrize('force', [shadow.Conical, shadow.Cylindrical])
def test_the_thrust_factor_against_its_certificate_form(orbit, force):
    """The class's factor (state, heyoka's Sun) against `hard` (pyerfa's Sun), every 20 s."""
    x, K, r, _ = orbit
    values = force.values(SPEC)
    assert force.parameters[-1] == shadow.SMOOTHING and values[-1] == SPEC.solver[
        shadow.SMOOTHING]
    variables = hy.make_vars('p', 'ex', 'ey', 'ix', 'iy', 'LK', 'K', 't')
    par = [hy.par[i] for i in range(len(force.parameters))]
    function = hy.cfunc([force.factor(list(variables[:6]), variables[6], par, variables[7])],
                        list(variables))
    every = slice(None, None, 20)
    inputs = np.vstack([x[:, every], K[every], T[every]])
    smooth = function(inputs, pars=np.repeat(np.array(values)[:, None], inputs.shape[1],
                                             axis=1))[0]
    hard = np.array([force.hard(r[:, k], values, T[k])
                     for k in range(0, T.size, 20)])
    seconds = SECONDS[every]
    below, below_hard = smooth < 0.5, hard < 0.5
    edges = seconds[1:][below[1:] != below[:-1]]
    edges_hard = seconds[1:][below_hard[1:] != below_hard[:-1]]
    assert len(edges) == len(edges_hard) == 6
    assert np.max(np.abs(edges - edges_hard)) <= 20.0, 'the same 20 s sample'


def _thrust_through_the_shadow(model, tolerance, smoothing, edges, max_delta_t=None):
    """
    Return the state after three revolutions of a circular orbit pushed through the shadow.

    Radius 1 DU, a tangential push of 1e-2 DU/TU^2 times the smoothed nu of `model` (the Sun
    fixed on the x axis, 1 au away), the quadrature w' = nu; with `edges`, the events of
    `integrators.edge_events`.
    """
    r, v = hy.make_vars('x', 'y', 'z'), hy.make_vars('vx', 'vy', 'vz')
    w = hy.make_vars('w')
    sun = [hy.expression(v) for v in (149597870.7 * KM_DU, 0.0, 0.0)]
    nu = shadow.smoothed_factor(model, list(r), sun, EARTH_RADIUS, SUN_RADIUS, hy.par[0])
    speed = hy.sqrt(sum(c * c for c in v))
    gravity = sum(c * c for c in r) ** 1.5
    system = ([(a, b) for a, b in zip(r, v)]
              + [(b, -a / gravity + 1e-2 * nu * b / speed) for a, b in zip(r, v)] + [(w, nu)])
    events = ([hy.t_event(level, callback=integrators.ContinueStep())
               for level in shadow.edge_levels(model, list(r), sun, EARTH_RADIUS, SUN_RADIUS,
                                               hy.par[0])] if edges else [])
    ta = hy.taylor_adaptive(system, [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0], tol=tolerance,
                            pars=[smoothing], t_events=events)
    options = {} if max_delta_t is None else {'max_delta_t': max_delta_t}
    outcome = ta.propagate_until(6.0 * np.pi, **options)
    assert outcome[0] == hy.taylor_outcome.time_limit
    return ta.state.copy()


@pytest.mark.parametrize('model, smoothing', [('conical', FINAL), ('conical', 0.1),
                                              ('cylindrical', 0.62)])
def test_a_step_ends_before_the_edge_of_the_shadow(model, smoothing):
    """
    A step ends before each edge of the shadow, so the propagation meets its tolerance.

    Far from the edge nu is 1 or 0 to double precision, its Taylor coefficients vanish and
    heyoka's steps, sized by the orbit, jump the edge: at 1e-14 the flight through three
    eclipses misses the reference by 0.080 (conical, FINAL), 0.34 (conical, eps 0.1) and
    0.093 (the cylinder's tanh at 0.62). With the steps ended at the levels of
    `shadow.edge_levels` the propagations at 1e-10 and 1e-14 agree with a reference of steps
    below 14 s to 2.4e-10 (conical; the tanh 3.1e-8) and 1.1e-12.
    """
    reference = _thrust_through_the_shadow(model, 1e-15, smoothing, False, max_delta_t=1e-3)
    loose = _thrust_through_the_shadow(model, 1e-10, smoothing, True)
    tight = _thrust_through_the_shadow(model, 1e-14, smoothing, True)
    blind = _thrust_through_the_shadow(model, 1e-14, smoothing, False)
    print(f'{model}, eps {smoothing}: with the edges {np.abs(loose - reference).max():.1e} '
          f'(1e-10), {np.abs(tight - reference).max():.1e} (1e-14); without '
          f'{np.abs(blind - reference).max():.1e}')
    assert np.abs(loose - reference).max() < 1e-7
    assert np.abs(tight - reference).max() < 1e-10
    assert np.abs(blind - reference).max() > 1e-5


@pytest.mark.parametrize('smoothing', [FINAL, shadow.MIN_SMOOTHING])
def test_one_revolution_through_the_shadow_integrates_the_factor(smoothing):
    """
    The Taylor quadrature of nu through an eclipse is its Gauss-Legendre quadrature.

    A circular orbit of 1 DU (the Sun fixed on the x axis, 1 au away) flown for one
    revolution with w' = nu, the steps ended at `shadow.edge_levels`, tolerance 1e-14:
    w(2 pi) against 16-point Gauss-Legendre over 20000 panels of the same nu along
    (cos t, sin t) (40000 panels change it by 4e-14), both finite. Measured: 4.4e-13 at eps
    0.005 (3.1e-13 at 0.01), 4.9e-14 at 0.0025. Before the softplus was written with its
    exponentials small inside the penumbra (`shadow._Contacts`) the clamp's exp overflowed at
    small eps: at 0.0025 nu itself was NaN and the propagation stopped at its first step.
    """
    position, velocity = hy.make_vars('x', 'y', 'z'), hy.make_vars('vx', 'vy', 'vz')
    w = hy.make_vars('w')
    sun = [hy.expression(v) for v in (149597870.7 * KM_DU, 0.0, 0.0)]
    geometry = (sun, EARTH_RADIUS, SUN_RADIUS, hy.par[0])
    nu = shadow.smoothed_factor('conical', list(position), *geometry)
    gravity = sum(c * c for c in position) ** 1.5
    system = ([(a, b) for a, b in zip(position, velocity)]
              + [(b, -a / gravity) for a, b in zip(position, velocity)] + [(w, nu)])
    events = [hy.t_event(level, callback=integrators.ContinueStep())
              for level in shadow.edge_levels('conical', list(position), *geometry)]
    ta = hy.taylor_adaptive(system, [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0], tol=1e-14,
                            pars=[smoothing], t_events=events)
    assert ta.propagate_until(2.0 * np.pi)[0] == hy.taylor_outcome.time_limit
    nodes, weights = np.polynomial.legendre.leggauss(16)
    bounds = np.linspace(0.0, 2.0 * np.pi, 20001)
    middle, half = (bounds[1:] + bounds[:-1]) / 2.0, (bounds[1:] - bounds[:-1]) / 2.0
    t = (middle[:, None] + half[:, None] * nodes).ravel()
    factor = hy.cfunc([nu], list(position))
    values = factor(np.vstack([np.cos(t), np.sin(t), np.zeros_like(t)]),
                    pars=np.full((1, t.size), smoothing))[0]
    reference = np.sum(values.reshape(middle.size, nodes.size) * weights * half[:, None])
    print(f'eps {smoothing}: w(2 pi) {ta.state[6]:.15f}, Gauss-Legendre {reference:.15f}, '
          f'{ta.state[6] - reference:.1e}')
    assert np.isfinite(reference) and 5.9 < reference < 6.0, 'an eclipse of about 1/20 rev'
    assert abs(ta.state[6] - reference) < 1e-12
