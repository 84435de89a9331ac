"""
Integration tests of the node's typed interfaces over DDS (docs/ros-interfaces.md).

Both packages are built with colcon into a temporary workspace once per session
(`ros_install`); the `optimiser` executable is resolved through the ament index and started
with the installed params file. The tests of this module share one node, in order. Measured
numbers are printed (`pytest -s`) as lines starting with MEASURED.
"""

import json
import math
import os
import subprocess
import time

import pytest
from ros_fixtures import module_node

pytestmark = pytest.mark.ros

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TRANSFERS = os.path.join(REPO, 'config', 'transfers')
SHORT = ['revolutions=3.0', 'name=action-3rev']
"""Overrides of the node's configured transfer (case A): the same orbits in 3 revolutions."""


def measured(what, value):
    print(f'MEASURED {what}: {value}')


def transfer_text(name):
    with open(os.path.join(TRANSFERS, name), encoding='utf-8') as stream:
        return stream.read()


def goal(transfer_yaml='', overrides=(), request_id='', sample_step_deg=0.0):
    from lowthrust_interfaces.action import OptimiseTransfer
    return OptimiseTransfer.Goal(transfer_yaml=transfer_yaml, overrides=list(overrides),
                                 request_id=request_id, sample_step_deg=sample_step_deg)


node = module_node('interfaces')
"""One optimiser node shared by the tests of this module."""


def seconds(duration):
    return duration.sec + duration.nanosec * 1e-9


def test_action_goal_feedback_and_a_typed_result_equal_to_the_summary(node):
    client = node.client
    feedback = []
    started = time.monotonic()
    state, result = client.optimise_transfer(goal(overrides=SHORT, request_id='action-1',
                                                  sample_step_deg=10.0),
                                             feedback.append, timeout=120.0)
    measured('3-rev goal to result [s], feedback messages',
             (round(time.monotonic() - started, 3), len(feedback)))
    assert state == 'succeeded', result.message
    assert feedback, 'no feedback'
    assert all(0.0 <= msg.tau <= 1.0 and msg.elapsed_s >= 0.0 and msg.stage
               for msg in feedback)
    summary = json.loads(result.summary_json)
    assert result.converged is summary['converged'] is True
    assert result.request_id == summary['request_id'] == 'action-1'
    assert result.status == summary['status'] == 'converged'
    assert result.message == summary['message']
    for key in ('final_mass_kg', 'propellant_kg', 'time_of_flight_days', 'revolutions',
                'energy_cost_m2_s3', 'max_residual'):
        assert getattr(result, key) == summary[key], key
    assert result.revolutions == 3.0 and result.max_residual <= 1e-9
    assert result.thrust_arc_count == 0 and 'thrust_arc_count' not in summary
    # No certificate for the power-limited problem: no verdict, NaN error.
    assert 'certificate' not in summary and not summary.get('certificate_passes')
    assert result.certificate_passes is False
    assert math.isnan(result.certificate_max_element_error)
    # Not a search over revolutions: its feedback fields are NaN, the cost unnamed.
    assert all(math.isnan(msg.revolutions) and math.isnan(msg.best_cost)
               and math.isnan(msg.time_of_flight_days) and msg.cost_name == ''
               for msg in feedback)
    assert result.final_mass_kg + result.propellant_kg == pytest.approx(1000.0, rel=1e-12)

    control, elements = result.control_profile, result.osculating_elements
    assert list(control.joint_names) == ['pitch', 'yaw', 'throttle']
    assert control.header.frame_id == elements.header.frame_id == 'action-1'
    assert len(control.points) == len(elements.points) == summary['samples']
    assert abs(len(control.points) - (3 * 360 / 10.0 + 1)) <= 1
    tof_s = result.time_of_flight_days * 86400.0
    last_s = seconds(control.points[-1].time_from_start)
    measured('last time_from_start - time of flight [s]', last_s - tof_s)
    assert abs(last_s - tof_s) < 1e-6
    mass = elements.joint_names.index('mass')
    assert elements.points[-1].positions[mass] == pytest.approx(result.final_mass_kg,
                                                                rel=1e-6)

    # The latched topics and ~/status carry the same result.
    latched = client.wait_for_result('action-1', timeout=10.0)
    assert latched.state == 'succeeded'
    assert latched.control_profile == control and latched.osculating_elements == elements
    assert latched.values['final_mass_kg'] == result.final_mass_kg


