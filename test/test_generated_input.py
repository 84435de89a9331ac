"""
Generated input (hypothesis): random transfer files through `solve`, never a traceback.

Three generators, each with a fixed seed (`derandomize=True`) and a bounded number of
examples, run through `lowthrust_core.cli.main(argv, stdout, stderr)` in this process:
random YAML documents (nested mappings and lists of any scalar), random byte-level damage
to the case files of config/transfers (non-UTF-8 bytes, a cut, an empty file) and random
structural mutations of them (types, signs, NaN/inf, huge and tiny numbers, unknown and
missing keys, deep nesting, long strings, overrides). Every run must end with a documented
exit status (`cli` docstring) and, unless it converged, exactly one line on stderr that names
the field or the file; an accepted specification (its `solver.time_budget_s` set to
BUDGET_S) converges, stops with a documented solver status, or fails in the integrator
(SOLVER_FAILURE), within its budget plus ALLOWANCE_S. A few subprocess runs check the same
without a traceback from the interpreter. Counts and durations are printed (pytest -s) and
recorded in docs/files.md.
"""

import copy
import io
import json
import pathlib
import subprocess
import sys
import tempfile
import time

from hypothesis import given, HealthCheck, settings, strategies as st
from lowthrust_core import cli, spec as spec_module
import pytest
import yaml

pytestmark = pytest.mark.slow  # hundreds of generated examples: make test, not test-fast

ROOT = pathlib.Path(__file__).resolve().parents[1]
CASE_FILES = sorted((ROOT / 'config' / 'transfers').glob('*.yaml'))
CASES = {path.name: spec_module.read_file(path) for path in CASE_FILES}
DOCUMENTED_EXITS = {cli.EXIT_CONVERGED, cli.EXIT_NOT_CONVERGED, cli.EXIT_INVALID,
                    cli.EXIT_FAILED, cli.EXIT_INTERRUPTED}
BUDGET_S = 0.5
"""solver.time_budget_s given to every generated specification (the budget's lower end)."""
ALLOWANCE_S = 8.0
"""Wall time allowed past the budget: compiling the Taylor integrators (about 0.6 s a
problem) and the summary, which samples every degree of K after the solve stops."""
SOLVER_STATUSES = {'converged', 'stalled', 'time_budget', 'cancelled', 'start_failed',
                   'infeasible'}
"""The statuses of `Solution.status` (solution.py, continuation.py, solver.py)."""
SOLVER_FAILURE = 'error: solver failed: IntegrationError: '
"""The one solver failure (exit 3) an accepted specification may end with: the extremal left
the domain of the elements (a non-finite state), as with a GM of 2 km^3/s^2 and 3 N of thrust
(400 times the gravity at the departure); any other exception is a defect of the reader."""
KEYS = (spec_module.TOP_KEYS + spec_module.ORBIT_KEYS + tuple(spec_module.SOLVER_DEFAULTS)
        + ('mass_kg', 'thrust_n', 'isp_s', 'power_w', 'mu_km3_s2', 'radius_km'))
STATS = {}


def record(test, seconds, outcome):
    entry = STATS.setdefault(test, {'examples': 0, 'seconds': 0.0, 'outcomes': {}})
    entry['examples'] += 1
    entry['seconds'] += seconds
    entry['outcomes'][outcome] = entry['outcomes'].get(outcome, 0) + 1


@pytest.fixture(scope='module', autouse=True)
def report():
    yield
    for test, entry in STATS.items():
        print(f'\n{test}: {entry["examples"]} examples in {entry["seconds"]:.1f} s, exit '
              f'statuses {dict(sorted(entry["outcomes"].items()))}')


