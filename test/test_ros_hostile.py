"""
The node under hostile input and long runs, over DDS (generated requests, a soak).

- Generated requests (hypothesis, fixed seed, bounded example counts): random transfer
  documents, mutations of a case file, random overrides, request ids and sampling steps,
  through each request interface (ValidateTransfer, PlanTransfer, the OptimiseTransfer
  action, parameters + Trigger). Every request is answered (a refusal in one line starting
  `invalid:` or `busy:`; a request that starts a solve is cancelled at once and ends), the
  node stays up, and a good request afterwards is solved.
- Soak: 50 consecutive requests (power-limited and minimum-time transfers, some cancelled,
  some invalid); the resident memory of the node and of its worker after 50 within 20 % of
  what it was after the first 5, and no file descriptor or process left behind.

Measured numbers are printed (`pytest -s`) as lines starting with MEASURED.
"""

import math
import os
import time

from hypothesis import example, given, HealthCheck, settings, strategies as st
from lowthrust_core.spec import SOLVER_DEFAULTS
from lowthrust_ros import conversions, parameters
import pytest
from ros_fixtures import module_node
import yaml

pytestmark = pytest.mark.ros

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TRANSFERS = os.path.join(REPO, 'config', 'transfers')
ANSWER_TIMEOUT_S = 30.0
"""Longest wait for the end of a request that was cancelled at once [s]."""
EXAMPLES = {'validate': 150, 'plan': 60, 'action': 60, 'parameters': 60}
"""Generated requests per interface (fixed seed: hypothesis derandomize)."""
GENERATED = settings(deadline=None, derandomize=True, database=None, print_blob=False,
                     suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                            HealthCheck.filter_too_much])
SOAK_REQUESTS = 50
MEMORY_GROWTH = 0.20
"""Allowed growth of the resident memory from request 5 to request 50 [1]."""


def measured(what, value):
    print(f'MEASURED {what}: {value}')


def read(name):
    with open(os.path.join(TRANSFERS, name), encoding='utf-8') as stream:
        return stream.read()


SEED_TEXT = read('seed_om_20rev.yaml')
SEED = yaml.safe_load(SEED_TEXT)
GOOD = ['revolutions=3.0']
"""Overrides that make the seed file a quick transfer (case A in 3 revolutions)."""


def dotted_keys(data, prefix=''):
    keys = []
    for key, value in data.items():
        name = f'{prefix}.{key}' if prefix else key
        keys += dotted_keys(value, name) if isinstance(value, dict) else [name]
    return keys


KEYS = dotted_keys(SEED) + ['solver.max_newton_iterations', 'solver.time_budget_s',
                            'solver.integrator_tolerance', 'solver.smoothing_function',
                            'spacecraft.power_w', 'initial_orbit.semi_major_axis_km',
                            'initial_orbit.eccentricity', 'central_body', 'solver']
"""Keys of the schema (and some sections): mutations hit real fields most of the time."""

numbers = (st.integers(-2 ** 70, 2 ** 70) | st.just(10 ** 400)
           | st.floats(allow_nan=True, allow_infinity=True))
scalars = st.none() | st.booleans() | numbers | st.text(max_size=40)
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=3)
                      | st.dictionaries(st.text(max_size=12), inner, max_size=3),
                      max_leaves=8)
keys = st.sampled_from(KEYS) | st.text(max_size=30)


def dump(value):
    return yaml.safe_dump(value, default_flow_style=True, allow_unicode=True, width=10 ** 6)


@st.composite
def mutated_seed(draw):
    """Draw the seed file with a few keys replaced, deleted or added."""
    from lowthrust_core.spec import set_path, SpecError
    data = yaml.safe_load(SEED_TEXT)
    for _ in range(draw(st.integers(1, 3))):
        key = draw(keys)
        if draw(st.booleans()) and '.' in key and key.split('.')[0] in data:
            section, _, leaf = key.partition('.')
            if isinstance(data[section], dict):
                data[section].pop(leaf, None)
            continue
        try:
            set_path(data, key, draw(values))
        except (SpecError, AttributeError):
            pass
    return dump(data)


nesting = st.integers(5, 3000).map(lambda depth: '[' * depth + ']' * depth)
documents = (st.just('') | st.just(SEED_TEXT) | st.text(max_size=300) | values.map(dump)
             | mutated_seed() | nesting | st.binary(max_size=80).map(
                 lambda data: data.decode('latin-1')))
overrides = st.lists(st.builds(lambda key, value: f'{key}={value}', keys, values.map(dump))
                     | st.text(max_size=40), max_size=4)
request_ids = st.just('') | st.text(max_size=40)
steps = st.just(0.0) | st.floats(allow_nan=True, allow_infinity=True)


node = module_node('hostile')
"""One optimiser node for the generated requests and the soak."""


