"""
Failure reports of fixed-time, free-range fuel-optimal solves stopped in each of their stages.

Three requests, one for each way such a solve goes (`constant_thrust.ConstantThrust.solve`):
the final longitude fixed (the power-limited stage, the blend, the end conditions, the
sharpening), and, the longitude free too, the two routes of `_free_end`: the power-limited
range as guide (its rms acceleration at most GUIDE_RATIO T/m0) and the path from the fastest
transfer (above it: the minimum-time transfer, then the continuation in the flight time).
The route a request takes is asserted from its stages.

One solve of each records its progress lines (stage, step, tau, and the elapsed time net of
the compilations it waited for). Then, for each stage, one solve is cancelled after the
progress call in the middle of that stage (the path of a solve does not depend on the clock,
so it stops after that very line), and one runs out of its time budget there (the solver's
clock made to jump past the budget in that progress call); one solve of each request is also
given, on the real clock, the time budget at which the recorded solve was in the middle of
its middle stage (the machine's load moves where it stops). Each stop must report the stage
and tau of its own last progress line, no quantity of another problem (the requested flight
time marked fixed; null for what was not reached), and the directory a stopped solve is saved
in must resume: `solve --warm-start DIR` converges to the transfer of the uninterrupted solve,
from the point it had reached when that is a point of the constant-thrust path of a free
range and longitude.
"""

from dataclasses import dataclass
import io
import json
import pathlib
import re

import lowthrust_core as lc
from lowthrust_core import cli, constant_thrust, integrators, storage
from lowthrust_core import spec as spec_module
import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
CASE = str(ROOT / 'config/transfers/seed_ot_20rev.yaml')
DAYS = 6.5
OVERRIDES = ['spacecraft.thrust_n=4.0', 'revolutions=5', 'angular_range=free',
             f'time_of_flight_days={DAYS!r}']
"""Case C at 4 N over about 5 revolutions, the range free, the flight time fixed a little
above that of the 5-revolution transfer (6.37 days): a solve of about 12 s."""
NOT_REACHED = ('final_mass_kg', 'propellant_kg', 'energy_cost_m2_s3', 'max_acceleration_m_s2',
               'final_true_longitude_deg', 'revolutions')
"""Summary quantities a stopped solve of these requests has not reached (the range is free)."""


@dataclass(frozen=True)
class Request:
    """A fixed-time, free-range request of case C and the stages its solve goes through."""

    overrides: tuple
    days: float
    stages: tuple
    """The stages of its progress lines, one per run of lines (the route taken)."""
    searches: tuple = ()
    """The problem of each of its searches over revolutions, in order."""

    def args(self):
        """Return the overrides with the flight time (`lc.load`, `solve --set`)."""
        return list(self.overrides) + [f'time_of_flight_days={self.days!r}']


FREE_END = ('spacecraft.thrust_n=10.0', 'revolutions=2', 'angular_range=free',
            'final_longitude=free')
"""Case C at 10 N, the range and the final longitude free: the fastest transfer takes 2.29 days
over 1.77 revolutions."""
REQUESTS = {
    'fixed_longitude': Request(tuple(OVERRIDES[:-1]), DAYS, (
        'power_limited', 'power_limited_to_fuel_optimal', 'end_conditions',
        'sharpen_switches')),
    'guide': Request(FREE_END, 3.2, (
        'power_limited', 'revolution_search', 'power_limited', 'power_limited_to_fuel_optimal',
        'time_at_range', 'revolution_search', 'sharpen_at_range', 'end_conditions',
        'sharpen_switches'), ('power_limited', 'fuel_optimal')),
    'path': Request(FREE_END, 2.6, (
        'power_limited', 'revolution_search', 'power_limited', 'power_limited_to_min_time',
        'revolution_search', 'flight_time', 'revolution_search', 'sharpen_at_range',
        'end_conditions', 'sharpen_switches'), ('power_limited', 'min_time', 'fuel_optimal')),
}
"""At 3.2 days the power-limited optimum's rms acceleration is 0.73 T/m0 (guided: the
power-limited search, the blend over its range, the end conditions at its range, the search
from there, the sharpening at the range found, the range freed, the sharpening on; a solve of
8 s at a load of 3 on 2 cores); at 2.6 days 0.91 T/m0, above GUIDE_RATIO (the path: the
power-limited search, the minimum-time transfer and its search, the flight time from 2.29
days, the search at 2.6 days, then as the guide from its search; 35 s)."""


