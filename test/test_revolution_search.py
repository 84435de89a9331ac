"""
The search over revolution counts of a free range with a free final longitude.

Also the counters of a solve (docs/solver.md, "Counters"): the summary's equal the sums over
its stages, on five solves (three cheap ones here, the search cancelled midway, and the
slow searches).

The walk's system against central differences; on a minimum-time transfer with a ripple of
one revolution (case A's orbits at 2 N, about 10 revolutions) and on case A's power-limited
transfer at a fixed time, the search returns the lowest of the troughs it met, a minimum of
the cost (checked against fixed-range solves either side of it, an independent
computation); on the paper's Fig. 1 data it reaches the best member of the family from the
guess 70 (docs/validation.md, "End conditions").
"""

import lowthrust_core as lc
from lowthrust_core import (certificate, constant_thrust, end_conditions, problems,
                            revolution_search, solver, spec as spec_module)
from lowthrust_core.constant_thrust import ConstantThrustEnd, final_path
from lowthrust_core.power_limited import costate_scale, PowerLimitedEnd, PowerLimitedProblem
import numpy as np
from numpy.testing import assert_allclose
import pytest

SEED_A = 'config/transfers/seed_om_20rev.yaml'
SEED_C = 'config/transfers/seed_ot_20rev.yaml'
SEED_MT = 'config/transfers/seed_mintime_60rev.yaml'
TIMED = ['time_of_flight_days=26.5786387']
FREE = ['angular_range=free', 'final_longitude=free']
RIPPLE = ['spacecraft.thrust_n=2.0', 'revolutions=10'] + FREE
"""About 10 revolutions at 2 N: the guess lies between a crest and a trough."""


SEED_F = 'config/transfers/seed_ot_10rev.yaml'
COUNTERS = (('continuation_steps', 'steps'), ('rejected_steps', 'rejected_steps'),
            ('propagations', 'propagations'), ('residual_propagations', 'residual_propagations'))
"""(summary key, key of each stage) of the counters that add up over the stages."""


def assert_counters_add_up(stats):
    """Each counter of the stats is the sum of the stages' (docs/solver.md, "Counters")."""
    for total, per_stage in COUNTERS:
        assert stats[total] == sum(stage[per_stage] for stage in stats['stages']), total
    assert stats['propagations'] > 0 and stats['continuation_steps'] > 0


@pytest.mark.parametrize('path, overrides', [
    (SEED_A, []), (SEED_A, ['final_longitude=free']), (SEED_F, [])])
def test_the_counters_of_a_solve_are_the_sums_over_its_stages(path, overrides):
    solution = lc.solve(lc.load(path, overrides), certify=False)
    assert solution.converged, solution.message
    assert_counters_add_up(solution.stats)


@pytest.mark.parametrize('shooting_class, overrides', [
    (PowerLimitedProblem, []), (PowerLimitedEnd, ['final_longitude=free'])])
def test_no_propagation_with_variations_is_made_twice_at_the_same_unknowns(
        monkeypatch, shooting_class, overrides):
    """
    A homotopy's start shoots once (its offset and its first evaluation), and is counted so.

    The power-limited homotopy from zero costates (case A), then the residual homotopy that
    frees the final longitude: every propagation with variational equations of a shooting
    function is at other unknowns, and the solve's counter is their number.
    """
    made = []
    original = shooting_class.shoot

    def shoot(self, z):
        made.append((id(self), np.asarray(z, dtype=float).tobytes()))
        return original(self, z)
    monkeypatch.setattr(shooting_class, 'shoot', shoot)
    solution = lc.solve(lc.load(SEED_A, overrides), certify=False)
    assert solution.converged, solution.message
    assert made and len(set(made)) == len(made)
    if shooting_class is PowerLimitedProblem:
        assert solution.stats['propagations'] == len(made)


def shooting(revolutions=1.5):
    spec = spec_module.parse({**lc.load(SEED_MT).as_dict(), 'revolutions': revolutions,
                              'angular_range': 'free', 'final_longitude': 'free'})
    kind = problems.get(spec.problem)(spec)
    return ConstantThrustEnd(spec, costate_scale(spec), kind.throttle_form(), kind.regularised,
                             final_path(kind.stages()[0][1]))