def goal(transfer_yaml='', overrides=(), request_id='', sample_step_deg=0.0):
    from lowthrust_interfaces.action import OptimiseTransfer
    return OptimiseTransfer.Goal(transfer_yaml=transfer_yaml, overrides=list(overrides),
                                 request_id=request_id, sample_step_deg=sample_step_deg)


def check_refusal(message):
    assert message.startswith(('invalid: ', 'busy: ')), message
    assert '\n' not in message.strip(), message


def end_of(client, request_id):
    """Wait for the terminal status of a request (it was cancelled at once)."""
    return client.wait_for_status(
        lambda v: v.get('request_id') == request_id and v.get('state') in (
            'succeeded', 'failed', 'cancelled'), ANSWER_TIMEOUT_S)


def assert_serves_a_good_goal(node, request_id):
    assert node.process.poll() is None, node.log()
    state, result = node.client.optimise_transfer(
        goal(SEED_TEXT, GOOD, request_id=request_id, sample_step_deg=30.0), timeout=120.0)
    assert state == 'succeeded' and result.converged, result.message


def run_generated(node, interface, test):
    """Run the generated requests of one interface, then check the node serves a good goal."""
    started = time.monotonic()
    test()
    measured(f'{interface}: generated requests, seconds',
             (EXAMPLES[interface], round(time.monotonic() - started, 2)))
    assert_serves_a_good_goal(node, f'good-after-{interface}')


@pytest.fixture(scope='module')
def tally():
    """Count the outcomes of the generated requests, per interface; print them at the end."""
    counts = {}
    yield counts
    measured('generated requests: outcomes per interface', counts)


def count(tally, interface, outcome):
    tally.setdefault(interface, {}).setdefault(outcome, 0)
    tally[interface][outcome] += 1


def test_generated_requests_to_validate_transfer(node, tally):
    @settings(GENERATED, max_examples=EXAMPLES['validate'])
    @given(documents, overrides, request_ids)
    @example(SEED_TEXT, ['revolutions=1' + '0' * 400], '')  # An int beyond float range.
    @example('\n'.join(f'{key}: 1' for key in ('\n', '', 'a\nb')), [], '')
    def validate(transfer_yaml, changes, request_id):
        response = node.client.validate(transfer_yaml, changes, request_id)
        if response.valid:
            assert response.field == '' and response.message.startswith('valid: ')
            count(tally, 'validate', 'valid')
        else:
            check_refusal(response.message)
            count(tally, 'validate', 'named' if response.field else 'no field')
            field = conversions.one_line(response.field)
            if response.field:
                assert response.message.startswith(f'invalid: {field}: ')
            else:
                tally.setdefault('refusals without a field', set()).add(response.message[:120])

    run_generated(node, 'validate', validate)


def test_generated_requests_to_plan_transfer(node, tally):
    @settings(GENERATED, max_examples=EXAMPLES['plan'])
    @given(documents, overrides, request_ids)
    def plan(transfer_yaml, changes, request_id):
        response = node.client.plan(transfer_yaml, changes, request_id)
        if response.accepted:
            node.client.cancel()
            assert end_of(node.client, response.request_id)['state'] in (
                'cancelled', 'succeeded', 'failed')
            count(tally, 'plan', 'accepted')
        else:
            check_refusal(response.message)
            count(tally, 'plan', response.message.split(':')[0])

    run_generated(node, 'plan', plan)


def test_generated_goals_to_optimise_transfer(node, tally):
    @settings(GENERATED, max_examples=EXAMPLES['action'])
    @given(documents, overrides, request_ids, steps)
    def optimise(transfer_yaml, changes, request_id, step):
        handle = node.client.send_goal(goal(transfer_yaml, changes, request_id, step))
        assert handle.accepted
        node.client.cancel_goal(handle)
        state, result = node.client.goal_result(handle, ANSWER_TIMEOUT_S)
        assert state in ('aborted', 'canceled', 'succeeded'), (state, result.message)
        if state == 'aborted' and result.status in ('invalid', 'busy'):
            check_refusal(result.message)
        if result.converged:
            assert state == 'succeeded'
        else:
            assert math.isnan(result.final_mass_kg) or result.status != 'invalid'
        count(tally, 'action', f'{state} {result.status}')

    run_generated(node, 'action', optimise)


def parameter_values():
    names = st.sampled_from(sorted(parameters.BY_NAME)) | st.text(min_size=1, max_size=20)
    typed = (st.floats(allow_nan=True, allow_infinity=True) | st.integers(-2 ** 63, 2 ** 63 - 1)
             | st.text(max_size=30) | st.booleans()
             | st.lists(st.floats(allow_nan=False), min_size=1, max_size=3))
    return st.dictionaries(names, typed, min_size=1, max_size=4)


