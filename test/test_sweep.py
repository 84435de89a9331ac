"""Trade studies: natural-parameter continuation of a family, failures, resume, executors."""

import concurrent.futures
import concurrent.futures.process
import csv
import dataclasses
import multiprocessing
import pathlib
import subprocess
import sys

import lowthrust_core as lc
from lowthrust_core import certificate, cli, plots, sweep, sweep_files
import matplotlib.image
import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SEED_20 = ROOT / 'config/transfers/seed_om_20rev.yaml'
VALUES = [3.0, 3.5, 4.0]


@pytest.fixture(scope='module')
def base():
    return lc.load(SEED_20)


def read_csv(path):
    with open(path, newline='', encoding='utf-8') as stream:
        return list(csv.DictReader(stream))


def test_parse_range_includes_stop_on_the_grid():
    values = sweep.parse_range('66:76:0.1')
    assert len(values) == 101
    assert values[0] == 66.0 and values[-1] == 76.0
    assert values[3] == 66.3 and values[57] == 71.7
    assert sweep.parse_range('4:3:-0.5') == [4.0, 3.5, 3.0]
    assert sweep.parse_range('0.29,0.3') == [0.29, 0.3]
    assert sweep.parse_range('1:2:0.3') == [1.0, 1.3, 1.6, 1.9]


@pytest.mark.parametrize('text', ['1:2', '1:2:0', '2:1:0.5', 'a:b:c', '1,1', ''])
def test_parse_range_rejects(text):
    with pytest.raises(sweep.SweepError):
        sweep.parse_range(text)


def test_split_chains_is_contiguous_and_balanced():
    items = list(range(11))
    chains = sweep.split_chains(items, 3)
    assert [len(c) for c in chains] == [4, 4, 3]
    assert sum(chains, []) == items
    assert sweep.split_chains(items[:1], 4) == [[0]]


def test_three_member_sweep_converges_with_warm_starts(base, tmp_path):
    calls = []
    result = sweep.run_sweep(base, 'revolutions', VALUES, out_dir=tmp_path,
                             progress=lambda row, done, total: calls.append((row, done, total)))
    assert result.converged
    assert calls[0] == (None, 0, 3)
    assert [(row['revolutions'], done, total) for row, done, total in calls[1:]] == [
        (3.0, 1, 3), (3.5, 2, 3), (4.0, 3, 3)]
    assert [row['revolutions'] for row in result.rows] == VALUES
    cold = [lc.solve(lc.load(SEED_20, [f'revolutions={v}'])) for v in VALUES]
    for row, solution in zip(result.rows, cold):
        assert row['converged'] and row['status'] == 'converged'
        np.testing.assert_allclose(row['final_mass_kg'], solution.summary()['final_mass_kg'],
                                   rtol=0.0, atol=1e-6)
    first, *warm = result.rows
    assert not first['warm_started']
    assert first['propagations'] == cold[0].stats['propagations']
    for row, previous, solution in zip(warm, VALUES, cold[1:]):
        assert row['warm_started'] and row['warm_from'] == previous
        assert row['propagations'] < solution.stats['propagations'], (
            row['propagations'], solution.stats['propagations'])
    rows = read_csv(result.csv_path)
    assert [float(r['revolutions']) for r in rows] == VALUES
    assert tuple(rows[0]) == sweep_files.csv_columns('revolutions')
    assert result.costates_path.exists()
    assert [r['certified'] for r in rows] == ['False'] * 3  # power-limited: no certificate
    png = plots.plot_sweep(result.csv_path, family_digest=result.family_hash)
    assert png == result.csv_path.with_suffix('.png')
    # Agg Figure of 9 x 6.5 inches at plots.DPI: the PNG's size in pixels says so.
    assert matplotlib.image.imread(png).shape[:2] == (round(6.5 * plots.DPI),
                                                      round(9 * plots.DPI))


@pytest.mark.parametrize('mode', ['not_converged', 'raises'])
def test_failed_member_leaves_the_others_and_the_csv(base, tmp_path, monkeypatch, mode):
    real_solve = lc.solver.solve
    calls = []

    def solve(spec, **kwargs):
        calls.append(spec.revolutions)
        if spec.revolutions != 3.5:
            return real_solve(spec, **kwargs)
        if mode == 'raises':
            raise RuntimeError('injected failure')
        return dataclasses.replace(real_solve(spec, **kwargs), converged=False,
                                   status='stalled', message='injected stall')

    monkeypatch.setattr(sweep.solver, 'solve', solve)
    result = sweep.run_sweep(base, 'revolutions', VALUES, out_dir=tmp_path, max_halvings=2)
    assert not result.converged
    good, bad, after = result.rows
    assert good['converged'] and after['converged']
    assert not bad['converged'] and bad['status'] == 'failed'
    assert bad['final_mass_kg'] is None
    assert ('injected failure' if mode == 'raises' else 'injected stall') in bad['message']
    assert 'warm at 3.5' in bad['message']
    assert 'cold at 3.5' in bad['message']
    # Halving reached 3.25 and 3.375 before giving up; the next member starts from there.
    assert bad['intermediate_members'] == 2
    assert calls.count(3.5) == 4  # warm, after 3.25, after 3.375, cold
    assert after['warm_started'] and after['warm_from'] == 3.375
    rows = read_csv(result.csv_path)
    assert [r['converged'] for r in rows] == ['True', 'False', 'True']
    assert [len(r) for r in rows] == [len(sweep_files.csv_columns('revolutions'))] * 3
    assert plots.plot_sweep(result.csv_path).stat().st_size > 0  # the failed one as a line
    other = tmp_path / 'other.csv'
    other.write_text('revolutions,final_mass_kg\n3.0,900.0\n')
    with pytest.raises(sweep.SweepError, match='not a sweep CSV'):
        plots.plot_sweep(other)


