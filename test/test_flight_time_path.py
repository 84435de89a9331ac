"""
The cheapest transfer in a given time: the continuation in the flight time from the fastest.

The start (docs/method.md, "The path in the flight time"): the minimum-time extremal of any
costates, scaled by alpha with l_t = (1 - alpha) T/c, is flown again by the fixed-time
fuel-optimal equations with every terminal row scaled as derived, checked by propagating
both systems. The path (slow): a request below the minimum time is refused with it; a
request above it, cancelled in the continuation of the flight time, reports where it stopped
and resumes from its saved directory to a certified transfer heavier than the fastest (the
independent fixed-range checks are in docs/validation.md: a solve each, too long for CI).
"""

import json
import re

import lowthrust_core as lc
from lowthrust_core import flight_time_path, problems, spec as spec_module, storage
from lowthrust_core.constant_thrust import ConstantThrustEnd, final_path
from lowthrust_core.power_limited import costate_scale
import numpy as np
from numpy.testing import assert_allclose
import pytest

SEED_C = 'config/transfers/seed_ot_20rev.yaml'
SHORT = {'spacecraft': {'mass_kg': 1000.0, 'thrust_n': 4.0, 'isp_s': 1800.0},
         'revolutions': 5.0, 'angular_range': 'free', 'final_longitude': 'free',
         'solver': {'time_budget_s': 3600.0}}
"""Case C's orbits with a stronger thruster: about 5.7 revolutions at full thrust (a wall
budget for a loaded machine: the test checks the answer, the benchmarks the time)."""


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


@pytest.mark.slow
def test_below_the_minimum_time_is_refused_and_a_cancel_in_the_path_resumes(tmp_path):
    """
    Refused below T_min with T_min in the message; above it cancelled in `flight_time`.

    The cancelled solve reports the stage and tau of the last progress line and no quantity
    of another problem (the requested time marked fixed, the unreached mass null); the saved
    directory holds the point reached (not zeros) and a warm start from it converges at the
    requested time, certified, heavier than the minimum-time transfer and with coast arcs.
    """
    refused = lc.solve(spec_of(**SHORT, time_of_flight_days=1.0))
    assert refused.status == 'infeasible', refused.message
    match = re.search(r'the fastest transfer takes ([0-9.]+) days', refused.message)
    assert match, refused.message
    fastest = refused.stats['minimum_time']
    assert float(match.group(1)) == pytest.approx(fastest['time_of_flight_days'], abs=0.005)
    lines = []

    def progress(tau, residual, step, stage, propagations, detail):
        lines.append((stage, int(step), float(tau), detail.get('time_of_flight_days')))

    def cancel():
        return sum(line[0] == flight_time_path.STAGE for line in lines) >= 2

    days = 6.3
    assert days > fastest['time_of_flight_days'] + 0.3
    solution = lc.solve(spec_of(**SHORT, time_of_flight_days=days), progress=progress,
                        cancel=cancel)
    assert solution.status == 'cancelled', solution.message
    stage, step, tau, reached_days = lines[-1]
    assert stage == flight_time_path.STAGE and reached_days < days
    summary = solution.summary()
    assert summary['reached'] == {'stage': stage, 'step': step, 'tau': tau}
    assert solution.message.startswith(f'{stage} stage of fuel_optimal: ')
    assert f'at tau = {tau:.6g} (step {step})' in solution.message
    assert summary['time_of_flight_days'] == days and summary['time_of_flight_fixed'] is True
    assert summary['final_mass_kg'] is None and summary['revolutions'] is None
    directory = storage.save(solution, tmp_path / 'stopped')
    restart = json.loads((directory / storage.COSTATES_FILE).read_text())
    assert np.any(np.abs(restart['restart_costates'][:7]) > 1e-3)
    resumed = lc.solve(spec_of(**SHORT, time_of_flight_days=days),
                       initial_costates=restart['restart_costates'])
    assert resumed.converged, resumed.message
    summary = resumed.summary()
    assert summary['time_of_flight_days'] == pytest.approx(days, rel=1e-9)
    assert resumed.certificate['max_element_error'] <= 1e-6
    assert summary['final_mass_kg'] > fastest['final_mass_kg'] + 1.0
    assert summary['thrust_arc_count'] >= 2
