"""
Crash safety: SIGKILL at random moments never leaves a mixed solution directory or sweep file.

`solve --save DIR` is killed 20 times while it runs (half at uniform moments of a whole run,
half just after its staging directory appears, that is while the files are written); after
each kill DIR is either the previous complete solution, absent with the previous one aside
(which `storage.load` puts back), or the new complete solution: never files of two
solutions. A sweep killed at random moments and resumed keeps whole rows and records; a
line cut short (as a crash during a write leaves it) is dropped on resume. The design is in
docs/files.md ("Crash safety").
"""

import csv
import json
import os
import pathlib
import random
import signal
import subprocess
import sys
import time

from lowthrust_core import atomic, storage, sweep_files
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
CASE = 'config/transfers/seed_om_20rev.yaml'
KILLS = 20
SEED = 20261215


def start_cli(*args):
    return subprocess.Popen([sys.executable, '-m', 'lowthrust_core', *args], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def kill(process):
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=60)


def contents(directory):
    return {path.name: path.read_bytes() for path in sorted(directory.iterdir())}


def is_one_complete_solution(directory, revolutions):
    """Tell whether every file of a directory belongs to one saved solve of `revolutions`."""
    saved = storage.load(directory)
    summary_costates = saved.summary['costates']
    return (saved.spec.revolutions == revolutions == saved.summary['revolutions']
            and summary_costates == saved.restart['costates']
            and abs(saved.profile.revolutions[-1] - revolutions) < 1e-12)


def wait_for_staging(parent, name, process, timeout_s=60.0):
    """Poll until a staging directory of `name` appears in `parent` (or the process ends)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and process.poll() is None:
        if any(entry.startswith(f'.{name}{atomic.STAGING_TAG}') for entry in os.listdir(parent)):
            return True
        time.sleep(0.0005)
    return False


@pytest.mark.slow
def test_sigkill_during_save_leaves_the_previous_solution_or_none(tmp_path):
    directory = tmp_path / 'om'
    started = time.perf_counter()
    done = subprocess.run([sys.executable, '-m', 'lowthrust_core', 'solve', CASE, '--set',
                           'revolutions=3', '--save', str(directory), '--json'], cwd=ROOT,
                          capture_output=True, timeout=120)
    run_s = time.perf_counter() - started
    assert done.returncode == 0, done.stderr
    previous = contents(directory)
    generator = random.Random(SEED)
    outcomes = {'previous': 0, 'restored': 0, 'new': 0}
    for number in range(KILLS):
        revolutions = 3.0 + 0.25 * (number % 2 + 1)  # the kill replaces 3 by 3.25 or 3.5
        process = start_cli('solve', CASE, '--set', f'revolutions={revolutions}', '--save',
                            str(directory), '--json')
        if number % 2 == 0:
            time.sleep(generator.uniform(0.3, 1.2) * run_s)
        else:
            wait_for_staging(tmp_path, directory.name, process)
            time.sleep(generator.uniform(0.0, 0.02))
        kill(process)
        if not directory.exists():
            assert storage.load(directory)  # puts the previous one back
            assert contents(directory) == previous
            outcomes['restored'] += 1
        elif contents(directory) == previous:
            outcomes['previous'] += 1
        else:
            assert is_one_complete_solution(directory, revolutions)
            outcomes['new'] += 1
            previous = contents(directory)
        assert all(entry == directory.name or entry.startswith(f'.{directory.name}.')
                   for entry in os.listdir(tmp_path))
    print(f'{KILLS} kills (a run takes {run_s:.2f} s): {outcomes}')
    assert sum(outcomes.values()) == KILLS


def read_sweep(csv_path, jsonl_path, columns):
    """Rows of a sweep CSV (each with every column) and the records of its JSON lines."""
    rows = []
    if csv_path.exists():
        with open(csv_path, newline='', encoding='utf-8') as stream:
            reader = csv.reader(stream)
            assert tuple(next(reader)) == columns
            rows = [dict(zip(columns, row, strict=True)) for row in reader]
    records = []
    if jsonl_path.exists():
        records = [json.loads(line) for line in jsonl_path.read_text('utf-8').splitlines()]
    return rows, records


@pytest.mark.slow
def test_sigkill_during_a_sweep_and_its_resumes_keeps_whole_rows(tmp_path):
    grid = [3.0, 3.25, 3.5, 3.75]
    args = ['sweep', CASE, '--revolutions', ','.join(map(str, grid)), '--out', str(tmp_path),
            '--quiet', '--no-plot']
    stem = 'seed-om-20rev_sweep_revolutions'
    csv_path, jsonl_path = tmp_path / f'{stem}.csv', tmp_path / f'{stem}.jsonl'
    columns = sweep_files.csv_columns('revolutions')
    generator = random.Random(SEED)
    for _ in range(5):
        process = start_cli(*args)
        time.sleep(generator.uniform(0.5, 4.0))
        kill(process)
        rows, records = read_sweep(csv_path, jsonl_path, columns)
        hashes = {record['spec_hash'] for record in records}
        assert all(row['spec_hash'] in hashes for row in rows)  # the record is written first
    done = subprocess.run([sys.executable, '-m', 'lowthrust_core', *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    rows, records = read_sweep(csv_path, jsonl_path, columns)
    assert [float(row['revolutions']) for row in rows] == grid
    assert all(row['converged'] == 'True' for row in rows)
    assert sorted(record['revolutions'] for record in records) == grid


def test_a_line_cut_short_is_dropped_on_resume(tmp_path):
    files = sweep_files.SweepFiles(tmp_path, 'cut', 'revolutions')
    row = dict.fromkeys(files.columns, '')
    row.update({'revolutions': 3.0, 'converged': True, 'status': 'converged',
                'spec_hash': 'a', 'family_hash': 'f'})
    files.append(row, {'spec_hash': 'a', 'costates': [1.0]})
    whole_csv, whole_jsonl = files.csv_path.read_bytes(), files.costates_path.read_bytes()
    with open(files.costates_path, 'a', encoding='utf-8') as stream:
        stream.write('{"spec_hash": "b", "cost')
    with open(files.csv_path, 'a', encoding='utf-8') as stream:
        stream.write('3.25,True,')
    rows, records = files.read()
    assert [r['spec_hash'] for r in rows] == ['a'] and list(records) == ['a']
    assert files.csv_path.read_bytes() == whole_csv
    assert files.costates_path.read_bytes() == whole_jsonl
    files.append(dict(row, revolutions=3.25, spec_hash='b'), {'spec_hash': 'b'})
    rows, records = files.read()
    assert [r['spec_hash'] for r in rows] == ['a', 'b'] and list(records) == ['a', 'b']
