"""
Offline tests of lowthrust_ros's seam: parameter table, conversions, worker protocol.

No DDS here: the message builders and the parameter <-> transfer conversions are checked on
known values, and the worker's request handling is run in-process. The node over DDS is
tested in test_ros_node.py.
"""

import math
import os
from types import SimpleNamespace

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
import lowthrust_core as lc
from lowthrust_core import spec as core_spec
from lowthrust_ros import conversions, parameters, workspace
from lowthrust_ros.worker import solve_request
import numpy as np
from numpy.testing import assert_allclose
import pytest
from rclpy.parameter import Parameter

pytestmark = pytest.mark.ros  # needs the ROS 2 wheels (rclpy, messages)

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PARAMS_FILE = os.path.join(REPO, 'config', 'optimiser.yaml')
SEED = os.path.join(REPO, 'config', 'transfers', 'seed_om_20rev.yaml')


def test_every_key_of_the_schema_is_a_parameter():
    names = set(parameters.BY_NAME)
    for key in core_spec.ORBIT_KEYS:
        assert f'initial_orbit.{key}' in names
        assert (f'target_orbit.{key}' in names) == (key != 'true_longitude_deg')
    for key, default in core_spec.SOLVER_DEFAULTS.items():
        assert parameters.BY_NAME[f'solver.{key}'].value_type is type(default)
    for name in ('name', 'problem', 'revolutions', 'central_body.mu_km3_s2',
                 'central_body.radius_km', 'spacecraft.mass_kg', 'spacecraft.thrust_n',
                 'spacecraft.isp_s', 'spacecraft.power_w'):
        assert parameters.BY_NAME[name].transfer
    for name in ('request_id', 'sample_step_deg', 'trajectory_frame_id'):
        assert not parameters.BY_NAME[name].transfer


def test_every_key_a_saved_spec_can_hold_is_a_transfer_parameter():
    """The core's own schema (as_dict with every optional key set) against the parameters."""
    spec = core_spec.load('config/transfers/seed_om_20rev.yaml', [
        'central_body.j2=1e-3', 'time_of_flight_days=30', 'spacecraft.power_w=2500'])

    def dotted(data, prefix=''):
        for key, value in data.items():
            if isinstance(value, dict):
                yield from dotted(value, f'{prefix}{key}.')
            else:
                yield prefix + key
    for name in dotted(spec.as_dict()):
        assert parameters.BY_NAME[name].transfer, name


@pytest.mark.parametrize('row', parameters.ALL_PARAMETERS, ids=lambda row: row.name)
def test_descriptors_state_type_unit_and_range(row):
    descriptor = row.descriptor()
    assert descriptor.name == row.name and descriptor.description
    assert descriptor.type == row.ros_type.value
    if row.value_type in (float, int) and row.name != 'solver.max_newton_iterations':
        assert '[' in descriptor.description, 'unit missing'
    limits = core_spec.SOLVER_LIMITS.get(row.name.partition('.')[2]) if row.name.startswith(
        'solver.') else None
    if limits and row.value_type is float:
        assert (descriptor.floating_point_range[0].from_value,
                descriptor.floating_point_range[0].to_value) == limits
    elif limits and row.value_type is int:
        assert (descriptor.integer_range[0].from_value,
                descriptor.integer_range[0].to_value) == limits
    elif limits:
        assert all(choice in descriptor.additional_constraints for choice in limits)


def test_params_file_values_are_typed_as_declared():
    # An integer for a double parameter stops a node at start-up: write 3.0, not 3.
    values = parameters.read_params_file(PARAMS_FILE)
    for name, value in values.items():
        assert name in parameters.BY_NAME, name
        assert type(value) is parameters.BY_NAME[name].value_type, name


def test_default_transfer_is_the_seed_case():
    defaults = parameters.defaults(PARAMS_FILE)
    transfer = conversions.transfer_dict(
        {name: value for name, value in defaults.items() if parameters.BY_NAME[name].transfer})
    assert lc.parse(transfer).as_dict() == lc.load(SEED).as_dict()
    assert defaults['sample_step_deg'] == 5.0
    assert defaults['solver.integrator_tolerance'] == core_spec.SOLVER_DEFAULTS[
        'integrator_tolerance']