def test_typed_result_and_feedback_carry_the_summary_and_progress_keys(node):
    """The verdict and the search fields of the core reach the typed fields (or NaN)."""
    from lowthrust_ros import interfaces
    from lowthrust_ros.request_client import progress_line
    certified = {'converged': True, 'certificate_passes': True,
                 'certificate': {'max_element_error': 2.1e-8}}
    typed = interfaces.result('r-1', 'converged', 'done', certified)
    assert typed.certificate_passes is True and typed.certificate_max_element_error == 2.1e-8
    assert json.loads(typed.summary_json)['certificate_passes'] is True
    failing = interfaces.result('r-2', 'converged', 'done', dict(
        certified, certificate_passes=False, certificate={'max_element_error': 4.4e-6}))
    assert failing.certificate_passes is False
    assert failing.certificate_max_element_error == 4.4e-6
    searching = {'stage': 'revolution_search', 'tau': 1.0, 'max_residual': 3.2e-11,
                 'elapsed_s': 41.2, 'propagations': 1375, 'revolutions': 81.5,
                 'cost': 1204.31, 'cost_name': 'final_mass_kg', 'best_revolutions': 80.0,
                 'best_cost': 1210.55}
    msg = interfaces.feedback(searching)
    assert (msg.revolutions, msg.cost, msg.cost_name, msg.best_revolutions, msg.best_cost) == (
        81.5, 1204.31, 'final_mass_kg', 80.0, 1210.55)
    assert math.isnan(msg.time_of_flight_days) and msg.propagations == 1375
    line = progress_line(msg)
    measured('progress line of a search step', line)
    assert line == ('progress: revolution_search tau 1.0000 residual 3.200e-11 elapsed 41.2 s '
                    'revolutions 81.500 final_mass_kg 1204.31 best 80.000 rev 1210.55')
    plain = interfaces.feedback({key: searching[key] for key in
                                 ('stage', 'tau', 'max_residual', 'elapsed_s', 'propagations')})
    assert progress_line(plain) == ('progress: revolution_search tau 1.0000 residual '
                                    '3.200e-11 elapsed 41.2 s')


