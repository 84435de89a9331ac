"""
Integration tests of the lowthrust_optimiser node over DDS (the behaviour of docs/node.md).

The packages are built with colcon into a temporary workspace once (`ros_install`); the
`optimiser` executable is resolved through the ament index as `ros2 run` does and started
with the installed params file. The request client is imported inside the tests: it needs
lowthrust_interfaces, importable once `ros_install` has built it. Most tests share one node
process (`node`), in order; the shutdown and main-job tests start their own, each in a
domain id of its own. Measured numbers are printed (`pytest -s`) as lines starting with
MEASURED. The typed interfaces are tested in test_ros_interfaces.py.
"""

import json
import math
import os
import signal
import subprocess
import time
import uuid

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import domain_coordinator
from lowthrust_core import limits
from lowthrust_core.spec import read_yaml, SOLVER_DEFAULTS, SOLVER_LIMITS
from lowthrust_ros import conversions, parameters
from nav_msgs.msg import Path
import pytest
from rcl_interfaces.msg import ParameterType
from ros_fixtures import module_node, optimiser_process
from trajectory_msgs.msg import JointTrajectory

pytestmark = pytest.mark.ros  # a colcon build and a running node

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RADIUS_M = 6371.0e3
SOLVER = {f'solver.{key}': SOLVER_DEFAULTS[key]
          for key in ('initial_step', 'min_step', 'max_newton_iterations', 'time_budget_s')}
"""The solver settings that the tests change, at their defaults (parameters persist)."""
SHORT = {'name': 'ros-test-3rev', 'revolutions': 3.0, 'sample_step_deg': 10.0, **SOLVER}
"""A short power-limited transfer: the default orbits (case A) in 3 revolutions."""
LONG = {'name': 'ros-test-1000rev', 'revolutions': limits.MAX_REVOLUTIONS, 'sample_step_deg': 5.0,
        **SOLVER}
"""A long one (the longest range accepted: 15 s of solving on a quiet machine, 7 s at 400
revolutions) to measure responsiveness, then cancelled."""


def measured(what, value):
    print(f'MEASURED {what}: {value}')


node = module_node('node')
"""One optimiser node shared by the tests of this module that leave it serving."""


def wait_solving(client, request_id, timeout=30.0):
    return client.wait_for_status(
        lambda v: v.get('request_id') == request_id and v.get('state') == 'solving', timeout)


def test_executable_resolved_through_the_ament_index(node):
    """`ros2 run lowthrust_ros optimiser`'s lookup finds the colcon-installed executable."""
    assert node.executable.endswith(os.path.join('lib', 'lowthrust_ros', 'optimiser'))
    assert os.access(node.executable, os.X_OK)
    assert node.params_file.endswith(os.path.join('share', 'lowthrust_ros', 'config',
                                                  'optimiser.yaml'))
    assert node.process.poll() is None


def test_parameters_follow_the_transfer_schema_with_descriptors(node):
    client = node.client
    names = client.list_parameters()
    expected = ['problem', 'revolutions', 'name', 'central_body.mu_km3_s2',
                'initial_orbit.perigee_altitude_km', 'initial_orbit.apogee_altitude_km',
                'initial_orbit.inclination_deg', 'initial_orbit.raan_deg',
                'initial_orbit.arg_perigee_deg', 'initial_orbit.true_longitude_deg',
                'target_orbit.perigee_altitude_km', 'target_orbit.apogee_altitude_km',
                'target_orbit.inclination_deg', 'spacecraft.mass_kg', 'spacecraft.thrust_n',
                'spacecraft.isp_s', 'request_id', 'sample_step_deg', 'trajectory_frame_id']
    expected += [f'solver.{key}' for key in SOLVER_DEFAULTS]
    assert set(expected) <= set(names)
    descriptors = client.describe(expected)
    assert descriptors['revolutions'].type == ParameterType.PARAMETER_DOUBLE
    assert descriptors['problem'].type == ParameterType.PARAMETER_STRING
    assert descriptors['request_id'].type == ParameterType.PARAMETER_STRING
    assert descriptors['solver.max_newton_iterations'].type == ParameterType.PARAMETER_INTEGER
    for name in expected:
        assert descriptors[name].description, name
        if descriptors[name].type == ParameterType.PARAMETER_DOUBLE:
            assert '[' in descriptors[name].description, name  # The unit.
    low, high = SOLVER_LIMITS['integrator_tolerance']
    tolerance_range = descriptors['solver.integrator_tolerance'].floating_point_range[0]
    assert (tolerance_range.from_value, tolerance_range.to_value) == (low, high)
    inclination = descriptors['initial_orbit.inclination_deg'].floating_point_range[0]
    assert (inclination.from_value, inclination.to_value) == (0.0, 180.0)
    values = client.get(['sample_step_deg', 'revolutions', 'trajectory_frame_id',
                         'solver.integrator_tolerance'])
    assert values == {'sample_step_deg': 5.0, 'revolutions': 20.0,
                      'trajectory_frame_id': 'earth_inertial',
                      'solver.integrator_tolerance': SOLVER_DEFAULTS['integrator_tolerance']}


