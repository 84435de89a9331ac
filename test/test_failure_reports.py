"""
Failure reports of a fixed-time, free-range fuel-optimal solve stopped in each of its stages.

One solve records its progress lines (stage, step, tau, and the elapsed time net of the
compilations it waited for). Then, for each stage, one solve is cancelled after the progress
call in the middle of that stage (the path of a solve does not depend on the clock, so it
stops after that very line) and one is given the time budget at which the recorded solve was
there (the machine's load moves where it stops). Each stop must report the stage and tau of
its own last progress line, no quantity of another problem (the requested flight time marked
fixed; null for what was not reached), and the directory it is saved in must resume:
`solve --warm-start DIR` converges to the transfer of the uninterrupted solve.
"""

from dataclasses import dataclass
import io
import json
import pathlib

import lowthrust_core as lc
from lowthrust_core import cli, integrators, storage
from lowthrust_core import spec as spec_module
import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
CASE = str(ROOT / 'config/transfers/seed_ot_20rev.yaml')
DAYS = 6.5
OVERRIDES = ['spacecraft.thrust_n=4.0', 'revolutions=5', 'angular_range=free',
             f'time_of_flight_days={DAYS!r}']
"""Case C at 4 N over about 5 revolutions, the range free, the flight time fixed a little
above that of the 5-revolution transfer (6.37 days): a solve of about 30 s."""
NOT_REACHED = ('final_mass_kg', 'propellant_kg', 'energy_cost_m2_s3', 'max_acceleration_m_s2',
               'final_true_longitude_deg', 'revolutions')
"""Summary quantities a stopped solve of this request has not reached (its range is free)."""


@dataclass(frozen=True)
class Line:
    """One progress call: the stage, step and tau, the elapsed time net of compilations."""

    stage: str
    step: int
    tau: float
    elapsed_s: float


class Recorder:
    """Progress hook (six arguments) recording Lines; a cancel hook after `cancel_after`."""

    def __init__(self, cancel_after=None):
        self.lines = []
        self.cancel_after = cancel_after
        self.compiled = sum(integrators.COMPILE_SECONDS.values())

    def __call__(self, tau, residual, step, stage, propagations, detail):
        compiling = sum(integrators.COMPILE_SECONDS.values()) - self.compiled
        self.lines.append(Line(stage, int(step), float(tau), detail['elapsed_s'] - compiling))

    def cancel(self):
        return self.cancel_after is not None and len(self.lines) >= self.cancel_after


def stage_middles(lines):
    """
    Return [(stage, index of the line in its middle)], one per run of a stage's lines.

    Then the last line of the first run: a cancel there stops the next stage before its first
    step (its start, the end of the first stage, is the point reached).
    """
    runs = []
    for index, line in enumerate(lines):
        if not runs or runs[-1][0] != line.stage:
            runs.append((line.stage, []))
        runs[-1][1].append(index)
    return ([(stage, indices[(len(indices) - 1) // 2]) for stage, indices in runs]
            + [(runs[0][0], runs[0][1][-1])])


@pytest.fixture(scope='module')
def reference():
    """Solve uninterrupted: its summary, its progress lines, the middle of each stage."""
    recorder = Recorder()
    solution = lc.solve(lc.load(CASE, OVERRIDES), progress=recorder)
    assert solution.converged, solution.message
    middles = stage_middles(recorder.lines)
    assert len(middles) >= 4, middles  # power-limited, blend, ...: more than one stage
    return solution.summary(), recorder.lines, middles


def check_report(solution, lines, status):
    """Check the report of a stopped solve: its last progress line, the request's quantities."""
    assert not solution.converged
    assert solution.status == status, solution.message
    last = lines[-1]
    summary = solution.summary()
    assert summary['reached'] == {'stage': last.stage, 'step': last.step, 'tau': last.tau}
    assert summary['tau'] == last.tau
    assert solution.message.startswith(f'{last.stage} stage of fuel_optimal: ')
    assert f'at tau = {last.tau:.6g} (step {last.step})' in solution.message
    assert summary['time_of_flight_days'] == DAYS and summary['time_of_flight_fixed'] is True
    for key in NOT_REACHED:
        assert summary[key] is None, key
    assert 'thrust_arcs' not in summary and 'certificate' not in summary
    return summary


def resume(directory):
    """`solve --warm-start directory` of the same request: (exit status, JSON summary)."""
    stdout, stderr = io.StringIO(), io.StringIO()
    args = ['solve', CASE, '--json', '--warm-start', str(directory)]
    for override in OVERRIDES:
        args += ['--set', override]
    status = cli.main(args, stdout=stdout, stderr=stderr)
    return status, json.loads(stdout.getvalue())


@pytest.mark.slow
def test_a_cancel_in_the_middle_of_each_stage_reports_it_and_resumes(reference, tmp_path):
    expected, lines, middles = reference
    for stage, index in middles:
        recorder = Recorder(cancel_after=index + 1)
        spec = lc.load(CASE, OVERRIDES)
        solution = lc.solve(spec, progress=recorder, cancel=recorder.cancel)
        # Deterministic: the stopped solve walked the recorded path up to the cancel.
        assert [(line.stage, line.step, line.tau) for line in recorder.lines] == [
            (line.stage, line.step, line.tau) for line in lines[:index + 1]], stage
        summary = check_report(solution, recorder.lines, 'cancelled')
        if index + 1 < len(lines) and lines[index + 1].stage != stage:  # a stage's last line
            assert solution.message.endswith(
                f', before the first step of the {lines[index + 1].stage} stage')
        directory = storage.save(solution, tmp_path / f'stop{index}')
        restart = json.loads((directory / storage.COSTATES_FILE).read_text())
        assert restart['restart_costates'] == [float(c) for c in solution.restart_costates()]
        assert np.any(np.abs(restart['costates']) > 1e-3), stage  # a point, not zeros
        assert json.loads((directory / storage.SUMMARY_FILE).read_text()) == \
            storage.json_ready(summary)
        status, again = resume(directory)
        assert status == cli.EXIT_CONVERGED, (stage, again['message'])
        assert again['time_of_flight_days'] == pytest.approx(DAYS, rel=1e-10)
        assert again['final_mass_kg'] == pytest.approx(expected['final_mass_kg'], abs=1e-4), \
            stage
        assert again['revolutions'] == pytest.approx(expected['revolutions'], abs=1e-6), stage


@pytest.mark.slow
def test_a_time_budget_ending_in_each_stage_reports_where_it_stopped(reference):
    _, lines, middles = reference
    lowest = spec_module.SOLVER_LIMITS['time_budget_s'][0]
    stopped = 0
    for stage, index in middles[:-1]:
        budget = max(lines[index].elapsed_s, lowest)  # when the recorded solve made that step
        while True:  # a machine less loaded than at the recording may finish in time
            recorder = Recorder()
            spec = lc.load(CASE, OVERRIDES + [f'solver.time_budget_s={budget!r}'])
            solution = lc.solve(spec, progress=recorder)
            if solution.converged and budget == lowest:
                break  # the whole solve fits in the lowest budget: nothing to stop
            if not solution.converged:
                stopped += 1
                break
            budget = max(budget * 0.5, lowest)
        if solution.converged:
            continue
        if not recorder.lines:  # stopped before the first step of the solve
            assert solution.status == 'time_budget'
            assert 'before the first step' in solution.message
            continue
        check_report(solution, recorder.lines, 'time_budget')
        assert 'solver.time_budget_s' in solution.message
        assert solution.stats['wall_time_s'] < budget + 5.0
    assert stopped, 'no stage was stopped by a time budget'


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
