"""
A client of the optimiser node, and the `request` executable built on it.

`OptimiserClient` speaks every interface of the node: the OptimiseTransfer action
(`optimise_transfer`, `send_goal`, `goal_result`, `cancel_goal`), the PlanTransfer and
ValidateTransfer services (`plan`, `validate`), and the parameters + Trigger path (sets the
transfer parameters and `request_id` all-or-nothing, triggers `~/optimise`). It collects the
latched result topics, matching them to the request: the two JointTrajectory messages by
`header.frame_id` (the request id), the Path by the shared `header.stamp` (the status value
`result_stamp`). Its executor spins in a thread of its own, so the blocking methods may be
called from the main thread. Without lowthrust_interfaces (or with `typed=False`) it speaks
the standard interfaces only: parameters, Trigger services and topics.

Usage (against a running node)::

    ros2 run lowthrust_ros request [--transfer FILE.yaml] [--set revolutions=3.0 ...]
        [--request-id ID] [--sample-step-deg DEG] [--timeout S]

sends an OptimiseTransfer goal (the transfer file's text and the `--set` values as
overrides, read by the node as the CLI reads them), prints the feedback as progress lines
on stderr and the summary JSON of the result on stdout, and exits 0 when it was solved.
"""

import argparse
from dataclasses import dataclass
import json
import math
import sys
import threading
import time
import uuid

from action_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticStatus
from lowthrust_ros import conversions, interfaces, workspace
from lowthrust_ros.conversions import LATCHED
from nav_msgs.msg import Path
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

NODE = '/lowthrust_optimiser'
TERMINAL_STATES = ('succeeded', 'failed', 'cancelled')
GOAL_STATES = {GoalStatus.STATUS_SUCCEEDED: 'succeeded', GoalStatus.STATUS_CANCELED: 'canceled',
               GoalStatus.STATUS_ABORTED: 'aborted'}
