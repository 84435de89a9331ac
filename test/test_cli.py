"""The command line: lowthrust (python -m lowthrust_core) solve FILE.yaml [--set k=v] [--json]."""

import io
import json
import os
import pathlib
import shutil
import subprocess
import sys

from lowthrust_core import cli, storage
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SEED_20 = str(ROOT / 'config/transfers/seed_om_20rev.yaml')
REQUIRED_KEYS = ('name', 'problem', 'converged', 'max_residual', 'revolutions',
                 'time_of_flight_days', 'energy_cost_m2_s3', 'max_acceleration_m_s2',
                 'final_mass_kg', 'propellant_kg', 'wall_time_s')


def run_cli(*args):
    return subprocess.run([sys.executable, '-m', 'lowthrust_core', *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.slow
def test_solve_json_prints_one_object_and_exits_0():
    done = run_cli('solve', SEED_20, '--json')
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)  # the whole of stdout is one JSON object
    assert isinstance(summary, dict)
    assert done.stdout.strip().count('\n') == 0
    for key in REQUIRED_KEYS:
        assert key in summary, key
    assert summary['name'] == 'seed-om-20rev'
    assert summary['problem'] == 'power_limited'
    assert summary['converged'] is True
    assert summary['max_residual'] <= 1e-9
    assert summary['revolutions'] == 20
    assert summary['time_of_flight_days'] > 0.0
    assert summary['energy_cost_m2_s3'] > 0.0
    assert 0.0 < summary['final_mass_kg'] < 1000.0
    assert abs(summary['final_mass_kg'] + summary['propellant_kg'] - 1000.0) < 1e-9


def run_in_process(*args):
    stdout, stderr = io.StringIO(), io.StringIO()
    status = cli.main(list(args), stdout=stdout, stderr=stderr)
    return status, stdout.getvalue(), stderr.getvalue()


@pytest.mark.parametrize('override, field', [
    ('revolutions=-2', 'revolutions'),
    ('initial_orbit.apogee_altitude_km=100', 'initial_orbit.apogee_altitude_km'),
    ('spacecraft.thrust_n=0', 'spacecraft.thrust_n'),
    ('target_orbit.inclination_deg=.nan', 'target_orbit.inclination_deg'),
    ('solver.no_such_setting=1', 'solver.no_such_setting'),
    ('final_longitude=nowhere', 'final_longitude'),
    ('time_of_flight_days=0', 'time_of_flight_days'),
])
def test_bad_set_exits_non_zero_naming_the_field(override, field):
    status, out, err = run_in_process('solve', SEED_20, '--json', '--set', override)
    assert status == cli.EXIT_INVALID
    assert out == ''
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert field in lines[0]


@pytest.mark.parametrize('override, field', [
    ('central_body.j2=-1', 'central_body.j2'),
    ('central_body.j2=.inf', 'central_body.j2'),
    ('central_body.j2_radius_km=0', 'central_body.j2_radius_km'),
])
@pytest.mark.slow  # a new process each
def test_bad_j2_exits_non_zero_naming_the_field(override, field):
    done = run_cli('solve', SEED_20, '--json', '--set', override)
    assert done.returncode == cli.EXIT_INVALID
    assert done.stdout == ''
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1
    assert f'{field}:' in lines[0]


def test_a_free_end_without_an_optimum_exits_naming_time_of_flight_days():
    status, out, err = run_in_process('solve', SEED_20, '--json', '--set',
                                      'final_longitude=free', '--set', 'angular_range=free')
    assert status == cli.EXIT_INVALID and out == ''
    assert 'invalid specification: time_of_flight_days:' in err and 'no optimum' in err
    assert len(err.strip().splitlines()) == 1


def test_missing_file_exits_non_zero():
    status, _, err = run_in_process('solve', str(ROOT / 'config/transfers/no_such_case.yaml'))
    assert status == cli.EXIT_INVALID
    assert 'no_such_case.yaml' in err


def test_not_converged_exits_1_with_a_one_line_reason():
    status, out, err = run_in_process('solve', SEED_20, '--json',
                                      '--set', 'solver.time_budget_s=0.1')
    assert status == cli.EXIT_NOT_CONVERGED
    summary = json.loads(out)
    assert summary['converged'] is False
    assert summary['status'] == 'time_budget'
    lines = err.strip().splitlines()
    assert len(lines) == 1 and 'time_budget' in lines[0]


def test_human_output_with_progress_on_stderr():
    status, out, err = run_in_process('solve', SEED_20, '--set', 'revolutions=3')
    assert status == cli.EXIT_CONVERGED
    assert 'converged' in out and 'True' in out
    assert 'time of flight [days]' in out
    progress = err.strip().splitlines()
    assert progress and all('tau' in line and 'residual' in line and 'elapsed' in line
                            for line in progress)
    assert progress[-1].split('tau ')[1].startswith('1.000000')


def test_quiet_silences_progress():
    status, _, err = run_in_process('solve', SEED_20, '--quiet', '--set', 'revolutions=3')
    assert status == cli.EXIT_CONVERGED
    assert err == ''


def test_json_ready_replaces_non_finite_numbers():
    assert storage.json_ready({'a': float('inf'), 'b': [float('nan'), 1.0], 'c': 'x'}) == {
        'a': None, 'b': [None, 1.0], 'c': 'x'}


def test_usage_error_without_command():
    with pytest.raises(SystemExit) as raised:
        cli.build_parser().parse_args([])
    assert raised.value.code == 2


@pytest.mark.slow
def test_installed_command_runs_from_any_folder(tmp_path):
    """scripts/setup.sh installs .venv/bin/lowthrust; it solves from a folder outside."""
    command = ROOT / '.venv' / 'bin' / 'lowthrust'
    assert command.exists(), 'no .venv/bin/lowthrust: run scripts/setup.sh (make setup)'
    done = subprocess.run([str(command), 'solve', SEED_20, '--json'], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == cli.EXIT_CONVERGED, done.stderr
    summary = json.loads(done.stdout)
    assert summary['name'] == 'seed-om-20rev' and summary['converged'] is True
    assert summary['max_residual'] <= 1e-9
    usage = subprocess.run([str(command), '--help'], cwd=tmp_path, capture_output=True,
                           text=True, timeout=60)
    assert usage.returncode == 0 and usage.stdout.startswith('usage: lowthrust ')


def test_installed_command_runs_the_checkout_of_the_venv_it_is_called_through(tmp_path):
    """Two checkouts sharing one venv (one .venv a symlink): each command runs its own."""
    checkouts = [tmp_path / 'first', tmp_path / 'second']
    for checkout in checkouts:
        package = checkout / 'lowthrust_core'
        package.mkdir(parents=True)
        (package / '__init__.py').write_text('')
        (package / 'cli.py').write_text(
            'def main(prog):\n    print(prog, __file__)\n    return 0\n')
    bin_dir = checkouts[0] / '.venv' / 'bin'
    bin_dir.mkdir(parents=True)
    os.symlink(sys.executable, bin_dir / 'python')
    shutil.copy(ROOT / 'scripts' / 'lowthrust', bin_dir / 'lowthrust')
    os.symlink(checkouts[0] / '.venv', checkouts[1] / '.venv')
    elsewhere = tmp_path / 'elsewhere'
    shutil.copytree(checkouts[1] / 'lowthrust_core', elsewhere / 'lowthrust_core')
    for checkout in checkouts:
        done = subprocess.run([str(checkout / '.venv' / 'bin' / 'lowthrust')], cwd=elsewhere,
                              capture_output=True, text=True, timeout=60,
                              env={**os.environ, 'PYTHONPATH': ''})
        assert done.returncode == 0, done.stderr
        prog, path = done.stdout.split()
        assert prog == 'lowthrust'
        assert pathlib.Path(path) == checkout / 'lowthrust_core' / 'cli.py'
    (checkouts[1] / 'lowthrust_core' / 'cli.py').unlink()
    done = subprocess.run([str(checkouts[1] / '.venv' / 'bin' / 'lowthrust')], cwd=elsewhere,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and f'no lowthrust_core in {checkouts[1]}' in done.stderr


@pytest.mark.slow  # a new process
def test_a_closed_stdout_ends_quietly():
    """Piped into a reader that is gone (head that stopped): exit 141, no traceback."""
    done = subprocess.run(
        f'{sys.executable} -m lowthrust_core solve {SEED_20} --json --quiet | true; '
        'echo "status ${PIPESTATUS[0]}" >&2',
        shell=True, cwd=ROOT, capture_output=True, text=True, timeout=300,
        executable='/bin/bash')
    assert done.stderr.strip() == f'status {cli.EXIT_BROKEN_PIPE}', done.stderr


HEAVY = ('numpy', 'scipy', 'heyoka', 'yaml', 'matplotlib', 'ccsds_ndm')
"""Libraries that `lowthrust --help` must not import (docs/benchmarks.md, start-up)."""


def imported_after(code):
    """Run `code` in a fresh interpreter; return which of HEAVY it left in sys.modules."""
    probe = (f'{code}\nimport sys\n'
             f'print(" ".join(m for m in {HEAVY!r} if m in sys.modules))')
    done = subprocess.run([sys.executable, '-c', probe], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


def test_help_imports_no_numerical_or_file_format_library():
    code = ('import contextlib, io\nfrom lowthrust_core import cli\n'
            'with contextlib.redirect_stdout(io.StringIO()):\n'
            '    for command in ([], ["solve"], ["sweep"], ["load"], ["plot"]):\n'
            '        try:\n'
            '            cli.main([*command, "--help"])\n'
            '        except SystemExit:\n'
            '            pass')
    assert imported_after(code) == []


@pytest.mark.slow  # a solve in a new process
def test_a_power_limited_solve_without_save_imports_no_ccsds_matplotlib_or_scipy():
    code = ('import io\nfrom lowthrust_core import cli\n'
            f'assert cli.main(["solve", {SEED_20!r}, "--set", "revolutions=3", "--json"], '
            'stdout=io.StringIO(), stderr=io.StringIO()) == 0')
    loaded = imported_after(code)
    assert 'heyoka' in loaded and 'numpy' in loaded  # the probe sees what a solve needs
    assert 'ccsds_ndm' not in loaded and 'matplotlib' not in loaded, loaded
    assert 'scipy' not in loaded, loaded  # only switching times and certificates need it


def test_the_certificate_verdict_is_against_the_stated_threshold():
    from lowthrust_core import certificate
    import numpy as np
    tolerance = certificate.PASS_TOLERANCE
    for error, verdict in ((0.5 * tolerance, True), (tolerance, True), (2.0 * tolerance, False)):
        found = certificate.Certificate({'p': error}, error, 1e-3, 1.0, None, np.zeros(6), 1)
        record = found.as_dict()
        assert found.passes() is verdict and record['passes'] is verdict
        assert record['tolerance'] == tolerance
        summary = {'converged': True, 'certificate': record, 'certificate_passes': verdict}
        text = cli.certificate_text(summary)
        assert text.startswith(f'{error:.1e} ({"passes" if verdict else "fails"} '
                               f'{tolerance:g}), longitude error 1.0e-03 rad'), text
    assert cli.certificate_text({'converged': False}) == 'none: not converged'
    del record['passes']  # as saved before the verdict existed
    assert '(no verdict recorded)' in cli.certificate_text({'certificate': record})


def test_the_revolution_search_row_names_the_best_trough():
    minima = [{'revolutions': 70.25, 'final_mass_kg': 885.1},
              {'revolutions': 71.75, 'final_mass_kg': 885.368779}]
    text = cli.search_text({'walked_revolutions': [69.0, 73.5], 'minima': minima})
    assert text == '2 troughs met, best 71.75 rev (885.368779 kg); walked 69 to 73.5 rev'
    energy = [{'revolutions': 3.7, 'energy_cost_m2_s3': 5.2}, {'revolutions': 4.7,
                                                               'energy_cost_m2_s3': 5.9}]
    assert 'best 3.7 rev (5.2 m^2/s^3)' in cli.search_text({'minima': energy})
    assert cli.search_text({'minima': []}) == '0 troughs met'
    assert cli.search_text({'minima': minima[1:], 'skipped_troughs': 6}).startswith(
        '1 trough met (+6 provably higher), best 71.75 rev')
    assert cli.search_text({'status': 'converged', 'steps': 4}) == 'status converged, steps 4'