def solve_file(content, overrides=()):
    """Run `solve FILE --json` in this process on content (bytes); return what it did."""
    with tempfile.TemporaryDirectory() as folder:
        path = pathlib.Path(folder) / 'transfer.yaml'
        path.write_bytes(content)
        argv = ['solve', str(path), '--json']
        for override in overrides:
            argv += ['--set', override]
        out, err = io.StringIO(), io.StringIO()
        started = time.perf_counter()
        status = cli.main(argv, out, err)
        elapsed = time.perf_counter() - started
    return status, out.getvalue(), err.getvalue(), elapsed, str(path)


def check_outcome(status, out, err, elapsed, path, document=None):
    """Assert the CLI's contract for one run (see the module docstring)."""
    assert status in DOCUMENTED_EXITS
    assert 'Traceback' not in err
    lines = err.splitlines()
    if status == cli.EXIT_INVALID:
        assert len(lines) == 1 and out == ''
        prefix = 'error: invalid specification: '
        assert lines[0].startswith(prefix), lines[0]
        field = lines[0][len(prefix):].split(': ', 1)[0]
        named = field == path or field.split('.')[0] in spec_module.TOP_KEYS
        if isinstance(document, dict):  # an unknown key, escaped if it is not printable
            keys = [''.join(c if c.isprintable() else repr(c)[1:-1] for c in str(key))
                    for key in document]
            named = named or field in {' '.join(key.split()) for key in keys}
            # an empty or blank key is quoted
            named = named or field in {repr(str(key)) for key in document if not str(key).strip()}
        assert named, lines[0]
        return
    if status == cli.EXIT_FAILED:  # the integrator's own report, any other exception a defect
        assert len(lines) == 1 and lines[0].startswith(SOLVER_FAILURE), lines
        assert elapsed <= BUDGET_S + ALLOWANCE_S, elapsed
        return
    summary = json.loads(out)  # solved: exactly one JSON object
    assert summary['status'] in SOLVER_STATUSES, summary['status']
    assert elapsed <= BUDGET_S + ALLOWANCE_S, (elapsed, summary['revolutions'])
    if status == cli.EXIT_CONVERGED:
        assert summary['converged'] is True and lines == []
    else:
        assert status == cli.EXIT_NOT_CONVERGED, lines
        assert summary['converged'] is False
        assert len(lines) == 1 and lines[0].startswith('error: not converged ('), lines


def budgeted(document):
    """Give a mapping with a solver mapping the test's time budget (so any solve is short)."""
    if isinstance(document, dict) and isinstance(document.get('solver', {}), dict):
        document = dict(document)
        document['solver'] = dict(document.get('solver') or {}, time_budget_s=BUDGET_S)
    return document


SCALARS = (st.none() | st.booleans() | st.integers() | st.integers(-10**400, 10**400)
           | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=40))
DOCUMENTS = st.recursive(
    SCALARS, lambda children: (st.lists(children, max_size=4)
                               | st.dictionaries(st.sampled_from(KEYS) | st.text(max_size=8),
                                                 children, max_size=8)),
    max_leaves=25)


@settings(max_examples=400, derandomize=True, deadline=None, database=None)
@given(document=DOCUMENTS)
def test_random_yaml_documents(document):
    document = budgeted(document)
    text = yaml.safe_dump(document)
    status, out, err, elapsed, path = solve_file(text.encode('utf-8'))
    record('random YAML documents', elapsed, status)
    # The keys as the reader reads them: YAML 1.2 floats ('0E0' is the key 0.0 there).
    check_outcome(status, out, err, elapsed, path, spec_module.read_yaml(text))