"""Names of the terminal goal states (action_msgs/GoalStatus)."""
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
    """
    Parameters, services and latched topics of one optimiser node.

    :param typed: also the typed interfaces (action, PlanTransfer, ValidateTransfer);
        default: when lowthrust_interfaces is installed.
    """

    def __init__(self, node_name=NODE, context=None, client_name=None, typed=None):
        self.node_name = node_name
        self.typed = interfaces.AVAILABLE if typed is None else typed
        if self.typed and not interfaces.AVAILABLE:
            raise RuntimeError(workspace.missing_interfaces_message())
        self.node = rclpy.create_node(client_name or f'lowthrust_client_{uuid.uuid4().hex[:8]}',
                                      context=context)
        self._parameter_client = AsyncParameterClient(self.node, node_name)
        self._optimise = self.node.create_client(Trigger, f'{node_name}/optimise')
        self._cancel = self.node.create_client(Trigger, f'{node_name}/cancel')
        self._plan = self._validate = self._action = None
        if self.typed:
            self._plan = self.node.create_client(interfaces.PlanTransfer,
                                                 f'{node_name}/plan_transfer')
            self._validate = self.node.create_client(interfaces.ValidateTransfer,
                                                     f'{node_name}/validate_transfer')
            self._action = ActionClient(self.node, interfaces.OptimiseTransfer,
                                        f'{node_name}/optimise_transfer')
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

    def _wait_in_spin_thread(self, start, timeout):
        """
        Call start() -> Future in the spin thread, wait here for that future's result.

        The *_async calls of rclpy's ActionClient race with a spin in another thread (an
        answer taken before the request is registered is dropped and the future never
        completes: github.com/ros2/rclpy/issues/1123), so they are made from the spin
        thread itself.
        """
        done = threading.Event()
        box = {}

        def run():
            try:
                future = start()
            except Exception as error:  # noqa: B902 (handed to the calling thread)
                box['error'] = error
                done.set()
                return
            future.add_done_callback(lambda f: (box.setdefault('future', f), done.set()))

        self._executor.create_task(run)
        if not done.wait(timeout):
            raise TimeoutError(f'no answer within {timeout} s')
        if 'error' in box:
            raise box['error']
        return box['future'].result()

    # Node discovery and services ---------------------------------------------------------

    def wait_for_node(self, timeout=30.0):
        """Wait until the node's services (and action server, when typed) are there."""
        deadline = time.monotonic() + timeout
        for client in (self._optimise, self._cancel, self._plan, self._validate):
            if client is None:
                continue
            if not client.wait_for_service(max(0.0, deadline - time.monotonic())):
                raise TimeoutError(f'{client.srv_name} did not appear within {timeout} s')
        if self._action is not None and not self._action.wait_for_server(
                max(0.0, deadline - time.monotonic())):
            raise TimeoutError(f'{self.node_name}/optimise_transfer did not appear')
        if not self._parameter_client.wait_for_services(max(0.0, deadline - time.monotonic())):
            raise TimeoutError(f'parameter services of {self.node_name} did not appear')

    def optimise(self, timeout=10.0):
        """Call ~/optimise; return the Trigger response (success, message)."""
        return self._wait(self._optimise.call_async(Trigger.Request()), timeout)

    def cancel(self, timeout=10.0):
        """Call ~/cancel; return the Trigger response."""
        return self._wait(self._cancel.call_async(Trigger.Request()), timeout)

    def plan(self, transfer_yaml='', overrides=(), request_id='', timeout=10.0):
        """Call ~/plan_transfer; return the response (accepted, request_id, message)."""
        request = interfaces.PlanTransfer.Request(transfer_yaml=transfer_yaml,
                                                  overrides=list(overrides),
                                                  request_id=request_id)
        return self._wait(self._plan.call_async(request), timeout)

    def validate(self, transfer_yaml='', overrides=(), request_id='', timeout=10.0):
        """Call ~/validate_transfer; return the response (valid, field, message)."""
        request = interfaces.ValidateTransfer.Request(transfer_yaml=transfer_yaml,
                                                      overrides=list(overrides),
                                                      request_id=request_id)
        return self._wait(self._validate.call_async(request), timeout)

    # Action ---------------------------------------------------------------------------------

    def send_goal(self, goal, feedback=None, timeout=10.0):
        """
        Send an OptimiseTransfer goal; return its ClientGoalHandle once the node answered.

        :param goal: OptimiseTransfer.Goal.
        :param feedback: callable(OptimiseTransfer.Feedback), called from the spin thread.
        """
        callback = None if feedback is None else (lambda msg: feedback(msg.feedback))
        return self._wait_in_spin_thread(
            lambda: self._action.send_goal_async(goal, feedback_callback=callback), timeout)

    def goal_result(self, handle, timeout=600.0):
        """Wait for the end of a goal; return (state name, OptimiseTransfer.Result)."""
        response = self._wait_in_spin_thread(handle.get_result_async, timeout)
        return GOAL_STATES.get(response.status, str(response.status)), response.result

    def cancel_goal(self, handle, timeout=10.0):
        """Ask the node to cancel a goal; return the CancelGoal response."""
        return self._wait_in_spin_thread(handle.cancel_goal_async, timeout)

    def optimise_transfer(self, goal, feedback=None, timeout=600.0):
        """Send a goal and wait for its end; return (state name, OptimiseTransfer.Result)."""
        handle = self.send_goal(goal, feedback)
        if not handle.accepted:
            raise RuntimeError('the node rejected the goal')
        return self.goal_result(handle, timeout)

    # Parameters -----------------------------------------------------------------------------

    def set_atomically(self, values, timeout=10.0):
        """Set {name: value} all-or-nothing; return the SetParametersResult."""
        params = [Parameter(name, value=value) for name, value in values.items()]
        return self._wait(self._parameter_client.set_parameters_atomically(params), timeout).result

    def get(self, names, timeout=10.0):
        """{name: value} of the node's parameters `names`."""
        names = list(names)
        response = self._wait(self._parameter_client.get_parameters(names), timeout)
        if len(response.values) != len(names):
            raise KeyError(f'not all of {names} are set on {self.node_name}')
        return {name: parameter_value_to_python(value)
                for name, value in zip(names, response.values)}

    def describe(self, names, timeout=10.0):
        """{name: ParameterDescriptor} of the node's parameters `names`."""
        response = self._wait(self._parameter_client.describe_parameters(list(names)), timeout)
        return {descriptor.name: descriptor for descriptor in response.descriptors}

    def list_parameters(self, timeout=10.0):
        """Names of all the node's parameters."""
        response = self._wait(self._parameter_client.list_parameters(), timeout)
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