def test_certify_asks_the_solver_for_the_final_and_the_requested_members(base, tmp_path,
                                                                         monkeypatch):
    """The sweep passes certify=False for the others; certified rows carry the errors."""
    real_solve = lc.solver.solve
    asked = {}

    def solve(spec, certify=True, **kwargs):
        # solver.solve's certify seam: a certificate only when asked for.
        asked.setdefault(spec.revolutions, []).append(certify)
        solution = real_solve(spec, **kwargs)
        solution.certificate = (certificate.certify_solution(solution).as_dict() if certify
                                else None)
        return solution

    monkeypatch.setattr(sweep.solver, 'solve', solve)
    values = [3.0, 3.5, 4.0, 4.5]
    result = sweep.run_sweep(base, 'revolutions', values, out_dir=tmp_path, certify=[3.5])
    assert result.converged
    assert asked == {3.0: [False], 3.5: [True], 4.0: [False], 4.5: [True]}
    assert [row['certified'] for row in result.rows] == [False, True, False, True]
    for row in result.rows:
        if row['certified']:
            assert row['certificate_element_error'] <= 1e-6
            assert abs(row['certificate_longitude_error_rad']) <= 1e-6
        else:
            assert row['certificate_element_error'] is None
    with pytest.raises(sweep.SweepError, match='certify: 3.7 not among the members'):
        sweep.run_sweep(base, 'revolutions', values, out_dir=tmp_path, certify=[3.7])


@pytest.mark.slow
def test_constant_thrust_members_record_their_certificates(tmp_path):
    """Fuel-optimal members: the solver's certificate of each one lands in its row."""
    spec = lc.load(ROOT / 'config/transfers/seed_ot_20rev.yaml', ['spacecraft.thrust_n=4.0'])
    result = sweep.run_sweep(spec, 'revolutions', [5.0, 5.5], out_dir=tmp_path)
    assert result.converged, [row['message'] for row in result.failed]
    assert result.rows[1]['warm_started']
    for row in result.rows:
        assert row['certified'] and row['thrust_arcs'] > 1
        assert row['certificate_element_error'] <= certificate.PASS_TOLERANCE
        assert abs(row['certificate_longitude_error_rad']) <= 1e-6


def test_invalid_member_is_recorded_and_the_chain_goes_on(base, tmp_path):
    result = sweep.run_sweep(base, 'thrust_n', [0.29, -1.0, 0.35], out_dir=tmp_path)
    assert [row['status'] for row in result.rows] == ['converged', 'invalid', 'converged']
    assert 'spacecraft.thrust_n' in result.rows[1]['message']
    assert result.rows[2]['warm_from'] == 0.29
    assert result.rows[2]['final_mass_kg'] != result.rows[0]['final_mass_kg']


def test_resume_skips_members_already_done(base, tmp_path, monkeypatch):
    first = sweep.run_sweep(base, 'revolutions', VALUES[:2], out_dir=tmp_path)
    assert first.converged and first.solved == 2
    solved = []
    real_solve = lc.solver.solve
    monkeypatch.setattr(sweep.solver, 'solve',
                        lambda spec, **kw: solved.append(spec.revolutions)
                        or real_solve(spec, **kw))
    again = sweep.run_sweep(base, 'revolutions', VALUES, out_dir=tmp_path)
    assert again.converged and again.solved == 1
    assert solved == [4.0]
    assert again.rows[2]['warm_started'] and again.rows[2]['warm_from'] == 3.5
    assert again.rows[:2] == first.rows
    assert len(read_csv(again.csv_path)) == 3
    # Another specification (a different tolerance) does not match: solved again.
    other = sweep.run_sweep(base.with_solver(residual_tolerance=1e-9), 'revolutions',
                            VALUES[:1], out_dir=tmp_path)
    assert other.solved == 1
    assert len(read_csv(other.csv_path)) == 4