def test_short_transfer_publishes_the_four_latched_topics(node):
    client = node.client
    diagnostics = []
    client.node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 10)
    started = time.monotonic()
    response, result = client.request(SHORT, 'short-1', timeout=120.0)
    measured('short 3-rev request to result [s]', round(time.monotonic() - started, 3))
    assert response.success, response.message
    accepted = json.loads(response.message)
    assert accepted['request_id'] == 'short-1'
    assert accepted['transfer']['revolutions'] == 3.0
    assert accepted['transfer']['problem'] == 'power_limited'
    assert accepted['sample_step_deg'] == 10.0
    assert result.state == 'succeeded', result.values

    # Status: summary of the CLI JSON, progress seen on the way.
    summary = result.values
    assert summary['converged'] is True
    assert summary['max_residual'] <= 1e-9
    assert summary['revolutions'] == 3.0
    for key in ('time_of_flight_days', 'energy_cost_m2_s3', 'max_acceleration_m_s2',
                'final_mass_kg', 'propellant_kg', 'wall_time_s'):
        assert key in summary
    progress = [conversions.status_values(msg) for msg in client.statuses]
    progress = [v for v in progress if v['request_id'] == 'short-1' and v['state'] == 'solving'
                and 'tau' in v]
    assert progress and {'tau', 'max_residual', 'elapsed_s'} <= set(progress[-1])
    assert [v['tau'] for v in progress] == sorted(v['tau'] for v in progress)

    # Types and layouts.
    control, elements, path = (result.control_profile, result.osculating_elements,
                               result.trajectory)
    assert isinstance(control, JointTrajectory) and isinstance(elements, JointTrajectory)
    assert isinstance(path, Path)
    assert list(control.joint_names) == ['pitch', 'yaw', 'throttle']
    assert list(elements.joint_names) == ['p', 'ex', 'ey', 'ix', 'iy', 'L', 'mass', 'a', 'e',
                                          'i', 'raan', 'arg_perigee']
    assert control.header.frame_id == elements.header.frame_id == 'short-1'
    assert path.header.frame_id == 'earth_inertial'
    assert control.header.stamp == elements.header.stamp == path.header.stamp
    count = len(control.points)
    assert abs(count - (3 * 360 / SHORT['sample_step_deg'] + 1)) <= 1
    assert len(elements.points) == len(path.poses) == count == summary['samples']
    times = [conversions.seconds(point.time_from_start) for point in control.points]
    assert times[0] == 0.0 and all(b > a for a, b in zip(times, times[1:]))
    assert times == [conversions.seconds(point.time_from_start) for point in elements.points]

    # The last time_from_start is the reported time of flight.
    tof_s = summary['time_of_flight_days'] * 86400.0
    measured('last time_from_start - time of flight [s]', times[-1] - tof_s)
    assert abs(times[-1] - tof_s) < 1e-6

    # Controls in rad, rad, 0..1.
    for point in control.points:
        pitch, yaw, throttle = point.positions
        assert -math.pi <= pitch <= math.pi and -math.pi / 2 <= yaw <= math.pi / 2
        assert 0.0 <= throttle <= 1.0

    # First and last elements match the requested orbits (SI).
    def row(point):
        return dict(zip(elements.joint_names, point.positions))

    first, last = row(elements.points[0]), row(elements.points[-1])
    rp, ra = RADIUS_M + 10000e3, RADIUS_M + 60000e3
    a0, e0 = 0.5 * (rp + ra), (ra - rp) / (ra + rp)
    assert first['a'] == pytest.approx(a0, rel=1e-12)
    assert first['e'] == pytest.approx(e0, rel=1e-12)
    assert first['p'] == pytest.approx(a0 * (1 - e0 ** 2), rel=1e-12)
    assert first['i'] == pytest.approx(math.radians(30.0), abs=1e-12)
    assert first['raan'] == pytest.approx(0.0, abs=1e-12)
    assert math.remainder(first['arg_perigee'], 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert math.remainder(first['L'] - math.radians(150.0), 2 * math.pi) == pytest.approx(
        0.0, abs=1e-12)
    assert first['mass'] == pytest.approx(1000.0)
    geo = RADIUS_M + 35793e3
    errors = {'a': abs(last['a'] / geo - 1), 'p': abs(last['p'] / geo - 1), 'e': last['e'],
              'i': last['i'], 'ex': abs(last['ex']), 'ey': abs(last['ey']),
              'ix': abs(last['ix']), 'iy': abs(last['iy'])}
    measured('final element errors (relative a, p; absolute e, i, ex, ey, ix, iy)', errors)
    assert max(errors.values()) < 1e-7
    assert last['mass'] == pytest.approx(summary['final_mass_kg'], rel=1e-6)

    # The path: inertial positions in m, consistent with the elements.
    for pose, point in zip(path.poses, elements.points):
        state = row(point)
        radius = state['p'] / (1 + state['ex'] * math.cos(state['L'])
                               + state['ey'] * math.sin(state['L']))
        position = pose.pose.position
        assert math.hypot(position.x, position.y, position.z) == pytest.approx(radius,
                                                                               rel=1e-9)
        assert pose.header.frame_id == 'earth_inertial'

    # /diagnostics carries the same status.
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and not any(
            status.name == 'lowthrust_optimiser: optimiser' and
            conversions.status_values(status).get('request_id') == 'short-1'
            for array in diagnostics for status in array.status):
        time.sleep(0.1)
    matching = [status for array in diagnostics for status in array.status
                if conversions.status_values(status).get('request_id') == 'short-1']
    assert matching and matching[-1].level == DiagnosticStatus.OK


def test_a_late_subscriber_receives_the_latched_result(node):
    from lowthrust_ros.request_client import OptimiserClient
    late = OptimiserClient(context=node.context)
    try:
        result = late.wait_for_result('short-1', timeout=10.0)
        assert result.state == 'succeeded'
        assert result.control_profile.header.frame_id == 'short-1'
        assert len(result.trajectory.poses) == result.values['samples']
    finally:
        late.close()


def test_invalid_parameters_are_refused_naming_the_parameter(node):
    client = node.client
    before = client.get(['request_id', 'revolutions', 'initial_orbit.perigee_altitude_km'])
    cases = [
        ({'initial_orbit.perigee_altitude_km': -100.0}, 'initial_orbit.perigee_altitude_km'),
        ({'initial_orbit.apogee_altitude_km': 5000.0}, 'initial_orbit.apogee_altitude_km'),
        ({'spacecraft.mass_kg': 0.0}, 'spacecraft.mass_kg'),
        ({'revolutions': 'three'}, 'revolutions'),
        ({'problem': 'teleport'}, 'problem'),
        ({'solver.max_newton_iterations': 0}, 'solver.max_newton_iterations'),
        ({'target_orbit.inclination_deg': 200.0}, 'target_orbit.inclination_deg'),
        ({'spacecraft.warp_factor': 9.0}, 'spacecraft.warp_factor'),
    ]
    for change, parameter in cases:
        values = {'revolutions': 3.0, **change, 'request_id': 'never-set'}
        started = time.monotonic()
        result = client.set_atomically(values)
        latency = time.monotonic() - started
        assert not result.successful, change
        assert parameter in result.reason, (change, result.reason)
        measured(f'refusal of {change}', f'{result.reason!r} in {latency * 1e3:.1f} ms')
    # All or nothing: not even request_id or revolutions changed.
    assert client.get(list(before)) == before

    # The stale-request pitfall: the trigger after a refused set must not solve the
    # previous request (whose id is still set) unknowingly.
    response = client.optimise()
    measured('optimise after a refused set', response.message)
    assert not response.success
    assert response.message.startswith('stale:') and 'short-1' in response.message
    assert client.status().values[0].value == 'succeeded'  # Nothing started.

    # Parameters set one at a time (as `ros2 param load` does): a refusal after the new
    # request_id keeps that request from being solved half-applied.
    assert client.set_atomically({'request_id': 'partial-1'}).successful
    assert client.set_atomically({'revolutions': 3.0}).successful
    assert not client.set_atomically({'spacecraft.mass_kg': -1.0}).successful
    response = client.optimise()
    measured('optimise after a refused one-at-a-time set', response.message)
    assert not response.success and response.message.startswith('invalid:')
    assert 'partial-1' in response.message and 'spacecraft.mass_kg' in response.message

    # rclpy's own parameters are not part of the transfer.
    assert client.set_atomically({'use_sim_time': False}).successful

    # An integer for a double parameter is taken as the double.
    assert client.set_atomically({'revolutions': 3}).successful
    assert client.get(['revolutions']) == {'revolutions': 3.0}


def get_latencies(client, request_id, seconds=2.0):
    """Time get_parameters calls at about 20 Hz for `seconds`; return them sorted [s]."""
    latencies = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        started = time.monotonic()
        values = client.get(['revolutions', 'request_id', 'solver.integrator_tolerance'])
        latencies.append(time.monotonic() - started)
        assert values['request_id'] == request_id
        time.sleep(0.05)
    return sorted(latencies)


@pytest.fixture
def idle_afterwards(node):
    """Leave the shared node idle even when a test fails mid-solve."""
    yield
    client = node.client
    values = conversions.status_values(client.status())
    if values['state'] == 'solving':
        client.cancel()
        client.wait_for_status(lambda v: v.get('state') != 'solving', 30.0)


def test_responsive_while_solving_busy_refusal_and_cancel(node, idle_afterwards):
    client = node.client
    response = client.set_atomically({**LONG, 'request_id': 'long-1'})
    assert response.successful, response.reason
    assert client.optimise().success
    wait_solving(client, 'long-1')
    # The machine is shared (2 cores): a window disturbed by other processes is measured
    # again, up to three windows in all, all reported. A reliable DDS sample lost under
    # load is sent again at the writer's next heartbeat (Fast DDS WriterTimes.heartbeat_period,
    # 3 s by default: https://docs.ros.org/en/rolling/p/fastdds/generated/
    # structeprosima_1_1fastdds_1_1rtps_1_1WriterTimes.html),
    # which once made the second of two windows 3.6 s slow at load 1.3; a node blocked
    # by its solve is slow in every window.
    windows = []
    for _ in range(3):
        latencies = get_latencies(client, 'long-1')
        windows.append((len(latencies), round(latencies[len(latencies) // 2] * 1e3, 1),
                        round(latencies[int(0.95 * len(latencies))] * 1e3, 1),
                        round(latencies[-1] * 1e3, 1)))
        if latencies[-1] < 0.1:
            break
    measured('get_parameters during a 1000-rev solve [ms] (n, median, p95, max) per window '
             f'(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)', windows)
    assert windows[-1][3] < 100.0, windows
    # Three windows of 2 s end well before the solve (15 s quiet, longer under load).
    assert conversions.status_values(client.status())['state'] == 'solving'

    started = time.monotonic()
    busy = client.optimise()
    measured('second optimise while solving', f'{busy.message!r} in '
             f'{(time.monotonic() - started) * 1e3:.1f} ms')
    assert not busy.success and busy.message.startswith('busy:')
    # Setting new parameters meanwhile is fine, and still refused as busy.
    assert client.set_atomically({**SHORT, 'request_id': 'short-2'}).successful
    assert client.optimise().message.startswith('busy:')

    started = time.monotonic()
    cancel = client.cancel()
    assert cancel.success, cancel.message
    status = client.wait_for_status(
        lambda v: v.get('request_id') == 'long-1' and v.get('state') != 'solving', 30.0)
    measured('cancel to status cancelled [s]', round(time.monotonic() - started, 3))
    assert status['state'] == 'cancelled', status
    assert not client.cancel().success  # Nothing left to cancel.

    # The queued parameters (short-2) are solved on the next trigger.
    assert client.optimise().success
    assert client.wait_for_result('short-2', 120.0).state == 'succeeded'


def test_worker_crash_is_reported_and_the_next_request_works(node, idle_afterwards):
    client = node.client
    crash_id = f'crash-{uuid.uuid4().hex[:8]}'  # a new id each run: the test can repeat
    assert client.set_atomically({**LONG, 'request_id': crash_id}).successful
    assert client.optimise().success
    pid = wait_solving(client, crash_id)['worker_pid']
    os.kill(pid, signal.SIGKILL)
    status = client.wait_for_status(
        lambda v: v.get('request_id') == crash_id and v.get('state') != 'solving', 10.0)
    assert status['state'] == 'failed' and 'crashed' in status['status_message'], status
    started = time.monotonic()
    response, result = client.request(SHORT, f'after-{crash_id}', timeout=120.0)
    measured('first short request after a worker crash (cold worker) [s]',
             round(time.monotonic() - started, 3))
    assert result is not None and result.state == 'succeeded', response.message


def test_twenty_bad_or_infeasible_requests_then_a_good_one(node):
    client = node.client
    bad = [
        {'spacecraft.mass_kg': -1.0}, {'initial_orbit.eccentricity': 0.5},
        {'target_orbit.apogee_altitude_km': 100.0}, {'revolutions': 0.0},
        {'revolutions': float('nan')}, {'solver.min_step': 0.9},
        {'central_body.radius_km': -6371.0}, {'problem': ''}, {'sample_step_deg': 0.0},
        {'initial_orbit.inclination_deg': float('inf')},
    ]
    infeasible = [
        {'revolutions': 0.01},  # Far too few revolutions: the continuation stalls.
        {'revolutions': 20.0, 'solver.time_budget_s': 0.1},
        {'revolutions': 0.01, 'solver.max_newton_iterations': 1, 'solver.initial_step': 1.0,
         'solver.min_step': 0.5},
    ]
    outcomes = []
    started = time.monotonic()
    for index in range(20):
        request_id = f'bad-{index}'
        if index % 2 == 0:
            change = bad[(index // 2) % len(bad)]
            result = client.set_atomically({**SHORT, **change, 'request_id': request_id})
            assert not result.successful, change
            trigger = client.optimise()
            assert not trigger.success and trigger.message.startswith(('stale:', 'invalid:'))
            outcomes.append('refused')
        else:
            change = infeasible[(index // 2) % len(infeasible)]
            response, result = client.request({**SHORT, **change}, request_id, 120.0)
            assert response.success, response.message
            assert result.state == 'failed', (change, result.values)
            outcomes.append(result.values.get('status'))
        assert node.process.poll() is None
    measured('20 bad/infeasible requests [s], outcomes',
             (round(time.monotonic() - started, 2), outcomes))
    started = time.monotonic()
    response, result = client.request(SHORT, 'good-after-bad', 120.0)
    measured('good short request after them (warm worker) [s]',
             round(time.monotonic() - started, 3))
    assert result is not None and result.state == 'succeeded', response.message
    assert result.control_profile.header.frame_id == 'good-after-bad'


def test_constant_thrust_fuel_optimal_transfer(node):
    """The seed fuel-optimal case (10 revolutions, 3 N): bang-bang throttle, mass in kg."""
    client = node.client
    with open(os.path.join(REPO, 'config', 'transfers', 'seed_ot_10rev.yaml')) as stream:
        values = parameters.flatten(read_yaml(stream))
    assert isinstance(values['revolutions'], int)  # The node takes it as a double.
    started = time.monotonic()
    response, result = client.request({**values, 'sample_step_deg': 2.0}, 'ot-10rev', 300.0)
    measured('fuel-optimal 10-rev request to result [s]', round(time.monotonic() - started, 2))
    assert result is not None and result.state == 'succeeded', response.message
    summary = result.values
    assert summary['problem'] == 'fuel_optimal' and summary['thrust_arc_count'] >= 1
    control, elements = result.control_profile, result.osculating_elements
    throttle = [point.positions[2] for point in control.points]
    assert min(throttle) < 0.01 and max(throttle) > 0.99 and all(
        0.0 <= value <= 1.0 for value in throttle)
    mass = [point.positions[elements.joint_names.index('mass')] for point in elements.points]
    assert mass[0] == pytest.approx(1000.0)
    assert mass[-1] == pytest.approx(summary['final_mass_kg'], rel=1e-9)
    assert all(b <= a + 1e-9 for a, b in zip(mass, mass[1:]))
    tof_s = summary['time_of_flight_days'] * 86400.0
    assert abs(conversions.seconds(control.points[-1].time_from_start) - tof_s) < 1e-6
    first = dict(zip(elements.joint_names, elements.points[0].positions))
    last = dict(zip(elements.joint_names, elements.points[-1].positions))
    assert first['i'] == pytest.approx(math.radians(48.8), abs=1e-12)
    assert first['arg_perigee'] == pytest.approx(math.radians(70.0), abs=1e-12)
    geo = RADIUS_M + 35793e3
    assert abs(last['a'] / geo - 1) < 1e-7 and last['e'] < 1e-7 and last['i'] < 1e-7


def test_sigint_exits_with_code_zero(ros_install, tmp_path):
    with optimiser_process(ros_install, str(tmp_path / 'idle.log')) as idle:
        code, seconds = idle.interrupt()
        measured('SIGINT while idle: exit code, seconds', (code, round(seconds, 3)))
        assert code == 0, idle.log()
        assert 'Traceback' not in idle.log()
    with optimiser_process(ros_install, str(tmp_path / 'busy.log')) as busy:
        assert busy.client.set_atomically({**LONG, 'request_id': 'interrupted'}).successful
        assert busy.client.optimise().success
        pid = wait_solving(busy.client, 'interrupted')['worker_pid']
        code, seconds = busy.interrupt()
        measured('SIGINT while solving: exit code, seconds', (code, round(seconds, 3)))
        assert code == 0, busy.log()
        assert 'Traceback' not in busy.log()
        with pytest.raises(ProcessLookupError):
            for _ in range(50):
                os.kill(pid, 0)  # The worker is gone too.
                time.sleep(0.1)


def test_main_job_requests_the_default_transfer_and_prints_the_summary(ros_install):  # noqa: E501
    with domain_coordinator.domain_id() as domain_id:
        env = dict(ros_install.env, ROS_DOMAIN_ID=str(domain_id))
        main_job = os.path.join(os.path.dirname(ros_install.resolve()[0]), 'main_job')
        started = time.monotonic()
        done = subprocess.run([main_job, '--once'],
                              env=env, capture_output=True, text=True, timeout=300)
    measured('main_job --once: exit code, seconds', (done.returncode,
                                                     round(time.monotonic() - started, 2)))
    assert done.returncode == 0, done.stdout + done.stderr
    summary = json.loads(done.stdout)
    assert summary['state'] == 'succeeded' and summary['converged'] is True
    assert summary['name'] == 'seed-om-20rev' and summary['revolutions'] == 20.0
    assert 'Traceback' not in done.stderr