@dataclass(frozen=True)
class Line:
    """One progress call: the stage, step and tau, the elapsed time net of compilations."""

    stage: str
    step: int
    tau: float
    elapsed_s: float
    days: float = None
    """The flight time reached in a continuation of the flight time (progress detail)."""


class Recorder:
    """
    Progress hook (six arguments) recording Lines; a cancel hook.

    The stop comes after `cancel_after` lines, or after the first line of the stage
    `cancel_in` (in its middle when it has more lines): a cancel (`cancel` returns True
    from then on) or, given a `clock` (conftest.Clock), the end of the time budget (the clock jumps
    past it in that progress call).
    """

    def __init__(self, cancel_after=None, cancel_in=None, clock=None):
        self.lines = []
        self.cancel_after = cancel_after
        self.cancel_in = cancel_in
        self.clock = clock
        self.compiled = sum(integrators.COMPILE_SECONDS.values())

    def __call__(self, tau, residual, step, stage, propagations, detail):
        compiling = sum(integrators.COMPILE_SECONDS.values()) - self.compiled
        self.lines.append(Line(stage, int(step), float(tau), detail['elapsed_s'] - compiling,
                               detail.get('time_of_flight_days')))
        if self.clock is not None and self.due():
            self.clock.run_out()

    def due(self):
        """Whether the stop is due: the line or the stage it comes after was recorded."""
        if self.cancel_in is not None:
            return any(line.stage == self.cancel_in for line in self.lines)
        return self.cancel_after is not None and len(self.lines) >= self.cancel_after

    def cancel(self):
        return self.clock is None and self.due()


def runs_of(lines):
    """Return [(stage, [indices of its lines])], one per run of a stage's lines."""
    runs = []
    for index, line in enumerate(lines):
        if not runs or runs[-1][0] != line.stage:
            runs.append((line.stage, []))
        runs[-1][1].append(index)
    return runs