@pytest.mark.parametrize('kind', ['threads', pytest.param('processes', marks=pytest.mark.slow)])
def test_any_executor_gives_the_same_family(base, tmp_path, kind):
    values = [3.0, 3.5, 4.0, 4.5]
    if kind == 'threads':
        executor = concurrent.futures.ThreadPoolExecutor(max_workers=2)
    else:
        executor = concurrent.futures.ProcessPoolExecutor(
            max_workers=2, mp_context=multiprocessing.get_context('spawn'))
    with executor:
        result = sweep.run_sweep(base, 'revolutions', values, out_dir=tmp_path / kind,
                                 executor=executor, chains=2)
    serial = sweep.run_sweep(base, 'revolutions', values, out_dir=tmp_path / 'serial')
    assert result.converged and serial.converged
    assert [row['chain'] for row in result.rows] == [0, 0, 1, 1]
    assert [row['warm_started'] for row in result.rows] == [False, True, False, True]
    np.testing.assert_allclose([row['final_mass_kg'] for row in result.rows],
                               [row['final_mass_kg'] for row in serial.rows], rtol=0.0,
                               atol=1e-6)


class LosingExecutor(sweep.InlineExecutor):
    """Run tasks here, but lose the one of revolutions 3.5 as a crashed worker would."""

    def submit(self, fn, task):
        if task['value'] != 3.5:
            return super().submit(fn, task)
        future = concurrent.futures.Future()
        future.set_exception(concurrent.futures.process.BrokenProcessPool('worker died'))
        return future


def test_lost_task_is_not_recorded_and_a_rerun_solves_it(base, tmp_path):
    lost = sweep.run_sweep(base, 'revolutions', VALUES, out_dir=tmp_path,
                           executor=LosingExecutor())
    assert not lost.converged and 'worker died' in lost.error
    assert [row['revolutions'] for row in lost.rows] == [3.0]
    again = sweep.run_sweep(base, 'revolutions', VALUES, out_dir=tmp_path)
    assert again.converged and again.solved == 2


@pytest.mark.slow
def test_cli_sweep_writes_the_files_and_exits_0(tmp_path):
    done = subprocess.run([sys.executable, '-m', 'lowthrust_core', 'sweep', str(SEED_20),
                           '--revolutions', '3:4:0.5', '--out', str(tmp_path)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == cli.EXIT_CONVERGED, done.stderr
    assert '3 members: 3 converged, 0 failed' in done.stdout
    assert '3/3 members' in done.stderr
    stem = tmp_path / 'seed-om-20rev_sweep_revolutions'
    for suffix in ('.csv', '.jsonl', '.png'):
        assert stem.with_suffix(suffix).exists(), suffix
    assert len(read_csv(stem.with_suffix('.csv'))) == 3


@pytest.mark.parametrize('args', [['--revolutions', '3:4'], ['--thrust-n', '0.2,-1'],
                                  ['--revolutions', '3:4:1', '--set', 'problem=x'],
                                  ['--revolutions', '3:4:1', '--certify', '3.5'],
                                  ['--revolutions', '3:4:1', '--certify', 'first']])
def test_cli_sweep_rejects_bad_requests(tmp_path, args):
    out = cli.main(['sweep', str(SEED_20), *args, '--out', str(tmp_path)],
                   stdout=sys.stdout, stderr=sys.stderr)
    assert out == cli.EXIT_INVALID
    assert not list(tmp_path.iterdir())


@pytest.mark.slow
def test_certify_final_skips_the_certificates_of_the_others(tmp_path):
    spec = lc.load(ROOT / 'config/transfers/seed_ot_20rev.yaml', ['spacecraft.thrust_n=4.0'])
    result = sweep.run_sweep(spec, 'revolutions', [5.0, 5.5], out_dir=tmp_path, certify=[])
    assert result.converged, [row['message'] for row in result.failed]
    assert [row['certified'] for row in result.rows] == [False, True]
    assert result.rows[0]['certificate_element_error'] is None
    assert result.rows[1]['certificate_element_error'] <= certificate.PASS_TOLERANCE


def test_time_of_flight_sweep_peaks_at_the_free_time_optimum(tmp_path):
    """
    A time_of_flight_days sweep over a fixed range: the mass peaks at the free-time optimum.

    With K as the variable the free flight time is optimal by itself (Petukhov 2019): fixing
    it 1 % shorter or longer over the same range can only cost more.
    """
    spec = lc.load(ROOT / 'config/transfers/seed_om_20rev.yaml', ['revolutions=3'])
    base = lc.solve(spec).summary()['time_of_flight_days']
    days = [round(base * f, 6) for f in (0.99, 1.0, 1.01)]
    result = sweep.run_sweep(spec, 'time_of_flight_days', days, out_dir=tmp_path)
    assert result.converged, [row['message'] for row in result.failed]
    rows = sorted(result.rows, key=lambda row: row['time_of_flight_days'])
    assert [row['time_of_flight_days'] for row in rows] == days
    masses = [row['final_mass_kg'] for row in rows]  # 1/m_f = 1/m0 + J1/P
    assert masses[0] < masses[1] > masses[2]
    assert rows[1]['warm_started'] and rows[2]['warm_started']