@pytest.mark.parametrize('homotopy', [False, True])
def test_range_walk_derivatives_match_central_differences(homotopy):
    """df/dc and df/dtau of the walk (K_f moved by tau, the H row dropped)."""
    problem = shooting()
    costates = np.array([0.14, 0.13, 0.002, -0.17, -0.003, -0.03, -0.13])
    z = problem.conditions.join(costates, problem.geometry.kf + 0.02, 0.0)
    walk = revolution_search.RangeWalk(problem, z, problem.geometry.kf + 3.0, homotopy)
    assert len(walk.start) == len(z) - 1
    if homotopy:  # the start solves f(c, 0) = 0 by construction
        assert np.max(np.abs(walk.residual(walk.start, 0.0))) == 0.0
    c, tau = walk.start + 0.001, 0.4
    value, jacobian, rate = walk(c, tau)
    assert_allclose(value, walk.residual(c, tau), rtol=0, atol=0)
    step = 1e-6
    columns = []
    for j in range(len(c)):
        plus, minus = c.copy(), c.copy()
        plus[j] += step
        minus[j] -= step
        columns.append((walk.residual(plus, tau) - walk.residual(minus, tau)) / (2 * step))
    expected = np.array(columns).T
    assert np.max(np.abs(expected)) > 1e-2
    assert_allclose(jacobian, expected, rtol=2e-5, atol=2e-7 * np.max(np.abs(expected)))
    expected_rate = (walk.residual(c, tau + 1e-5) - walk.residual(c, tau - 1e-5)) / 2e-5
    assert np.max(np.abs(expected_rate)) > 1e-4
    assert_allclose(rate, expected_rate, rtol=2e-5, atol=2e-7 * np.max(np.abs(expected_rate)))


def mass_at_fixed_range(revolutions):
    """Return the final mass [kg] of the fixed-range, free-longitude transfer (a cold solve)."""
    spec = lc.load(SEED_MT, ['spacecraft.thrust_n=2.0', f'revolutions={revolutions!r}',
                             'final_longitude=free'])
    solution = lc.solve(spec, certify=False)
    assert solution.converged, solution.message
    return solution.summary()['final_mass_kg']


@pytest.mark.slow
def test_the_search_returns_the_lowest_trough_it_met():
    solution = lc.solve(lc.load(SEED_MT, RIPPLE), certify=False)
    assert solution.converged, solution.message
    summary = solution.summary()
    found = solution.stats[revolution_search.STAGE]
    minima = found['minima']
    # The ripple: more than one trough within the walk (located, or skipped as provably
    # not the lowest).
    assert len(minima) + found['skipped_troughs'] >= 2
    best = max(minima, key=lambda row: row['final_mass_kg'])
    assert summary['revolutions'] == pytest.approx(best['revolutions'], abs=1e-6)
    assert summary['final_mass_kg'] == pytest.approx(best['final_mass_kg'], abs=1e-5)
    low, high = found['walked_revolutions']
    assert low < summary['revolutions'] < high
    assert abs(summary['revolutions'] - 10.0) > 0.1  # not the stationary point beside the guess
    # A minimum along the range: the fixed-range solves either side are lighter, by a
    # second-order amount (the first-order term is H~ = 0).
    either_side = [mass_at_fixed_range(summary['revolutions'] + d)
                   for d in (-0.02, 0.02)]
    assert max(either_side) < summary['final_mass_kg']
    assert summary['final_mass_kg'] - min(either_side) < 0.05
    # The other troughs, solved as fixed ranges, are lighter.
    for row in minima:
        if row is not best:
            assert mass_at_fixed_range(row['revolutions']) < best['final_mass_kg']
    assert solution.stats['range_curvature'] < 0.0
    stages = [stage['stage'] for stage in solution.stats['stages']]
    assert revolution_search.STAGE in stages and end_conditions.STAGE not in stages
    assert_counters_add_up(solution.stats)


@pytest.mark.slow
def test_fig1_minimum_time_over_any_revolutions_from_70():
    """The best member of the fixed-range sweep 66-76 rev is 885.360 kg at 71.8 rev."""
    solution = lc.solve(lc.load(SEED_MT, ['revolutions=70'] + FREE), certify=False)
    assert solution.converged, solution.message
    summary = solution.summary()
    assert summary['final_mass_kg'] >= 885.360 - 1e-3
    assert 71.0 < summary['revolutions'] < 72.5


def energy_at_fixed_range(revolutions):
    """Return J1 [m^2/s^3] of case A at 26.5786387 days over a fixed range, longitude free."""
    spec = lc.load(SEED_A, [*TIMED, f'revolutions={revolutions!r}', 'final_longitude=free'])
    solution = lc.solve(spec)
    assert solution.converged, solution.message
    return solution.summary()['energy_cost_m2_s3']


