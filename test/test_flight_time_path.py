"""
The cheapest transfer in a given time: the continuation in the flight time from the fastest.

The start (docs/method.md, "The path in the flight time"): the minimum-time extremal of any
costates, scaled by alpha with l_t = (1 - alpha) T/c, is flown again by the fixed-time
fuel-optimal equations with every terminal row scaled as derived, checked by propagating
both systems. The path itself is solved in test_failure_reports.py (the request `path`: a
certified transfer heavier than the fastest, with coast arcs, stopped in each of its stages
and resumed from the saved directories; a request below the minimum time refused with it);
the independent fixed-range checks are in docs/validation.md (a solve each, too long for CI).
"""

import lowthrust_core as lc
from lowthrust_core import flight_time_path, problems, spec as spec_module
from lowthrust_core.constant_thrust import ConstantThrustEnd, final_path
from lowthrust_core.power_limited import costate_scale
import numpy as np
from numpy.testing import assert_allclose
import pytest

SEED_C = 'config/transfers/seed_ot_20rev.yaml'


def spec_of(**keys):
    return spec_module.parse({**lc.load(SEED_C).as_dict(), **keys})


def end_problem(spec, eps):
    kind = problems.get(spec.problem)(spec)
    path = final_path(kind.stages()[0][1])
    if kind.regularised:
        path = (1.0, 0.0, eps, 0.0, 1e-30, 0.0)
    return ConstantThrustEnd(spec, costate_scale(spec), kind.throttle_form(), kind.regularised,
                             path)


def test_scaled_minimum_time_costates_fly_the_same_extremal():
    """
    Costates alpha (lambda*, l_m*), l_t = (1 - alpha) T/c: the same extremal, rows scaled.

    Any costates (not a solution): the minimum-time extremal in K and the fuel-optimal one in
    s at eps = 1e-12 with alpha = 2 alpha* (S >= 1/c at the samples, so the throttle is 1 to
    1e-11) reach the same elements and time; l_LK, l_m and H at K_f are alpha times the
    minimum-time ones. alpha* makes the sampled minimum of S exactly zero.
    """
    days = 3.0
    fastest_spec = spec_of(problem='min_time', revolutions=1.5, angular_range='free',
                           final_longitude='free')
    timed_spec = spec_of(revolutions=1.5, angular_range='free', final_longitude='free',
                         time_of_flight_days=days)
    fastest, timed = end_problem(fastest_spec, None), end_problem(timed_spec, 1e-12)
    costates = np.array([0.14, 0.13, 0.002, -0.17, -0.003, -0.03, -0.13])
    k_final = fastest.geometry.kf + 0.02
    kind = problems.get('min_time')(fastest_spec)
    trajectory = kind.trajectory(costates, k_final)
    g = trajectory.geometry
    switching = trajectory.sample(np.linspace(g.k0, k_final, 800))['switching']
    c, thrust = timed.pars['exhaust_velocity'], timed.pars['thrust']
    scaled, l_t, alpha_star = flight_time_path.start_from_minimum_time(costates, switching, c,
                                                                       thrust)
    assert np.min(alpha_star * switching - (1.0 - alpha_star) / c) == pytest.approx(0.0,
                                                                                    abs=1e-14)
    alpha = 2.0 * alpha_star
    assert np.min(alpha * switching - (1.0 - alpha) / c) >= 1.0 / c
    l_t = (1.0 - alpha) * thrust / c
    expected = fastest.terminal_state(fastest.conditions.join(costates, k_final, 0.0))
    found = timed.terminal_state(timed.conditions.join(alpha * costates, k_final, l_t))
    names = expected.layout.states
    value = {name: found.final[found.layout.states.index(name)] for name in names}
    for name in ('p', 'ex', 'ey', 'ix', 'iy', 'LK', 'm', 't'):
        assert_allclose(value[name], expected.final[names.index(name)], rtol=1e-9,
                        atol=1e-10)
    for name in ('l_p', 'l_ex', 'l_LK', 'l_m'):
        assert_allclose(value[name], alpha * expected.final[names.index(name)], rtol=1e-8,
                        atol=1e-10)
    assert abs(expected.hamiltonian) > 1e-6  # not a solution: H* is not zero at K_f
    assert_allclose(found.hamiltonian, alpha * expected.hamiltonian, rtol=1e-8)
