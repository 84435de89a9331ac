"""
The Python API as a user meets it (README.md, "Python API"): importable from any folder.

After the set-up, `.venv/bin/python` imports this checkout's lowthrust_core wherever it
runs (scripts/setup.sh puts the checkout that holds the venv on its sys.path, also when the
venv is a symlink shared by several checkouts). The README's script is extracted and run as
written from a temporary folder, with the transfer file the README says to copy there, and
its files are read back.
"""

import csv
import json
import os
import re
import shutil
import subprocess

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PYTHON = os.path.join(REPO, '.venv', 'bin', 'python')
"""The venv's interpreter as a user calls it (the path not resolved)."""


def readme_section():
    with open(os.path.join(REPO, 'README.md'), encoding='utf-8') as stream:
        text = stream.read()
    start = text.index('## Python API\n')
    return text[start:text.index('\n## ', start)]


def user_env():
    """Return the environment of a user's shell: nothing of a sourced ROS workspace."""
    return {key: value for key, value in os.environ.items()
            if key not in ('PYTHONPATH', 'AMENT_PREFIX_PATH', 'PYTHONSAFEPATH')}


def run(arguments, folder, timeout=600):
    assert os.path.exists(PYTHON), f'{PYTHON} is missing: run scripts/setup.sh'
    return subprocess.run([PYTHON, *arguments], cwd=folder, env=user_env(),
                          capture_output=True, text=True, timeout=timeout)


def test_lowthrust_core_is_this_checkouts_from_any_folder(tmp_path):
    (tmp_path / 'lowthrust_core').mkdir()  # A folder of that name here is not taken for it.
    done = run(['-c', 'import lowthrust_core; print(lowthrust_core.__file__)'], tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == os.path.join(REPO, 'lowthrust_core', '__init__.py')


@pytest.mark.slow
def test_readme_script_runs_from_a_temporary_folder(tmp_path):
    section = readme_section()
    source, target = re.search(r'`cp <checkout>/(\S+) (\S+)`', section).groups()
    shutil.copy(os.path.join(REPO, source), tmp_path / target)
    script = re.search(r'```python\n(.*?)```', section, re.S).group(1)
    (tmp_path / 'solve_case_a.py').write_text(script, encoding='utf-8')
    done = run(['solve_case_a.py'], tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    print(done.stdout)

    saved = tmp_path / re.search(r"storage\.save\(solution, '([^']+)'\)", script).group(1)
    with open(saved / 'summary.json', encoding='utf-8') as stream:
        summary = json.load(stream)
    # Case A as the README's Quick start states it: 725.57 kg after 26.58 days.
    assert summary['converged'] is True and summary['status'] == 'converged'
    assert round(summary['final_mass_kg'], 2) == 725.57
    assert round(summary['time_of_flight_days'], 2) == 26.58
    lines = done.stdout.splitlines()
    assert lines[-2] == (f"converged {summary['final_mass_kg']!r} kg "
                         f"{summary['time_of_flight_days']!r} days")
    samples = int(lines[-1].split()[0])
    assert samples == 20 * 360 + 1  # 20 revolutions at 1 degree of K.
    assert lines[0].startswith('power_limited ') and lines[-3] == 'power_limited 1.0'
    with open(saved / 'profile.csv', encoding='utf-8') as stream:
        rows = list(csv.DictReader(row for row in stream if not row.startswith('#')))
    assert rows and abs(float(rows[-1]['time_s']) / 86400.0
                        - summary['time_of_flight_days']) < 1e-9