def test_request_executable_sends_a_goal_with_yaml_1_2_overrides(node):
    """`request --set solver.residual_tolerance=1e-12`: a number (a string would be refused)."""
    command = [os.path.join(os.path.dirname(node.executable), 'request'), '--set',
               'revolutions=3.0', '--set', 'solver.residual_tolerance=1e-12',
               '--sample-step-deg', '30', '--request-id', 'request-exe']
    done = subprocess.run(command, env=node.env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    summary = json.loads(done.stdout)
    assert summary['state'] == 'succeeded' and summary['request_id'] == 'request-exe'
    assert summary['revolutions'] == 3.0 and summary['max_residual'] <= 1e-12
    progress = [line for line in done.stderr.splitlines() if line.startswith('progress: ')]
    measured('request executable: progress lines', progress)
    assert progress and 'tau 1.0000' in progress[-1]


def test_constant_thrust_goal_thrust_arcs_agree_with_the_throttle(node):
    client = node.client
    started = time.monotonic()
    state, result = client.optimise_transfer(
        goal(transfer_text('seed_ot_10rev.yaml'), request_id='action-ot', sample_step_deg=1.0),
        timeout=300.0)
    measured('fuel-optimal 10-rev goal to result [s]', round(time.monotonic() - started, 2))
    assert state == 'succeeded', result.message
    summary = json.loads(result.summary_json)
    arcs = summary['thrust_arcs']
    assert result.thrust_arc_count == summary['thrust_arc_count'] == len(arcs) >= 1
    assert math.isnan(result.energy_cost_m2_s3) and summary['energy_cost_m2_s3'] is None
    # The certificate of the solve (flown again in Cartesian coordinates) and its verdict.
    assert result.certificate_max_element_error == summary['certificate']['max_element_error']
    assert 0.0 <= result.certificate_max_element_error < 1e-5
    assert result.certificate_passes is (summary.get('certificate_passes') is True)
    times = [seconds(point.time_from_start) / 86400.0 for point in result.control_profile.points]
    throttle = [point.positions[2] for point in result.control_profile.points]
    on = [value > 0.5 for value in throttle]
    runs = sum(1 for index, value in enumerate(on) if value and (index == 0 or not on[index - 1]))
    measured('thrust arcs reported, on-runs of the sampled throttle', (len(arcs), runs))
    assert runs == result.thrust_arc_count
    for arc in arcs:  # The throttle is on inside each reported arc, off well outside all.
        middle = (arc['start_time_days'] + arc['end_time_days']) / 2
        nearest = min(range(len(times)), key=lambda i: abs(times[i] - middle))
        assert throttle[nearest] > 0.99, arc
    gaps = [(a['end_time_days'], b['start_time_days']) for a, b in zip(arcs, arcs[1:])]
    for end, start in gaps:
        middle = (end + start) / 2
        nearest = min(range(len(times)), key=lambda i: abs(times[i] - middle))
        assert throttle[nearest] < 0.01, (end, start)


def test_busy_goal_aborted_at_once_and_a_long_goal_cancelled_within_a_second(node):
    client = node.client
    long_goal = goal(transfer_text('seed_om_400rev.yaml'), request_id='action-400')
    handle = client.send_goal(long_goal)
    assert handle.accepted
    client.wait_for_status(lambda v: v.get('request_id') == 'action-400'
                           and v.get('state') == 'solving', 30.0)
    time.sleep(1.0)

    started = time.monotonic()
    state, busy = client.optimise_transfer(goal(overrides=SHORT, request_id='action-busy'),
                                           timeout=10.0)
    busy_s = time.monotonic() - started
    measured('second goal while solving: state, status, seconds',
             (state, busy.status, round(busy_s, 3)))
    assert state == 'aborted' and busy.status == 'busy'
    assert 'action-400' in busy.message and busy_s < 1.0
    assert json.loads(busy.summary_json)['status'] == 'busy'
    assert math.isnan(busy.final_mass_kg) and not busy.control_profile.points

    started = time.monotonic()
    response = client.cancel_goal(handle)
    assert len(response.goals_canceling) == 1
    state, result = client.goal_result(handle, timeout=30.0)
    cancel_s = time.monotonic() - started
    measured('cancel of the 400-rev goal to CANCELED [s]', round(cancel_s, 3))
    assert state == 'canceled' and result.status == 'cancelled', (state, result.message)
    assert cancel_s < 1.0
    assert client.wait_for_status(lambda v: v.get('request_id') == 'action-400'
                                  and v.get('state') != 'solving', 5.0)['state'] == 'cancelled'

    # Ready for the next goal at once.
    started = time.monotonic()
    state, result = client.optimise_transfer(goal(overrides=SHORT, request_id='after-cancel'),
                                             timeout=120.0)
    measured('3-rev goal after the cancel [s]', round(time.monotonic() - started, 3))
    assert state == 'succeeded', result.message


def test_plan_transfer_then_the_latched_topics_carry_the_request_id(node):
    client = node.client
    response = client.plan(overrides=SHORT)
    assert response.accepted, response.message
    assert response.request_id.startswith('lowthrust_optimiser-')
    busy = client.plan(overrides=SHORT)
    assert not busy.accepted and busy.message.startswith('busy:')
    assert response.request_id in busy.message
    result = client.wait_for_result(response.request_id, timeout=120.0)
    assert result.state == 'succeeded'
    assert result.control_profile.header.frame_id == response.request_id
    assert result.osculating_elements.header.frame_id == response.request_id
    assert result.values['request_id'] == response.request_id
    again = client.plan(overrides=SHORT, request_id=response.request_id)
    assert not again.accepted and 'request_id' in again.message


USED_ID = 'used-id'
"""A request id that `use_the_id` has the node solve first (a second use is refused)."""


def use_the_id(client):
    """Have the node solve USED_ID once, whatever ran before (a repeat is refused: used)."""
    client.optimise_transfer(goal(overrides=SHORT, request_id=USED_ID), timeout=120.0)


BAD_REQUESTS = [
    ({'overrides': ['initial_orbit.perigee_altitude_km=-100.0']},
     'initial_orbit.perigee_altitude_km'),
    ({'overrides': ['revolutions=three']}, 'revolutions'),
    ({'overrides': ['problem=teleport']}, 'problem'),
    ({'overrides': ['spacecraft.warp_factor=9.0']}, 'spacecraft.warp_factor'),
    ({'overrides': ['solver.max_newton_iterations=0']}, 'solver.max_newton_iterations'),
    ({'overrides': ['target_orbit.inclination_deg=.nan']}, 'target_orbit.inclination_deg'),
    ({'transfer_yaml': 'revolutions: [3.0'}, 'transfer_yaml'),
    ({'transfer_yaml': '- a list\n- not a transfer\n'}, 'transfer_yaml'),
    ({'transfer_yaml': 'problem: power_limited\nrevolutions: 3.0\n'}, 'initial_orbit'),
    ({'overrides': ['revolutions=3.0', 'revolutions']}, 'overrides[1]'),
    ({'request_id': USED_ID}, 'request_id'),
    ({'overrides': ['final_longitude=free', 'angular_range=free']}, 'time_of_flight_days'),
    ({'overrides': ['central_body.j2=-1e-3']}, 'central_body.j2'),
]
"""(request fields, the field the refusal must name)."""


def test_validate_transfer_names_the_field_of_each_bad_request(node):
    client = node.client
    use_the_id(client)
    for fields, field in BAD_REQUESTS:
        started = time.monotonic()
        response = client.validate(**fields)
        latency = time.monotonic() - started
        measured(f'validate {fields}', f'{response.field!r}: {response.message!r} in '
                 f'{latency * 1e3:.1f} ms')
        assert not response.valid and response.field == field, (fields, response)
        assert response.message.startswith(f'invalid: {field}: '), response.message
    good = client.validate(overrides=['solver.residual_tolerance=1e-12', *SHORT])
    assert good.valid and good.field == '', good.message


def test_twenty_bad_goals_then_a_good_one(node):
    client = node.client
    infeasible = [['revolutions=0.01'], ['solver.time_budget_s=0.1']]  # a stall, the budget
    use_the_id(client)
    outcomes = []
    started = time.monotonic()
    for index in range(20):
        if index % 5 == 4:
            fields = {'overrides': infeasible[(index // 5) % len(infeasible)]}
        else:
            fields = dict(BAD_REQUESTS[index % len(BAD_REQUESTS)][0])
        fields.setdefault('request_id', f'bad-goal-{index}')
        state, result = client.optimise_transfer(goal(**fields), timeout=120.0)
        assert state == 'aborted', (fields, result.status, result.message)
        assert not result.converged
        outcomes.append(result.status)
        assert node.process.poll() is None
    measured('20 bad goals [s], statuses', (round(time.monotonic() - started, 2), outcomes))
    assert outcomes.count('invalid') == 16
    state, result = client.optimise_transfer(goal(overrides=SHORT, request_id='good-goal'),
                                             timeout=120.0)
    assert state == 'succeeded', result.message
    assert result.control_profile.header.frame_id == 'good-goal'