@pytest.mark.slow
def test_power_limited_at_a_fixed_time_over_any_revolutions():
    """Case A's 20-rev free-time optimum, 26.5786387 d: the best range at that time is longer."""
    solution = lc.solve(lc.load(SEED_A, TIMED + FREE))
    assert solution.converged, solution.message
    summary = solution.summary()
    assert summary['time_of_flight_days'] == pytest.approx(26.5786387, rel=1e-10)
    best = summary['energy_cost_m2_s3']
    # Independent solves of the fixed-range problem at that time: the guess costs more, and
    # so do the ranges either side of the search's answer (a minimum, to second order).
    assert energy_at_fixed_range(20.0) > best
    either_side = [energy_at_fixed_range(summary['revolutions'] + d) for d in (-0.02, 0.02)]
    assert min(either_side) > best
    assert max(either_side) - best < 1e-3 * best
    assert energy_at_fixed_range(summary['revolutions']) == pytest.approx(best, rel=1e-9)
    cert = certificate.certify_solution(solution)
    assert cert.max_element_error <= 1e-6
    assert abs(cert.longitude_error_rad) <= 1e-6


@pytest.mark.parametrize('stop', ['cancel', 'time_budget'])
def test_a_search_stopped_midway_is_a_status_with_a_whole_solution(stop, request):
    """
    Cancelled (or out of time) during the walk: a status, the summary still builds.

    The time budget ends where the cancel comes: after the search's fifth progress line the
    solver's clock (time.perf_counter, a conftest.Clock) jumps past the budget.
    """
    seen = []
    clock = request.getfixturevalue('budget_clock') if stop == 'time_budget' else None

    def searched():
        return seen.count(revolution_search.STAGE) >= 5

    def progress(tau, residual, step, stage):
        seen.append(stage)
        if clock is not None and searched():
            clock.run_out()

    def cancel():
        return clock is None and searched()
    solution = lc.solve(lc.load(SEED_A, TIMED + FREE), progress=progress, cancel=cancel)
    assert not solution.converged
    assert solution.status == ('cancelled' if stop == 'cancel' else 'time_budget')
    assert searched()
    summary = solution.summary()
    assert summary['status'] == solution.status
    assert len(summary['costates']) == 6
    assert solution.stats['stages'][-1]['stage'] == revolution_search.STAGE
    # The stage's tau is the message's, that of the last progress line.
    assert solution.stats['stages'][-1]['tau'] == solution.tau
    assert f'at tau = {solution.tau:.6g}' in solution.message
    assert_counters_add_up(solution.stats)


def cost_and_k_row(path, overrides, revolutions):
    """Solve a fixed range (longitude free); return K_f, the cost and H~ of the free range."""
    free_spec = lc.load(path, overrides + FREE)
    kind = problems.get(free_spec.problem)(free_spec)
    problem = (PowerLimitedEnd(free_spec) if not kind.requires_thruster
               else kind.end_shooting(free_spec))
    conditions = problem.conditions
    solution = lc.solve(lc.load(path, overrides + [f'revolutions={revolutions!r}',
                                                   'final_longitude=free']), certify=False)
    assert solution.converged, solution.message
    restart = solution.restart_costates()
    k_final = solution.trajectory.geometry.kf
    l_t = restart[-1] if conditions.timed else 0.0
    free = problem.geometry.free + ([6] if kind.requires_thruster else [])
    end = problem.terminal_state(conditions.join(restart[free], k_final, l_t))
    h = conditions.values(end)[0][conditions.rows.index(end_conditions.HAMILTONIAN_ROW)]
    return k_final, conditions.cost(end), h, costate_scale(free_spec)


@pytest.mark.parametrize('path, overrides, revolutions, scaled', [
    (SEED_A, TIMED, 21.0, True),
    (SEED_MT, ['spacecraft.thrust_n=2.0'], 10.0, False),
])
def test_the_cost_changes_along_the_range_as_minus_the_k_row(path, overrides, revolutions,
                                                             scaled):
    """
    c'(K_f) = -H~ (c = -m at constant thrust) and -sigma H~ (c = J1, power-limited).

    A central difference of the cost over two fixed-range solves 0.002 rev apart against
    the K_f row at both: the sign is what the walk's brackets rely on.
    """
    k1, c1, h1, sigma = cost_and_k_row(path, overrides, revolutions)
    k2, c2, h2, _ = cost_and_k_row(path, overrides, revolutions + 0.002)
    slope = (c2 - c1) / (k2 - k1)
    expected = -(h1 + h2) / 2.0 * (sigma if scaled else 1.0)
    assert abs(expected) > 1e-8
    assert slope == pytest.approx(expected, rel=1e-3)


def mass_at_fixed_time_and_range(overrides, revolutions):
    """Return the final mass [kg] over a fixed range at the fixed time, longitude free."""
    solution = lc.solve(lc.load(SEED_C, overrides + [f'revolutions={revolutions!r}',
                                                     'final_longitude=free']), certify=False)
    assert solution.converged, solution.message
    return solution.summary()['final_mass_kg']