def new_request_id(prefix='request'):
    """Make a fresh request id: prefix, UTC time, random suffix."""
    return f'{prefix}-{time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())}-{uuid.uuid4().hex[:6]}'


def progress_line(feedback):
    """
    Format one OptimiseTransfer feedback as a progress line.

    The search fields follow when the feedback has them (finite): the revolution count
    tried and its cost, the best so far, the flight time of a continuation in it, e.g.
    `progress: revolution_search tau 1.0000 residual 3.200e-11 elapsed 41.2 s revolutions
    81.500 final_mass_kg 1204.31 best 80.000 rev 1210.55`.
    """
    line = (f'progress: {feedback.stage or "solve"} tau {feedback.tau:.4f} residual '
            f'{feedback.max_residual:.3e} elapsed {feedback.elapsed_s:.1f} s')
    if math.isfinite(feedback.revolutions):
        line += f' revolutions {feedback.revolutions:.3f}'
    if math.isfinite(feedback.cost):
        line += f' {feedback.cost_name or "cost"} {feedback.cost:.6g}'
    if math.isfinite(feedback.best_revolutions):
        line += f' best {feedback.best_revolutions:.3f} rev'
        if math.isfinite(feedback.best_cost):
            line += f' {feedback.best_cost:.6g}'
    if math.isfinite(feedback.time_of_flight_days):
        line += f' time_of_flight_days {feedback.time_of_flight_days:.4f}'
    return line


def solve(client, goal, timeout, stream=sys.stderr):
    """
    Send an OptimiseTransfer goal, print its feedback lines to `stream`, wait for the end.

    :return: (goal state name, result summary dict from `summary_json`).
    """
    state, result = client.optimise_transfer(
        goal, lambda feedback: print(progress_line(feedback), file=stream, flush=True),
        timeout)
    return state, json.loads(result.summary_json)


def main(argv=None):
    """Entry point of `request`: solve one transfer on a running node, print the summary."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--node', default=NODE, help='node name (default %(default)s)')
    parser.add_argument('--transfer', help='transfer YAML file (lowthrust_core schema); '
                        'without it the node solves the transfer it has')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='change one transfer key, e.g. solver.residual_tolerance=1e-12 '
                        '(YAML 1.2 values, as the CLI)')
    parser.add_argument('--request-id', default='', help='request id (default: the node '
                        'makes a fresh one)')
    parser.add_argument('--sample-step-deg', type=float, default=0.0,
                        help="profile sampling [deg] (default: the node's)")
    parser.add_argument('--timeout', type=float, default=600.0, help='[s]')
    args = parser.parse_args(rclpy.utilities.remove_ros_args(argv or sys.argv)[1:])
    if not interfaces.AVAILABLE:
        print(f'request: {workspace.missing_interfaces_message()}', file=sys.stderr)
        return 2
    transfer_yaml = ''
    if args.transfer:
        try:
            with open(args.transfer, encoding='utf-8') as stream:
                transfer_yaml = stream.read()
        except (OSError, UnicodeDecodeError) as error:
            print(f'request: {args.transfer}: {error}', file=sys.stderr)
            return 2
    goal = interfaces.OptimiseTransfer.Goal(transfer_yaml=transfer_yaml, overrides=args.set,
                                            request_id=args.request_id,
                                            sample_step_deg=args.sample_step_deg)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    client = OptimiserClient(args.node)
    try:
        client.wait_for_node()
        state, values = solve(client, goal, args.timeout)
        print(json.dumps(values, indent=2))
        if state != 'succeeded':
            print(f'request: goal {state}: {values["message"]}', file=sys.stderr)
        return 0 if state == 'succeeded' else 1
    except (TimeoutError, RuntimeError) as error:
        print(f'request: {error}', file=sys.stderr)
        return 1
    finally:
        client.close()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