def test_generated_parameter_sets_then_trigger(node, tally):
    """Set random typed parameters, each set with a fresh request_id, then ~/optimise."""
    from rcl_interfaces.msg import SetParametersResult
    serial = iter(range(10 ** 6))

    @settings(GENERATED, max_examples=EXAMPLES['parameters'])
    @given(parameter_values())
    def set_and_trigger(values):
        request_id = f'hostile-parameters-{next(serial)}'
        result = node.client.set_atomically({**values, 'request_id': request_id})
        assert isinstance(result, SetParametersResult)
        if not result.successful:
            assert result.reason and '\n' not in result.reason
        response = node.client.optimise()
        if response.success:
            node.client.cancel()
            assert end_of(node.client, request_id)['state'] in ('cancelled', 'succeeded',
                                                                'failed')
        else:
            assert response.message.split(':')[0] in ('invalid', 'stale', 'busy'), (
                response.message)
        count(tally, 'parameters', 'solved' if response.success else
              response.message.split(':')[0])

    run_generated(node, 'parameters', set_and_trigger)


def resident_kib(pid):
    with open(f'/proc/{pid}/status') as stream:
        for line in stream:
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
    raise LookupError(pid)


def children(pid):
    """Process ids whose parent is `pid` (from /proc)."""
    found = []
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                with open(f'/proc/{entry}/stat') as stream:
                    fields = stream.read().rsplit(')', 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry))
    return sorted(found)


def snapshot(node):
    pid = node.process.pid
    worker = node.client.wait_for_status(lambda v: v.get('worker_pid'), 5.0)['worker_pid']
    return {'node_kib': resident_kib(pid), 'worker_kib': resident_kib(worker),
            'worker_pid': worker, 'fds': len(os.listdir(f'/proc/{pid}/fd')),
            'children': children(pid)}


def soak_request(node, index):
    """Request `index` of the soak: a cycle of five kinds; return its outcome."""
    client = node.client
    kind = index % 5
    request_id = f'soak-{index}'
    if kind == 0:
        text, changes = ((read('seed_ot_10rev.yaml'), []) if index % 25 == 0
                         else (SEED_TEXT, [f'revolutions={3 + index % 4}.0']))
        state, result = client.optimise_transfer(goal(text, changes, request_id, 10.0),
                                                 timeout=300.0)
        assert state == 'succeeded', result.message
        return f'{result.status} {result.revolutions:g} rev'
    if kind == 1:
        bad = ['spacecraft.mass_kg=-1.0', 'problem=warp', 'revolutions=.inf',
               'initial_orbit.eccentricity=1.5', 'solver.min_step=2.0'][index // 5 % 5]
        interface = ('action', 'plan', 'validate')[index // 5 % 3]
        if interface == 'action':
            state, result = client.optimise_transfer(goal(SEED_TEXT, [bad], request_id))
            assert state == 'aborted' and result.status == 'invalid', result.message
        elif interface == 'plan':
            assert not client.plan(SEED_TEXT, [bad], request_id).accepted
        else:
            assert not client.validate(SEED_TEXT, [bad], request_id).valid
        return f'invalid by {interface}'
    if kind == 2:
        response = client.plan(SEED_TEXT, GOOD, request_id)
        assert response.accepted, response.message
        assert client.wait_for_result(request_id, 120.0).state == 'succeeded'
        return 'planned'
    if kind == 3:
        handle = client.send_goal(goal(read('seed_om_400rev.yaml'), [], request_id))
        client.wait_for_status(lambda v: v.get('request_id') == request_id
                               and v.get('state') == 'solving', 30.0)
        time.sleep(0.3)
        client.cancel_goal(handle)
        state, result = client.goal_result(handle, 30.0)
        assert state == 'canceled', (state, result.message)
        return 'cancelled'
    # The generated parameter sets changed the configured transfer: set all of it again.
    values = {**parameters.flatten({'solver': SOLVER_DEFAULTS}), **parameters.flatten(SEED),
              'revolutions': 3.0, 'sample_step_deg': 10.0, 'request_id': request_id}
    assert client.set_atomically(values).successful
    assert client.optimise().success
    assert client.wait_for_result(request_id, 120.0).state == 'succeeded'
    return 'parameters'


def test_soak_fifty_requests_leave_no_memory_fd_or_process_behind(node):
    started = time.monotonic()
    outcomes = []
    for index in range(SOAK_REQUESTS):
        outcomes.append(soak_request(node, index))
        if index == 4:
            after_five = snapshot(node)
        assert node.process.poll() is None, node.log()
    after_fifty = snapshot(node)
    measured('soak: requests, seconds', (SOAK_REQUESTS, round(time.monotonic() - started, 1)))
    measured('soak: outcomes', {outcome: outcomes.count(outcome) for outcome in outcomes})
    measured('soak: after 5 requests', after_five)
    measured('soak: after 50 requests', after_fifty)
    for key in ('node_kib', 'worker_kib'):
        assert after_fifty[key] <= after_five[key] * (1 + MEMORY_GROWTH), key
    assert after_fifty['worker_pid'] == after_five['worker_pid']  # Never restarted.
    assert after_fifty['fds'] <= after_five['fds']
    assert after_fifty['children'] == after_five['children']
