"""
Conversions between ROS 2 parameters / messages and lowthrust_core objects (the one seam).

- Parameters -> transfer: `transfer_dict` turns the flat dotted parameter values into the
  nested dict of the YAML schema that `lowthrust_core.parse` validates.
- Typed request -> transfer: `request_transfer` reads a request's `transfer_yaml` and
  `key=value` overrides with the core's YAML 1.2 reader, as the CLI reads a file and `--set`.
- Profile -> messages: `control_profile`, `osculating_elements` (trajectory_msgs/
  JointTrajectory) and `trajectory` (nav_msgs/Path) from a `lowthrust_core` Profile (SI).
  Values are assigned as Python lists and ints (ROS_PYTHON_CHECK_FIELDS refuses numpy).
- Status: `status` builds the diagnostic_msgs/DiagnosticStatus; `status_values` reads it
  back. Values are text: strings as they are, everything else as JSON.

Conventions of the messages (also in docs/node.md):
- JointTrajectory `header.frame_id` carries the request id; one point per sample;
  `time_from_start` is the time since departure; `positions` hold the joint values in the
  units of CONTROL_JOINTS / ELEMENT_JOINTS.
- Path `header.frame_id` is the inertial frame of the elements; pose i is sample i, position
  in m, orientation identity.
- The messages of one result share `header.stamp`, which the status repeats as
  `result_stamp` (`sec.nanosec`).
"""

import json