def stage_middles(lines):
    """
    Return [(stage, index of the line in its middle)], one per run of a stage's lines.

    Then the last line of the first run: a cancel there stops the next stage before its first
    step (its start, the end of the first stage, is the point reached).
    """
    runs = runs_of(lines)
    return ([(stage, indices[(len(indices) - 1) // 2]) for stage, indices in runs]
            + [(runs[0][0], runs[0][1][-1])])


@pytest.fixture(scope='module', params=sorted(REQUESTS))
def reference(request):
    """Solve a request uninterrupted: the request, its summary, progress lines, middles."""
    name = request.param
    case = REQUESTS[name]
    recorder = Recorder()
    solution = lc.solve(lc.load(CASE, case.args()), progress=recorder)
    assert solution.converged, solution.message
    assert tuple(stage for stage, _ in runs_of(recorder.lines)) == case.stages, name
    ratio = solution.stats.get('guide_ratio')
    if name != 'fixed_longitude':  # the route follows from the guide's rms acceleration
        assert (ratio <= constant_thrust.GUIDE_RATIO) == (name == 'guide'), ratio
    summary = solution.summary()
    assert solution.certificate['max_element_error'] <= 1e-6
    if name == 'path':  # coast arcs opened on the way from the fastest transfer
        assert summary['final_mass_kg'] > summary['minimum_time']['final_mass_kg'] + 1.0
        assert summary['thrust_arc_count'] >= 2
    return case, summary, recorder.lines, stage_middles(recorder.lines)


RESUMED = {'flight_time': ('flight_time',), 'revolution_search': ('flight_time',),
           'end_conditions': ('end_conditions',), 'sharpen_switches': ('sharpen_switches',),
           'time_at_range': ('time_at_range',), 'sharpen_at_range': ('sharpen_at_range',)}
"""Stage stopped in -> the first stage of a resume from that point: the path in the flight
time goes on from the point's time (also after a stop in the search at its end), the end
conditions and the sharpening (at the guide's range too) redo the correction that was running
(`constant_thrust.ConstantThrust._resume`)."""


def check_report(solution, lines, status, case, searches=None):
    """
    Check the report of a stopped solve: its last progress line, the request's quantities.

    The search over revolutions it reports (the last one that ran) is labelled in the table
    with its problem when that is not the one requested (a guide, the fastest transfer).

    :param searches: the problem of each search over revolutions of this solve, in order
        (default: `case.searches`; a resume runs only the last ones).
    """
    days = case.days
    assert not solution.converged
    assert solution.status == status, solution.message
    last = lines[-1]
    summary = solution.summary()
    assert summary['reached'] == {'stage': last.stage, 'step': last.step, 'tau': last.tau}
    assert summary['tau'] == last.tau
    assert solution.message.startswith(f'{last.stage} stage of fuel_optimal: ')
    assert f'at tau = {last.tau:.6g} (step {last.step})' in solution.message
    assert summary['time_of_flight_days'] == days and summary['time_of_flight_fixed'] is True
    if last.stage == 'flight_time':  # on the way from the fastest transfer's time
        assert last.days < days
    for key in NOT_REACHED:
        assert summary[key] is None, key
    assert 'thrust_arcs' not in summary and 'certificate' not in summary
    rows = {line.split('  ')[0]: line
            for line in cli.format_summary(storage.json_ready(summary)).splitlines()}
    assert rows['time of flight [days]'].endswith(f'  {days:.6f} (fixed)')
    assert rows['final mass [kg]'].endswith('  n/a') and rows['propellant [kg]'].endswith('  n/a')
    searched = sum(stage == 'revolution_search' for stage, _ in runs_of(lines))
    search = summary.get('revolution_search')
    if search is not None:  # a search stopped before its first line is the next one's
        assert search['problem'] == (case.searches if searches is None else searches)[
            max(searched - 1, 0)], search
        label = 'revolution search' + ('' if search['problem'] == 'fuel_optimal'
                                       else f' ({search["problem"]})')
        assert label in rows, rows
    else:
        assert searched == 0
    return summary


def resume(case, directory):
    """`solve --warm-start directory` of the same request: (exit status, JSON summary)."""
    stdout, stderr = io.StringIO(), io.StringIO()
    args = ['solve', CASE, '--json', '--warm-start', str(directory)]
    for override in case.args():
        args += ['--set', override]
    status = cli.main(args, stdout=stdout, stderr=stderr)
    return status, json.loads(stdout.getvalue())


def save_stop(solution, recorder, case, directory, stop, searches=None):
    """Check a stopped solve's report (status `stop`), its saved directory; return it."""
    summary = check_report(solution, recorder.lines, stop, case, searches)
    if stop == 'time_budget':
        assert 'solver.time_budget_s' in solution.message
    directory = storage.save(solution, directory)
    restart = json.loads((directory / storage.COSTATES_FILE).read_text())
    assert restart['restart_costates'] == [float(c) for c in solution.restart_costates()]
    assert np.any(np.abs(restart['costates']) > 1e-3)  # a point, not zeros
    assert json.loads((directory / storage.SUMMARY_FILE).read_text()) == \
        storage.json_ready(summary)
    assert restart['stopped_in'] == solution.stats['stopped_in']
    assert restart['smoothing'] == solution.trajectory.smoothing
    return directory


def starts_where_it_was(resumed, point, expected):
    """Check that a resume from a point of the constant-thrust path did not start over."""
    assert point is not None and point['stage'] in RESUMED, point
    assert resumed['stages'][0]['stage'] in RESUMED[point['stage']], (point, resumed['stages'])
    assert resumed['propagations'] < expected['propagations'], point


@pytest.mark.slow
@pytest.mark.parametrize('stop', ['cancelled', 'time_budget'])
def test_a_stop_in_the_middle_of_each_stage_reports_it_and_resumes(
        reference, stop, tmp_path, request):
    """
    Cancelled, or out of time, in the middle of each stage; the directory resumes to the answer.

    The time budget ends where the cancel comes: the solver's clock (time.perf_counter, a
    conftest.Clock) jumps past the budget in the progress call after which the cancel would come.

    Up to the first stage whose stop leaves a point of the constant-thrust path of a free
    range and longitude (costates.json's `stopped_in` and `smoothing`: RESUMED), each stage
    is stopped by a cancel after its middle recorded line. Stops whose directories give the
    same warm start resume by the same solve (its path does not depend on the clock), so it
    runs once; a warm start of none (a free range and longitude stopped before the first
    constant-thrust point: `storage.SavedSolution.warm_start`) starts over, the
    uninterrupted solve, which the reference is. From the first point on, each later stage
    is stopped in a resume of the stop before (after its first line there), so that the
    chain of resumes goes through the rest of the solve once: every resume from a point
    starts in the stage of that point (RESUMED) and propagates less than the uninterrupted
    solve, and the last converges to its transfer.
    """
    case, expected, lines, middles = reference
    spec = lc.load(CASE, case.args())
    clock = request.getfixturevalue('budget_clock') if stop == 'time_budget' else None
    resumed = {None: (cli.EXIT_CONVERGED, expected)}
    route = [stage for stage, _ in runs_of(lines)]
    first = (next(i for i, stage in enumerate(route)  # the searches before it: no point
                  if stage in RESUMED and stage != 'revolution_search')
             if spec.final_longitude == 'free' else len(route))
    point = chained = None
    for stage, index in middles[:first + 1] + middles[-1:]:
        recorder = Recorder(cancel_after=index + 1, clock=clock)
        solution = lc.solve(spec, progress=recorder, cancel=recorder.cancel)
        # Deterministic: the stopped solve walked the recorded path up to the stop.
        assert [(line.stage, line.step, line.tau) for line in recorder.lines] == [
            (line.stage, line.step, line.tau) for line in lines[:index + 1]], stage
        if index + 1 < len(lines) and lines[index + 1].stage != stage:  # a stage's last line
            assert solution.message.endswith(
                f', before the first step of the {lines[index + 1].stage} stage')
        directory = save_stop(solution, recorder, case, tmp_path / f'stop{index}', stop)
        restart = json.loads((directory / storage.COSTATES_FILE).read_text())
        saved = storage.load(directory)
        warm, point = saved.warm_start(spec), saved.resume(spec)
        if first < len(route) and index == middles[first][1]:
            chained = directory
            continue  # resumed by the chain below
        if point is not None:  # a directory written before the two fields: a neighbour
            older = dict(restart)
            del older['smoothing'], older['stopped_in']
            (directory / storage.COSTATES_FILE).write_text(json.dumps(older))
            assert storage.load(directory).resume(spec) is None
            assert np.array_equal(storage.load(directory).warm_start(spec), warm)
            (directory / storage.COSTATES_FILE).write_text(json.dumps(restart))
        key = None if warm is None else (tuple(float(value) for value in warm),
                                         None if point is None else tuple(point.items()))
        if key not in resumed:
            resumed[key] = resume(case, directory)
        check_resumed(resumed[key], expected, case, stage)
    if chained is None:
        return
    searches = case.searches[len(case.searches) - route[first:].count('revolution_search'):]
    for stage in route[first + 1:]:
        saved = storage.load(chained)
        point = saved.resume(spec)
        recorder = Recorder(cancel_in=stage, clock=clock)
        solution = lc.solve(spec, progress=recorder, cancel=recorder.cancel,
                            initial_costates=saved.warm_start(spec), resume=point)
        assert recorder.lines[-1].stage == stage, [line.stage for line in recorder.lines]
        starts_where_it_was(solution.summary(), point, expected)
        chained = save_stop(solution, recorder, case, tmp_path / f'resumed-{stage}', stop,
                            searches)
    status, again = resume(case, chained)
    starts_where_it_was(again, storage.load(chained).resume(spec), expected)
    check_resumed((status, again), expected, case, route[-1])


def check_resumed(resumed, expected, case, stage):
    """Check a resume's (exit status, summary): the transfer of the uninterrupted solve."""
    status, again = resumed
    assert status == cli.EXIT_CONVERGED, (stage, again['message'])
    assert again['time_of_flight_days'] == pytest.approx(case.days, rel=1e-10)
    assert again['final_mass_kg'] == pytest.approx(expected['final_mass_kg'], abs=1e-4), stage
    assert again['revolutions'] == pytest.approx(expected['revolutions'], abs=1e-6), stage


@pytest.mark.slow
def test_a_time_budget_ending_in_the_middle_of_the_solve_reports_where_it_stopped(reference):
    """
    A time budget ending in the middle stage of the route reports its own last progress line.

    A budget stops the solve through the same interrupt as a cancel (`integrators.Interrupt`),
    both checked in every stage above with a clock that jumps; here the real clock, with the
    budget at which the recorded solve was at the middle line of its middle stage (halved
    while the solve still finishes in it: the machine's load moves where it stops).
    """
    case, _, lines, middles = reference
    lowest = spec_module.SOLVER_LIMITS['time_budget_s'][0]
    budget = max(lines[middles[len(middles) // 2][1]].elapsed_s, lowest)
    while True:  # a machine less loaded than at the recording may finish in time
        recorder = Recorder()
        spec = lc.load(CASE, case.args() + [f'solver.time_budget_s={budget!r}'])
        solution = lc.solve(spec, progress=recorder)
        if not solution.converged or budget == lowest:
            break
        budget = max(budget * 0.5, lowest)
    assert not solution.converged, 'the whole solve fits in the lowest budget'
    assert solution.status == 'time_budget', solution.message
    assert 'solver.time_budget_s' in solution.message
    assert solution.stats['wall_time_s'] < budget + 5.0
    if not recorder.lines:  # stopped before the first step of the solve
        assert 'before the first step' in solution.message
    else:
        check_report(solution, recorder.lines, 'time_budget', case)


@pytest.mark.parametrize('overrides, limits', [
    (['angular_range=free'], ['over the guessed 5 revolutions', 'another revolutions guess',
                              f'time_of_flight_days (fixed at {DAYS:g} days)']),
    pytest.param(['angular_range=fixed'],
                 ['in 5 revolutions', 'or the revolutions or time_of_flight_days'],
                 marks=pytest.mark.slow),
])
def test_an_infeasible_request_names_its_own_limits(overrides, limits):
    """A thrust too low for the screen: the message, the summary and table of this request."""
    spec = lc.load(CASE, OVERRIDES + ['spacecraft.thrust_n=0.01'] + overrides)
    solution = lc.solve(spec)
    assert solution.status == 'infeasible', solution.message
    for limit in limits:
        assert limit in solution.message
    summary = solution.summary()
    assert summary['time_of_flight_days'] == DAYS and summary['time_of_flight_fixed'] is True
    assert summary['revolutions'] == (5.0 if spec.angular_range == 'fixed' else None)
    for key in NOT_REACHED[:-1]:
        assert summary[key] is None, key
    rows = {line.split('  ')[0]: line
            for line in cli.format_summary(storage.json_ready(summary)).splitlines()}
    assert rows['time of flight [days]'].endswith(f'  {DAYS:.6f} (fixed)')
    assert rows['final mass [kg]'].endswith('  n/a') and rows['propellant [kg]'].endswith('  n/a')


@pytest.mark.slow
def test_a_request_below_the_fastest_transfer_is_refused_with_its_time():
    """
    Below the minimum time: infeasible, with the fastest transfer's time and the remedy.

    The path's request at 2 days, below the 2.29 days of its fastest transfer: the message
    gives that time (the stats' `minimum_time`) and names the flight time as the limit; the
    summary gives the requested time, fixed, and no quantity of the fastest transfer.
    """
    days = 2.0
    solution = lc.solve(lc.load(CASE, list(REQUESTS['path'].overrides)
                                + [f'time_of_flight_days={days!r}']))
    assert solution.status == 'infeasible', solution.message
    match = re.search(r'the fastest transfer takes ([0-9.]+) days', solution.message)
    assert match, solution.message
    fastest = solution.stats['minimum_time']
    assert float(match.group(1)) == pytest.approx(fastest['time_of_flight_days'], abs=0.005)
    assert fastest['time_of_flight_days'] > days
    assert f'time_of_flight_days: {days:g} days is infeasible' in solution.message
    assert 'raise time_of_flight_days' in solution.message
    summary = solution.summary()
    assert summary['time_of_flight_days'] == days and summary['time_of_flight_fixed'] is True
    for key in NOT_REACHED:
        assert summary[key] is None, key