@settings(max_examples=150, derandomize=True, deadline=None, database=None)
@given(name=st.sampled_from(sorted(CASES)), data=st.data())
def test_damaged_case_file_bytes(name, data):
    content = (ROOT / 'config' / 'transfers' / name).read_bytes()
    damage = data.draw(st.sampled_from(['insert', 'cut', 'empty', 'replace']))
    at = data.draw(st.integers(0, len(content)))
    if damage == 'insert':
        content = content[:at] + data.draw(st.binary(min_size=1, max_size=8)) + content[at:]
    elif damage == 'cut':
        content = content[:at]
    elif damage == 'empty':
        content = b''
    else:
        content = content[:at] + data.draw(st.sampled_from([b'\xff', b'\xc3', b'\x00', b'\t',
                                                            b':', b'[', b'&a *a'])) \
            + content[at + 1:]
    status, out, err, elapsed, path = solve_file(content, [f'solver.time_budget_s={BUDGET_S}'])
    record('damaged case-file bytes', elapsed, status)
    try:  # the keys of the damaged document, which the error may name
        document = yaml.safe_load(content.decode('utf-8'))
    except (UnicodeDecodeError, yaml.YAMLError):
        document = None
    check_outcome(status, out, err, elapsed, path, document)


def key_paths(node, prefix=()):
    """Every key path of a nested mapping, sections included."""
    if isinstance(node, dict):
        for key, child in node.items():
            yield prefix + (key,)
            yield from key_paths(child, prefix + (key,))


def odd_values(original):
    """Values a mutation may put in place of `original`."""
    numbers = [0, -1, 1e-300, 5e-324, 1e300, 10**400, float('nan'), float('inf'),
               float('-inf'), True, '12', None, [], {}, 'x' * 5000,
               [[[[[[[[[[[[1]]]]]]]]]]]], {'a': {'b': {'c': {'d': 1}}}}]
    if isinstance(original, (int, float)) and not isinstance(original, bool) \
            and abs(original) < 1e300:
        numbers += [-original, original * 1e6, original * 1e-6, original + 0.5]
    return st.sampled_from(numbers) | SCALARS


@settings(max_examples=200, derandomize=True, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(sorted(CASES)), data=st.data())
def test_mutated_case_files(name, data):
    document = copy.deepcopy(CASES[name])
    for _ in range(data.draw(st.integers(1, 3))):
        paths = list(key_paths(document))
        path = data.draw(st.sampled_from(paths))
        parent = document
        for key in path[:-1]:
            parent = parent[key]
        operation = data.draw(st.sampled_from(['replace', 'delete', 'unknown key']))
        if operation == 'replace':
            parent[path[-1]] = data.draw(odd_values(parent[path[-1]]))
        elif operation == 'delete':
            del parent[path[-1]]
        else:
            parent[data.draw(st.text(min_size=1, max_size=12))] = 1.0
        if not isinstance(document, dict) or not document:
            break
    overrides = [f'solver.time_budget_s={BUDGET_S}']
    if data.draw(st.booleans()):
        key = '.'.join(str(part) for part in data.draw(st.sampled_from(list(
            key_paths(CASES[name])))))
        overrides.append(f'{key}={data.draw(st.text(max_size=30))}')
    status, out, err, elapsed, path = solve_file(yaml.safe_dump(document).encode('utf-8'),
                                                 overrides)
    record('mutated case files', elapsed, status)
    check_outcome(status, out, err, elapsed, path, document)


@pytest.mark.parametrize('content', [
    b'\xff\xfe\x00binary', b'', b'[' * 5000, b'revolutions: ' + b'9' * 5000,
    CASE_FILES[0].read_bytes().replace(b'revolutions: ', b'revolutions: -'),
], ids=['not UTF-8', 'empty', 'deep nesting', 'huge integer', 'negative revolutions'])
def test_subprocess_ends_with_one_line_and_no_traceback(tmp_path, content):
    path = tmp_path / 'transfer.yaml'
    path.write_bytes(content)
    done = subprocess.run([sys.executable, '-m', 'lowthrust_core', 'solve', str(path), '--json'],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == cli.EXIT_INVALID and done.stdout == ''
    assert len(done.stderr.splitlines()) == 1 and 'Traceback' not in done.stderr
    assert done.stderr.startswith(f'error: invalid specification: {path}: ') \
        or done.stderr.startswith('error: invalid specification: revolutions: ')
