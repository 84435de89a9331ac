"""
A client of the optimiser node, and the `request` executable built on it.

`OptimiserClient` sets the transfer parameters and `request_id` all-or-nothing, triggers
`~/optimise`, and collects the latched result topics, matching them to the request: the two
JointTrajectory messages by `header.frame_id` (the request id), the Path by the shared
`header.stamp` (the status value `result_stamp`). Its executor spins in a thread of its own,
so the blocking methods may be called from the main thread.

Usage (against a running node)::

    ros2 run lowthrust_ros request [--transfer FILE.yaml] [--set revolutions=3 ...]
        [--request-id ID] [--timeout S]

prints the summary JSON of the result and exits 0 when the transfer was solved.
"""

import argparse
from dataclasses import dataclass
import json
import sys
import threading
import time
import uuid

from diagnostic_msgs.msg import DiagnosticStatus
from lowthrust_ros import conversions, parameters
from nav_msgs.msg import Path
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory
import yaml

NODE = '/lowthrust_optimiser'
TERMINAL_STATES = ('succeeded', 'failed', 'cancelled')
LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Subscriber QoS of the result topics (TRANSIENT_LOCAL: receive the latest result)."""
TOPICS = (('control_profile', JointTrajectory), ('osculating_elements', JointTrajectory),
          ('trajectory', Path), ('status', DiagnosticStatus))


@dataclass
class Result:
    """
    The outcome of one request as received.

    :ivar request_id: the request.
    :ivar state: 'succeeded', 'failed' or 'cancelled'.
    :ivar message: the status message.
    :ivar values: the status values (summary on success), decoded.
    :ivar control_profile: JointTrajectory (on success).
    :ivar osculating_elements: JointTrajectory (on success).
    :ivar trajectory: Path (on success).

    """

    request_id: str
    state: str
    message: str
    values: dict
    control_profile: JointTrajectory = None
    osculating_elements: JointTrajectory = None
    trajectory: Path = None


class OptimiserClient:
    """Parameters, services and latched topics of one optimiser node."""

    def __init__(self, node_name=NODE, context=None, client_name=None):
        self.node_name = node_name
        self.node = rclpy.create_node(client_name or f'lowthrust_client_{uuid.uuid4().hex[:8]}',
                                      context=context)
        self._parameters = AsyncParameterClient(self.node, node_name)
        self._optimise = self.node.create_client(Trigger, f'{node_name}/optimise')
        self._cancel = self.node.create_client(Trigger, f'{node_name}/cancel')
        self._condition = threading.Condition()
        self.latest = {}
        self.statuses = []
        for topic, kind in TOPICS:
            self.node.create_subscription(kind, f'{node_name}/{topic}',
                                          self._receiver(topic), LATCHED)
        self._executor = SingleThreadedExecutor(context=context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._executor.spin, daemon=True)
        self._thread.start()

    def _receiver(self, topic):
        def receive(msg):
            with self._condition:
                self.latest[topic] = msg
                if topic == 'status':
                    self.statuses.append(msg)
                self._condition.notify_all()
        return receive

    def close(self):
        """Stop spinning and destroy the client node."""
        self._executor.shutdown()
        self._thread.join(5.0)
        self.node.destroy_node()

    @staticmethod
    def _wait(future, timeout):
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())
        if not done.wait(timeout):
            raise TimeoutError(f'no answer within {timeout} s')
        return future.result()

    # Node discovery and services ---------------------------------------------------------

    def wait_for_node(self, timeout=30.0):
        """Wait until the node's parameter and Trigger services are there."""
        deadline = time.monotonic() + timeout
        for client in (self._optimise, self._cancel):
            if not client.wait_for_service(max(0.0, deadline - time.monotonic())):
                raise TimeoutError(f'{client.srv_name} did not appear within {timeout} s')
        if not self._parameters.wait_for_services(max(0.0, deadline - time.monotonic())):
            raise TimeoutError(f'parameter services of {self.node_name} did not appear')

    def optimise(self, timeout=10.0):
        """Call ~/optimise; return the Trigger response (success, message)."""
        return self._wait(self._optimise.call_async(Trigger.Request()), timeout)

    def cancel(self, timeout=10.0):
        """Call ~/cancel; return the Trigger response."""
        return self._wait(self._cancel.call_async(Trigger.Request()), timeout)

    # Parameters -----------------------------------------------------------------------------

    def set_atomically(self, values, timeout=10.0):
        """Set {name: value} all-or-nothing; return the SetParametersResult."""
        params = [Parameter(name, value=value) for name, value in values.items()]
        return self._wait(self._parameters.set_parameters_atomically(params), timeout).result

    def get(self, names, timeout=10.0):
        """{name: value} of the node's parameters `names`."""
        names = list(names)
        response = self._wait(self._parameters.get_parameters(names), timeout)
        if len(response.values) != len(names):
            raise KeyError(f'not all of {names} are set on {self.node_name}')
        return {name: parameter_value_to_python(value)
                for name, value in zip(names, response.values)}

    def describe(self, names, timeout=10.0):
        """{name: ParameterDescriptor} of the node's parameters `names`."""
        response = self._wait(self._parameters.describe_parameters(list(names)), timeout)
        return {descriptor.name: descriptor for descriptor in response.descriptors}

    def list_parameters(self, timeout=10.0):
        """Names of all the node's parameters."""
        response = self._wait(self._parameters.list_parameters(), timeout)
        return list(response.result.names)

    # Results --------------------------------------------------------------------------------

    def status(self):
        """Return the latest status message (None before the first)."""
        with self._condition:
            return self.latest.get('status')

    def wait_for_status(self, predicate, timeout):
        """
        Wait for a status message (since the client started) for which predicate is true.

        :param predicate: callable(values dict) -> bool; the values are the decoded status
            values plus `status_message` (the DiagnosticStatus message).
        :param timeout: [s].
        :return: the values of the first matching status.
        :raises: TimeoutError.
        """
        deadline = time.monotonic() + timeout
        seen = 0
        with self._condition:
            while True:
                for msg in self.statuses[seen:]:
                    values = conversions.status_values(msg)
                    values['status_message'] = msg.message
                    if predicate(values):
                        return values
                seen = len(self.statuses)
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise TimeoutError(f'no such status within {timeout} s')
                self._condition.wait(remaining)

    def wait_for_result(self, request_id, timeout=120.0):
        """Wait for the end of request `request_id`; on success also for its three results."""
        deadline = time.monotonic() + timeout
        values = self.wait_for_status(
            lambda v: v.get('request_id') == request_id and v.get('state') in TERMINAL_STATES,
            timeout)
        result = Result(request_id, values['state'], values['status_message'], values)
        if result.state != 'succeeded':
            return result
        stamp = values['result_stamp']

        def matches(topic, msg):
            if conversions.stamp_text(msg.header.stamp) != stamp:
                return False
            return topic == 'trajectory' or msg.header.frame_id == request_id

        with self._condition:
            while not all(topic in self.latest and matches(topic, self.latest[topic])
                          for topic, _ in TOPICS[:3]):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise TimeoutError(f'the results of {request_id!r} did not all arrive')
                self._condition.wait(remaining)
            result.control_profile = self.latest['control_profile']
            result.osculating_elements = self.latest['osculating_elements']
            result.trajectory = self.latest['trajectory']
        return result

    def request(self, values, request_id, timeout=600.0):
        """
        Set `values` and `request_id` atomically, trigger ~/optimise, wait for the result.

        :return: (Trigger response, Result or None when the request was refused).
        """
        result = self.set_atomically({**values, 'request_id': request_id})
        if not result.successful:
            response = Trigger.Response(success=False, message=f'invalid: {result.reason}')
            return response, None
        response = self.optimise()
        if not response.success:
            return response, None
        return response, self.wait_for_result(request_id, timeout)