@pytest.mark.slow
def test_fuel_optimal_at_a_fixed_time_takes_its_revolutions_from_the_power_limited_search():
    """
    Case C's data at 22.4 days: guided by the power-limited search, then freed locally.

    Its optimum needs 0.72 times T/m0 (`constant_thrust.GUIDE_RATIO`): no path from the
    fastest transfer.
    """
    overrides = ['time_of_flight_days=22.4']
    solution = lc.solve(lc.load(SEED_C, overrides + FREE))
    assert solution.converged, solution.message
    summary = solution.summary()
    stages = [stage['stage'] for stage in summary['stages']]
    assert solution.stats['guide_ratio'] <= constant_thrust.GUIDE_RATIO
    assert revolution_search.STAGE in stages and 'flight_time' not in stages
    assert stages[-1] == 'polish'
    assert summary['time_of_flight_days'] == pytest.approx(22.4, rel=1e-10)
    assert summary['range_curvature'] < 0.0
    best = summary['final_mass_kg']
    # Independent fixed-range solves at that time: either side and the guess are lighter.
    for revolutions in (summary['revolutions'] - 0.02, summary['revolutions'] + 0.02, 20.0):
        assert mass_at_fixed_time_and_range(overrides, revolutions) < best
    assert summary['certificate_passes'], summary['certificate']


def test_revolutions_are_optional_only_with_both_ends_free():
    data = {k: v for k, v in lc.load(SEED_MT).as_dict().items() if k != 'revolutions'}
    spec = spec_module.parse({**data, 'angular_range': 'free', 'final_longitude': 'free'})
    assert spec.revolutions is None
    for ends in ({}, {'angular_range': 'free'}, {'final_longitude': 'free'}):
        with pytest.raises(spec_module.SpecError) as error:
            spec_module.parse({**data, **ends})
        assert error.value.field == 'revolutions'


def test_the_start_of_a_minimum_time_search_does_not_depend_on_the_guess():
    """
    N r(N) is constant (docs/method.md, section 9): the start is the same from 15 and 60.

    Each start is one power-limited solve at the guess, or at SCREEN_REVOLUTIONS if shorter
    (from 60 and without a guess: the averaged estimate stands for it), and the picks are
    reported in the stats.
    """
    picks = []
    for guess in (15.0, 60.0, None):
        spec = lc.load(SEED_MT, FREE + [f'revolutions={"null" if guess is None else guess}'])
        run = solver.Run(spec, None, None)
        picks.append(revolution_search.start_revolutions(run))
        record = run.stats['revolution_start']
        assert record['guess_revolutions'] == guess
        assert record['start_revolutions'] == picks[-1]
        assert record['screen_revolutions'] == min(guess or record['averaged_revolutions'],
                                                   revolution_search.SCREEN_REVOLUTIONS)
        assert record['thrust_ratio'] * record['screen_revolutions'] == \
            pytest.approx(picks[-1] * revolution_search.START_RATIO, rel=1e-12)
        assert_counters_add_up(run.finish())
    assert picks[0] == pytest.approx(picks[1], rel=5e-3)
    assert picks[2] == picks[1]
    # Within 3.5 % of the optimum at 71.75 revolutions (test_fig1_... below).
    assert picks[1] == pytest.approx(71.75, rel=0.035)


@pytest.mark.slow
def test_the_ranges_searched_do_not_depend_on_the_phase_of_the_start():
    """
    From 20 and 20.3 revolutions (case A at a fixed time) the same quarter revolutions.

    The trend's samples lie on whole revolution counts and the walk on quarter ones, so both
    searches bracket the same troughs and return the same answer.
    """
    found = []
    for guess in (20.0, 20.3):
        solution = lc.solve(lc.load(SEED_A, TIMED + FREE + [f'revolutions={guess!r}']),
                            certify=False)
        assert solution.converged, solution.message
        found.append((solution.summary(), solution.stats[revolution_search.STAGE]))
    (first, walk), (second, other) = found
    ends = np.array(walk['walked_revolutions'])
    assert_allclose(ends * 4.0, np.round(ends * 4.0), atol=1e-9)
    assert_allclose(other['walked_revolutions'], ends, atol=1e-9)
    assert [row['revolutions'] for row in other['minima']] == pytest.approx(
        [row['revolutions'] for row in walk['minima']], abs=1e-6)
    assert second['energy_cost_m2_s3'] == pytest.approx(first['energy_cost_m2_s3'], rel=1e-9)
    assert second['revolutions'] == pytest.approx(first['revolutions'], abs=1e-9)