def test_flatten_and_transfer_dict_are_inverse():
    nested = {'problem': 'power_limited', 'initial_orbit': {'raan_deg': 1.0},
              'solver': {'min_step': 1e-4}, 'skip': None}
    flat = parameters.flatten(nested)
    assert flat == {'problem': 'power_limited', 'initial_orbit.raan_deg': 1.0,
                    'solver.min_step': 1e-4, 'skip': None}
    del nested['skip']
    assert conversions.transfer_dict(flat) == nested


@pytest.mark.parametrize('seconds, sec, nanosec', [
    (0.0, 0, 0), (1.5, 1, 500_000_000), (0.9999999999, 1, 0),
    (356236.9368792588, 356236, 936879259)])
def test_duration_rounds_to_the_nanosecond(seconds, sec, nanosec):
    value = conversions.duration(seconds)
    assert (value.sec, value.nanosec) == (sec, nanosec)
    assert abs(conversions.seconds(value) - seconds) <= 0.5e-9 + 1e-12 * seconds


def test_duration_refuses_negative_times():
    with pytest.raises(ValueError):
        conversions.duration(-1.0)


def fake_profile(n=5):
    t = np.linspace(0.0, 1000.0, n)
    columns = {column: np.full(n, float(index)) for index, (_, column, _) in enumerate(
        conversions.CONTROL_JOINTS + conversions.ELEMENT_JOINTS)}
    columns['time_s'] = t
    return SimpleNamespace(**columns, position_m=np.column_stack([t, 2 * t, 3 * t]),
                           __len__=lambda: n)


def test_joint_trajectories_carry_joints_units_and_request_id():
    profile, stamp = fake_profile(), Time(sec=7, nanosec=8)
    control = conversions.control_profile(profile, 'req-1', stamp)
    assert list(control.joint_names) == ['pitch', 'yaw', 'throttle']
    assert control.header.frame_id == 'req-1' and control.header.stamp == stamp
    assert [list(p.positions) for p in control.points] == [[0.0, 1.0, 2.0]] * 5
    assert conversions.seconds(control.points[-1].time_from_start) == 1000.0
    elements = conversions.osculating_elements(profile, 'req-1', stamp)
    assert list(elements.joint_names) == ['p', 'ex', 'ey', 'ix', 'iy', 'L', 'mass', 'a', 'e',
                                          'i', 'raan', 'arg_perigee']
    assert list(elements.points[0].positions) == [float(i) for i in range(3, 15)]
    assert [unit for _, _, unit in conversions.ELEMENT_JOINTS] == [
        'm', '1', '1', '1', '1', 'rad', 'kg', 'm', '1', 'rad', 'rad', 'rad']


def test_path_holds_inertial_positions_in_metres():
    path = conversions.trajectory(fake_profile(), 'earth_inertial', Time(sec=3))
    assert path.header.frame_id == 'earth_inertial' and len(path.poses) == 5
    last = path.poses[-1]
    assert (last.pose.position.x, last.pose.position.y, last.pose.position.z) == (
        1000.0, 2000.0, 3000.0)
    assert last.pose.orientation.w == 1.0
    assert last.header.frame_id == 'earth_inertial' and last.header.stamp == Time(sec=3)


def test_status_values_round_trip():
    msg = conversions.status('n: optimiser', 'succeeded', 'r', 'done', {
        'tau': 1.0, 'converged': True, 'final_mass_kg': None, 'costates': [1.0, 2.0],
        'name': '123', 'result_stamp': '12.000000003'})
    assert msg.level == DiagnosticStatus.OK
    assert [pair.key for pair in msg.values][:2] == ['state', 'request_id']
    values = conversions.status_values(msg)
    assert values == {'state': 'succeeded', 'request_id': 'r', 'tau': 1.0, 'converged': True,
                      'final_mass_kg': None, 'costates': [1.0, 2.0], 'name': '123',
                      'result_stamp': '12.000000003'}
    assert conversions.status('n', 'failed', 'r', 'x').level == DiagnosticStatus.ERROR
    assert conversions.status('n', 'cancelled', 'r', 'x').level == DiagnosticStatus.WARN
    with pytest.raises(ValueError):
        conversions.status('n', 'exploded', 'r', 'x')
    assert conversions.stamp_text(Time(sec=12, nanosec=3)) == '12.000000003'