def summary(result):
    """Return the summary JSON of a result: the status values and the request id."""
    values = {key: value for key, value in result.values.items()
              if key not in ('worker_pid', 'status_message')}
    values['state'] = result.state
    values['request_id'] = result.request_id
    return values


def transfer_values(path=None, settings=()):
    """Read flat parameter values from a transfer YAML file and `key=value` settings."""
    values = {}
    if path:
        with open(path, encoding='utf-8') as stream:
            values.update(parameters.flatten(yaml.safe_load(stream) or {}))
    for setting in settings:
        key, sep, text = setting.partition('=')
        if not sep:
            raise SystemExit(f'--set takes key=value, got {setting!r}')
        values[key.strip()] = yaml.safe_load(text)
    return values


def new_request_id(prefix='request'):
    """Make a fresh request id: prefix, UTC time, random suffix."""
    return f'{prefix}-{time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())}-{uuid.uuid4().hex[:6]}'


def main(argv=None):
    """Entry point of `request`: solve one transfer on a running node, print the summary."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--node', default=NODE, help='node name (default %(default)s)')
    parser.add_argument('--transfer', help='transfer YAML file (lowthrust_core schema); '
                        'without it the node solves the transfer it has')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='set one transfer parameter, e.g. revolutions=3.0')
    parser.add_argument('--request-id', help='request id (default: a fresh one)')
    parser.add_argument('--timeout', type=float, default=600.0, help='[s]')
    args = parser.parse_args(rclpy.utilities.remove_ros_args(argv or sys.argv)[1:])
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    client = OptimiserClient(args.node)
    try:
        client.wait_for_node()
        response, result = client.request(transfer_values(args.transfer, args.set),
                                          args.request_id or new_request_id(), args.timeout)
        if result is None:
            print(f'refused: {response.message}', file=sys.stderr)
            return 1
        print(json.dumps(summary(result), indent=2))
        return 0 if result.state == 'succeeded' else 1
    except TimeoutError as error:
        print(f'request: {error}', file=sys.stderr)
        return 1
    finally:
        client.close()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