from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from lowthrust_core.spec import read_yaml, set_path, SpecError
from nav_msgs.msg import Path
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""QoS of the result topics, publishers and subscribers alike (a late subscriber gets the last)."""

CONTROL_JOINTS = (('pitch', 'pitch_rad', 'rad'), ('yaw', 'yaw_rad', 'rad'),
                  ('throttle', 'throttle', '1'))
"""Joints of ~/control_profile: (joint name, Profile column, unit)."""

ELEMENT_JOINTS = (('p', 'p_m', 'm'), ('ex', 'ex', '1'), ('ey', 'ey', '1'),
                  ('ix', 'ix', '1'), ('iy', 'iy', '1'), ('L', 'L_rad', 'rad'),
                  ('mass', 'mass_kg', 'kg'), ('a', 'a_m', 'm'), ('e', 'e', '1'),
                  ('i', 'i_rad', 'rad'), ('raan', 'raan_rad', 'rad'),
                  ('arg_perigee', 'arg_perigee_rad', 'rad'))
"""Joints of ~/osculating_elements: (joint name, Profile column, unit)."""

TEXT_KEYS = ('state', 'request_id', 'name', 'problem', 'status', 'message', 'stage',
             'result_stamp', 'error', 'traceback')
"""Status values that are always text (the others are JSON)."""

STATES = ('idle', 'solving', 'succeeded', 'failed', 'cancelled')
LEVELS = {'idle': DiagnosticStatus.OK, 'solving': DiagnosticStatus.OK,
          'succeeded': DiagnosticStatus.OK, 'cancelled': DiagnosticStatus.WARN,
          'failed': DiagnosticStatus.ERROR}
"""Diagnostic level of each state: a failed request is an error of that request."""


def transfer_dict(values):
    """
    Nest flat parameter values into a transfer specification (YAML schema).

    :param values: {dotted name: value} of the transfer parameters; None values are left out.
    :return: dict for `lowthrust_core.parse`.
    """
    data = {}
    for name, value in values.items():
        if value is not None:
            set_path(data, name, value)
    return data


def one_line(text):
    """Escape the line breaks of a message (a refusal is one line, whatever it echoes)."""
    return text.replace('\r', '\\r').replace('\n', '\\n')


def request_transfer(transfer_yaml, overrides, configured):
    """
    Read the transfer of a typed request, as the CLI reads a file and its `--set` values.

    :param transfer_yaml: a transfer in the YAML schema; empty: `configured`.
    :param overrides: `dotted.key=value` strings, values read as YAML 1.2.
    :param configured: the node's configured transfer dict (used when transfer_yaml is empty).
    :return: the transfer dict, not yet validated (`lowthrust_core.parse` does that).
    :raises SpecError: unreadable YAML (field ''), a malformed override (the override).
    """
    if transfer_yaml.strip():
        try:
            data = read_yaml(transfer_yaml)
        except Exception as error:  # noqa: B902 (yaml errors and recursion on deep nesting)
            first_line = str(error).strip().splitlines()[0] if str(error).strip() else ''
            raise SpecError('transfer_yaml', f'is not valid YAML: {type(error).__name__} '
                            f'{first_line}'.rstrip()) from None
    else:
        data = json.loads(json.dumps(configured))  # A deep copy.
    if not isinstance(data, dict):
        raise SpecError('transfer_yaml', f'must be a mapping, got {type(data).__name__}')
    for index, override in enumerate(overrides):
        key, sep, text = override.partition('=')
        if not sep or not key.strip():
            raise SpecError(f'overrides[{index}]',
                            f'{override!r} is not written key.path=value')
        try:
            value = read_yaml(text)
        except Exception as error:  # noqa: B902 (yaml errors)
            raise SpecError(key.strip(), f'{text!r} is not a YAML value: '
                            f'{type(error).__name__}') from None
        set_path(data, key.strip(), value)
    return data


def duration(seconds):
    """Convert a non-negative time [s] to a Duration message, rounded to the nanosecond."""
    total = int(round(float(seconds) * 1e9))
    if total < 0:
        raise ValueError(f'negative duration {seconds!r} s')
    return Duration(sec=total // 1_000_000_000, nanosec=total % 1_000_000_000)


def seconds(value):
    """Convert a Duration or Time message to seconds."""
    return value.sec + value.nanosec * 1e-9


def _joint_trajectory(profile, joints, request_id, stamp):
    msg = JointTrajectory()
    msg.header.stamp = stamp
    msg.header.frame_id = request_id
    msg.joint_names = [joint for joint, _, _ in joints]
    columns = [getattr(profile, column).tolist() for _, column, _ in joints]
    points = []
    for index, time_s in enumerate(profile.time_s.tolist()):
        point = JointTrajectoryPoint()
        point.positions = [values[index] for values in columns]
        point.time_from_start = duration(time_s)
        points.append(point)
    msg.points = points
    return msg


def control_profile(profile, request_id, stamp):
    """Build ~/control_profile: pitch [rad], yaw [rad], throttle [0..1] (CONTROL_JOINTS)."""
    return _joint_trajectory(profile, CONTROL_JOINTS, request_id, stamp)


def osculating_elements(profile, request_id, stamp):
    """Build ~/osculating_elements: elements and mass in SI (ELEMENT_JOINTS)."""
    return _joint_trajectory(profile, ELEMENT_JOINTS, request_id, stamp)


def trajectory(profile, frame_id, stamp):
    """Build ~/trajectory: the inertial positions [m] in `frame_id`, one pose per sample."""
    msg = Path()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    poses = []
    for x, y, z in profile.position_m.tolist():
        pose = PoseStamped()
        pose.header = msg.header
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = x, y, z
        pose.pose.orientation.w = 1.0
        poses.append(pose)
    msg.poses = poses
    return msg


def _text(value):
    if isinstance(value, str):
        return value
    return json.dumps(value, default=float, allow_nan=True)


def status(name, state, request_id, message, values=None):
    """
    Build the DiagnosticStatus of the optimiser.

    :param name: the status name (`<node name>: optimiser`).
    :param state: one of STATES.
    :param request_id: the request the state is about ('' when idle from start).
    :param message: a sentence for people.
    :param values: further key values (progress, summary), any JSON-encodable values.
    :return: the message; values `state` and `request_id` come first.
    """
    if state not in STATES:
        raise ValueError(f'unknown state {state!r}')
    pairs = [KeyValue(key='state', value=state), KeyValue(key='request_id', value=request_id)]
    for key, value in (values or {}).items():
        pairs.append(KeyValue(key=str(key), value=_text(value)))
    return DiagnosticStatus(level=LEVELS[state], name=name, message=message, hardware_id='',
                            values=pairs)


def status_values(msg):
    """Read the values of a status message into a dict, JSON-decoded where they are JSON."""
    values = {}
    for pair in msg.values:
        try:
            values[pair.key] = json.loads(pair.value)
        except ValueError:
            values[pair.key] = pair.value
        if pair.key in TEXT_KEYS:
            values[pair.key] = pair.value
    return values


def stamp_text(stamp):
    """Format a Time message as `sec.nanosec`, the form of the status value `result_stamp`."""
    return f'{stamp.sec}.{stamp.nanosec:09d}'