def short_transfer():
    data = lc.load(SEED).as_dict()
    data['revolutions'] = 3.0
    return data


def test_worker_request_succeeds_with_progress_and_profile():
    events = []
    done = solve_request('w-1', short_transfer(), 10.0, events.append, lambda: False)
    kind, request_id, outcome, message, summary, profile = done
    assert (kind, request_id, outcome) == ('done', 'w-1', 'succeeded'), message
    assert summary['converged'] and summary['revolutions'] == 3.0
    assert abs(len(profile) - (3 * 36 + 1)) <= 1
    assert_allclose(profile.time_s[-1], summary['time_of_flight_days'] * 86400.0, rtol=1e-12)
    assert events and all(event[:2] == ('progress', 'w-1') for event in events)
    assert {'tau', 'max_residual', 'continuation_step', 'stage', 'propagations',
            'elapsed_s'} == set(events[-1][2])
    assert events[-1][2]['tau'] == 1.0
    counts = [event[2]['propagations'] for event in events]
    assert counts == sorted(counts) and 0 < counts[-1]
    assert counts[-1] <= summary['propagations'] + summary['residual_propagations']
    assert math.isclose(float(profile.mass_kg[0]), 1000.0)


def test_worker_passes_the_solver_progress_detail_through(monkeypatch):
    """The detail of solve's progress hook reaches the events (the worker's own elapsed_s)."""
    real_solve = lc.solve
    details = []

    def solve_saying_where(spec, progress, cancel):
        def hook(tau, residual, step, stage, propagations, detail):
            details.append(detail)
            progress(tau, residual, step, stage, propagations,
                     dict(detail, revolutions=3.0 + tau, cost_name='energy_cost_m2_s3'))
        return real_solve(spec, progress=hook, cancel=cancel)

    monkeypatch.setattr(lc, 'solve', solve_saying_where)
    events = []
    done = solve_request('w-4', short_transfer(), 30.0, events.append, lambda: False)
    assert done[2] == 'succeeded', done[3]
    assert details and all(detail['elapsed_s'] >= 0.0 for detail in details)
    progress = [event[2] for event in events]
    assert len(progress) == len(details)
    assert [values['revolutions'] for values in progress] == [
        3.0 + values['tau'] for values in progress]
    assert all(values['cost_name'] == 'energy_cost_m2_s3' for values in progress)
    elapsed = [values['elapsed_s'] for values in progress]
    assert elapsed == sorted(elapsed)  # Measured by the worker from the request's start.
    assert elapsed[-1] >= details[-1]['elapsed_s'] - 1e-6


def test_worker_request_cancelled_and_failed_are_results():
    cancelled = solve_request('w-2', short_transfer(), 10.0, lambda event: None, lambda: True)
    assert cancelled[2] == 'cancelled' and cancelled[5] is None
    assert cancelled[4]['status'] == 'cancelled' and cancelled[4]['converged'] is False
    assert cancelled[4]['revolutions'] == 3.0 and cancelled[4]['propagations'] == 0
    free = dict(short_transfer(), problem='min_time', angular_range='free',
                final_longitude='free')
    del free['revolutions']  # The search picks its own start: no range was flown.
    cancelled = solve_request('w-5', free, 10.0, lambda event: None, lambda: True)
    assert cancelled[2] == 'cancelled', cancelled[3]
    assert cancelled[4]['revolutions'] is None and cancelled[4]['final_mass_kg'] is None
    broken = dict(short_transfer(), revolutions=-1.0)
    failed = solve_request('w-3', broken, 10.0, lambda event: None, lambda: False)
    assert failed[2] == 'failed' and 'revolutions' in failed[3]
    assert failed[4]['error'] == failed[3]


def make_files(root, *names):
    for name in names:
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text('')


def test_build_command_names_the_clone_of_the_workspace_as_colcon_crawls(tmp_path):
    ws = tmp_path / 'ws'
    make_files(ws, 'install/.colcon_install_layout', 'install/lowthrust_ros/share/x',
               'src/other/package.xml', 'src/other/lowthrust/package.xml',
               'src/lowthrust/package.xml', 'src/lowthrust/lowthrust_interfaces/package.xml',
               # Copies colcon does not crawl, met first in sorted order.
               'build/COLCON_IGNORE', 'build/lowthrust/package.xml',
               'build/lowthrust/lowthrust_interfaces/package.xml',
               '.hidden/lowthrust/package.xml',
               '.hidden/lowthrust/lowthrust_interfaces/package.xml')
    expected = f'cd {ws} && colcon build --base-paths src src/lowthrust/lowthrust_interfaces'
    assert workspace.build_command(str(ws / 'install' / 'lowthrust_ros')) == expected
    merged = tmp_path / 'merged'
    make_files(merged, 'install/.colcon_install_layout', 'lowthrust/package.xml',
               'lowthrust/lowthrust_interfaces/package.xml')
    assert workspace.build_command(str(merged / 'install')) == (
        f'cd {merged} && colcon build --base-paths . lowthrust/lowthrust_interfaces')
    assert workspace.build_command(str(tmp_path / 'elsewhere' / 'lowthrust_ros')) == (
        workspace.GENERIC_COMMAND)
    (ws / 'src' / 'lowthrust' / 'lowthrust_interfaces' / 'package.xml').unlink()
    assert workspace.build_command(str(ws / 'install' / 'lowthrust_ros')) == (
        workspace.GENERIC_COMMAND)


def test_parameter_types_map_to_ros_types():
    assert parameters.BY_NAME['revolutions'].ros_type == Parameter.Type.DOUBLE
    assert parameters.BY_NAME['solver.max_newton_iterations'].ros_type == (
        Parameter.Type.INTEGER)
    assert parameters.BY_NAME['problem'].ros_type == Parameter.Type.STRING


def test_request_transfer_reads_the_file_and_overrides_as_the_cli():
    with open(SEED, encoding='utf-8') as stream:
        text = stream.read()
    overrides = ['solver.residual_tolerance=1e-12', 'revolutions=3', 'spacecraft.isp_s=2e3']
    data = conversions.request_transfer(text, overrides, configured={})
    assert data['solver']['residual_tolerance'] == 1e-12  # YAML 1.2: a number, not a string.
    assert data['revolutions'] == 3 and data['spacecraft']['isp_s'] == 2000.0
    assert lc.parse(data).as_dict() == lc.load(SEED, overrides).as_dict()

    configured = lc.load(SEED).as_dict()
    changed = conversions.request_transfer('', ['revolutions=3.0'], configured)
    assert changed['revolutions'] == 3.0 and configured['revolutions'] == 20.0  # A copy.


@pytest.mark.parametrize('text, overrides, field', [
    ('revolutions: [3', (), 'transfer_yaml'),
    ('[1, 2]', (), 'transfer_yaml'),
    ('"just text"', (), 'transfer_yaml'),
    ('', ('revolutions',), 'overrides[0]'),
    ('', ('revolutions=3.0', '=3.0'), 'overrides[1]'),
    ('', ('revolutions.turns=3',), 'revolutions'),
    ('', ('name=[unclosed',), 'name'),
])
def test_request_transfer_refusals_name_the_field(text, overrides, field):
    with pytest.raises(lc.SpecError) as error:
        conversions.request_transfer(text, overrides, {'revolutions': 20.0})
    assert error.value.field == field


def test_params_files_are_read_from_the_ros_arguments():
    argv = ['optimiser', '--params-file', 'not-ros.yaml', '--ros-args', '--params-file',
            'a.yaml', '-p', 'x:=1', '--params-file', 'b.yaml', '--', '--params-file', 'c.yaml']
    assert parameters.params_files(argv) == ['a.yaml', 'b.yaml']
