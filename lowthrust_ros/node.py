"""
The `lowthrust_optimiser` node: transfer requests in, optimal profiles out, latched.

Run it (Jazzy), then poke it::

    ros2 run lowthrust_ros optimiser --ros-args --params-file \
        $(ros2 pkg prefix lowthrust_ros)/share/lowthrust_ros/config/optimiser.yaml
    ros2 param set /lowthrust_optimiser request_id demo-2
    ros2 service call /lowthrust_optimiser/optimise std_srvs/srv/Trigger
    ros2 topic echo --qos-durability transient_local --qos-reliability reliable \
        /lowthrust_optimiser/status
    ros2 action send_goal /lowthrust_optimiser/optimise_transfer \
        lowthrust_interfaces/action/OptimiseTransfer "{overrides: [revolutions=3.0]}" --feedback

Requests: the typed interfaces (docs/ros-interfaces.md) `~/optimise_transfer` (action),
`~/plan_transfer` and `~/validate_transfer` carry the transfer in the request; the
parameters + `~/optimise` Trigger path solves the node's configured transfer. One solve at
a time: a request while one runs is refused at once, naming the running request. Without
the package lowthrust_interfaces the node serves all but the typed interfaces and says so
once at start-up, with the command that builds the package (`workspace`).

Concurrency: everything ROS runs in one SingleThreadedExecutor thread. The solve runs in a
separate worker process (`worker.SolverWorker`); requests only hand it the transfer and
answer at once. A timer on the executor thread collects the worker's progress and result
events and publishes them, so no callback ever waits for the solver and parameter
services, `~/cancel` and status stay responsive during a long solve. The action's execute
callback is a coroutine awaiting the job's future, which that timer completes.
"""

from collections import OrderedDict
from dataclasses import dataclass
import json
import signal
import sys
import threading
import time
import traceback
import uuid

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import lowthrust_core as lc
from lowthrust_ros import conversions, interfaces, parameters, workspace
from lowthrust_ros.conversions import LATCHED
from lowthrust_ros.worker import SolverWorker
from nav_msgs.msg import Path
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.action import ActionServer, CancelResponse
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

NODE_NAME = 'lowthrust_optimiser'
SPIN_TIMEOUT_S = 0.1
"""Longest wait of one spin_once, hence of the reaction to SIGINT [s]."""
POLL_PERIOD_S = 0.05
"""Period of the timer that collects worker events [s]."""
DIAGNOSTICS_PERIOD_S = 1.0
"""Period of the /diagnostics heartbeat [s]."""
CANCEL_GRACE_S = 10.0
"""A cancelled solve that has not stopped after this long gets its worker restarted [s]."""
IDLE_RESTART_PERIOD_S = 5.0
"""An idle worker that died is restarted at most this often [s]."""
SOLVED_IDS_KEPT = 10000
"""How many request ids are remembered to refuse stale requests."""


@dataclass
class Job:
    """
    The solve in progress.

    :ivar goal: the ServerGoalHandle of an action goal (feedback goes to it), else None.
    :ivar finished: Future that `_finish` completes with the goal's result, else None.

    """

    request_id: str
    started: float
    sample_step_deg: float
    cancel_requested: float = None
    goal: object = None
    finished: Future = None


class Refusal(Exception):
    """A request that is not solved; `status` is busy or invalid, `field` the wrong key."""

    def __init__(self, status, field, message):
        message = conversions.one_line(message)
        super().__init__(message)
        self.status = status
        self.field = field
        self.message = message


class OptimiserNode(Node):
    """Serve optimal low-thrust transfers: parameters in, latched profiles and status out."""

    def _warn_unknown_keys(self, params_files):
        """
        Log the params-file keys that match no parameter (rclpy drops them silently).

        A misspelt key (`spacecraft.thrust` for `spacecraft.thrust_n`) would otherwise leave
        the default in force without a word.
        """
        unknown = set()
        for path in params_files:
            unknown.update(name for name in parameters.read_params_file(path)
                           if not self.has_parameter(name)
                           and not name.startswith('qos_overrides.'))
        if unknown:
            self.get_logger().warning('params file keys that match no parameter were '
                                      'ignored: ' + ', '.join(sorted(unknown)))

    def __init__(self, params_files=(), **kwargs):
        """
        Declare the parameters, start the worker, create the interfaces.

        :param params_files: the `--params-file` paths the node was started with (checked
            for keys that match no parameter).
        """
        super().__init__(NODE_NAME, **kwargs)
        self._declared = parameters.declare(self, parameters.defaults())
        self._warn_unknown_keys(params_files)
        self._refused_since_id = None
        self.add_on_set_parameters_callback(self._validate)
        self._control_pub = self.create_publisher(JointTrajectory, '~/control_profile',
                                                  LATCHED)
        self._elements_pub = self.create_publisher(JointTrajectory, '~/osculating_elements',
                                                   LATCHED)
        self._path_pub = self.create_publisher(Path, '~/trajectory', LATCHED)
        self._status_pub = self.create_publisher(DiagnosticStatus, '~/status', LATCHED)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._status_name = f'{self.get_name()}: optimiser'
        self._status = conversions.status(self._status_name, 'idle', '', 'starting')
        self._job = None
        self._next_idle_restart = 0.0
        self._solved = OrderedDict()
        self._worker = SolverWorker()
        self._worker.start()
        self.create_service(Trigger, '~/optimise', self._on_optimise)
        self.create_service(Trigger, '~/cancel', self._on_cancel)
        if interfaces.AVAILABLE:
            self.create_service(interfaces.PlanTransfer, '~/plan_transfer', self._on_plan)
            self.create_service(interfaces.ValidateTransfer, '~/validate_transfer',
                                self._on_validate)
            self._action = ActionServer(self, interfaces.OptimiseTransfer, '~/optimise_transfer',
                                        self._execute_goal,
                                        cancel_callback=self._on_cancel_goal)
        else:
            self.get_logger().warning(workspace.missing_interfaces_message())
        self.create_timer(POLL_PERIOD_S, self._poll_worker)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)
        problem = self._check_transfer()
        self._publish_status('idle', '', 'ready' if problem is None else
                             f'ready, but the configured transfer is invalid: {problem}')
        if problem is not None:
            self.get_logger().error(f'the configured transfer is invalid: {problem}')

    # Parameters ---------------------------------------------------------------------------

    def set_parameters_atomically(self, parameter_list):
        """
        Set parameters all-or-nothing (the service of the same name calls this).

        Before rclpy's own checks: an integer for a double parameter is taken as that
        double (so `ros2 param set ... revolutions 3` works), and any other type mismatch or
        unknown name is refused with a reason that names the parameter. A refusal is
        remembered until `request_id` is set again: `~/optimise` refuses meanwhile, so a
        request whose parameters were only partly applied (`ros2 param load` sets them one
        at a time) is not solved.
        """
        coerced = []
        for parameter in parameter_list:
            row = parameters.BY_NAME.get(parameter.name)
            if row is not None and row.value_type is float and (
                    parameter.type_ == Parameter.Type.INTEGER):
                parameter = Parameter(parameter.name, Parameter.Type.DOUBLE,
                                      float(parameter.value))
            coerced.append(parameter)
        result = self._checked_set(coerced)
        if not result.successful:
            result.reason = conversions.one_line(result.reason)
            self._refused_since_id = result.reason
        elif any(parameter.name == 'request_id' for parameter in coerced):
            self._refused_since_id = None
        return result

    def _checked_set(self, parameter_list):
        for parameter in parameter_list:
            if not self.has_parameter(parameter.name):
                return SetParametersResult(
                    successful=False, reason=f'{parameter.name}: not a parameter of this node')
            row = parameters.BY_NAME.get(parameter.name)
            if row is not None and parameter.type_ != row.ros_type:
                return SetParametersResult(
                    successful=False,
                    reason=f'{parameter.name}: must be of type {row.ros_type.name.lower()}'
                           f', got {parameter.type_.name.lower()} {parameter.value!r}')
        return super().set_parameters_atomically(parameter_list)

    def _transfer(self, changes=()):
        """Return the transfer dict the parameters describe, with the Parameters `changes`."""
        values = {name: self.get_parameter(name).value for name in self._declared
                  if parameters.BY_NAME[name].transfer}
        for parameter in changes:
            row = parameters.BY_NAME.get(parameter.name)  # None for use_sim_time, ...
            if row is not None and row.transfer:
                values[parameter.name] = parameter.value
        return conversions.transfer_dict(values)

    def _validate(self, changes):
        """On-set callback: refuse a set that would make the transfer invalid, naming why."""
        try:
            lc.parse(self._transfer(changes))
        except lc.SpecError as error:
            return SetParametersResult(successful=False,
                                       reason=f'{error.field}: {error.reason}')
        return SetParametersResult(successful=True)

    def _check_transfer(self):
        try:
            lc.parse(self._transfer())
        except lc.SpecError as error:
            return f'{error.field}: {error.reason}'
        return None

    # Requests -----------------------------------------------------------------------------

    def _busy_message(self):
        return (f'busy: solving request {self._job.request_id!r} for '
                f'{time.monotonic() - self._job.started:.1f} s; cancel it or wait for '
                'its result')

    def _typed_request(self, request, sample_step_deg=0.0):
        """
        Check a typed request (transfer_yaml, overrides, request_id) and its sampling.

        :return: (request id, validated transfer dict, sample step [deg]).
        :raises Refusal: status invalid, naming the field.
        """
        request_id = request.request_id or (
            f'{NODE_NAME}-{time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())}'
            f'-{uuid.uuid4().hex[:6]}')
        if request_id in self._solved:
            raise Refusal('invalid', 'request_id',
                          f'invalid: request_id: {request_id!r} was already used '
                          f'({self._solved[request_id]}); give a new one or leave it empty')
        try:
            data = conversions.request_transfer(request.transfer_yaml, request.overrides,
                                                self._transfer())
            transfer = lc.parse(data).as_dict()
        except lc.SpecError as error:
            raise Refusal('invalid', error.field,
                          f'invalid: {error.field}: {error.reason}') from None
        except Exception as error:  # noqa: B902 (a reader defect must not end the node)
            self.get_logger().error('reading a request failed:\n' + traceback.format_exc())
            raise Refusal('invalid', '', f'invalid: the transfer could not be read '
                          f'({type(error).__name__}: {error})') from None
        step = sample_step_deg or self.get_parameter('sample_step_deg').value
        low, high = parameters.SAMPLE_STEP_RANGE_DEG
        if not low <= step <= high:
            raise Refusal('invalid', 'sample_step_deg',
                          f'invalid: sample_step_deg: must be in [{low:g}, {high:g}] deg (0: '
                          f"the node's default), got {step!r}")
        return request_id, transfer, step

    def _startable(self, request, sample_step_deg=0.0):
        """Check that no solve runs, then the request (`_typed_request`); raise Refusal."""
        if self._job is not None:
            raise Refusal('busy', '', self._busy_message())
        return self._typed_request(request, sample_step_deg)

    def _start(self, request_id, transfer, step_deg, goal=None):
        """Hand a validated transfer to the worker; return the new Job."""
        self._remember(request_id, 'solving')
        if not self._worker.alive:
            self._worker.restart()
        self._worker.submit(request_id, transfer, step_deg)
        self._job = Job(request_id, time.monotonic(), step_deg, goal=goal,
                        finished=None if goal is None else Future())
        self._publish_status('solving', request_id, 'solving', {'elapsed_s': 0.0})
        self.get_logger().info(f'request {request_id!r} accepted')
        return self._job

    def _on_optimise(self, request, response):
        """Start solving the transfer the parameters describe, or say why not (at once)."""
        del request
        response.success = False
        if self._job is not None:
            response.message = self._busy_message()
            return response
        request_id = self.get_parameter('request_id').value
        if not request_id:
            response.message = ('invalid: request_id is empty; set it together with the '
                                'transfer parameters')
            return response
        if request_id in self._solved:
            response.message = (f'stale: request_id {request_id!r} was already solved '
                                f'({self._solved[request_id]}); set the transfer parameters '
                                'together with a new request_id (set_parameters_atomically)')
            return response
        if self._refused_since_id is not None:
            response.message = (f'invalid: a parameter set was refused after request_id '
                                f'{request_id!r} was set ({self._refused_since_id}); set the '
                                'transfer parameters again with a new request_id')
            return response
        try:
            spec = lc.parse(self._transfer())
        except lc.SpecError as error:
            response.message = f'invalid: {error.field}: {error.reason}'
            return response
        step_deg = self.get_parameter('sample_step_deg').value
        transfer = spec.as_dict()
        self._start(request_id, transfer, step_deg)
        response.success = True
        response.message = json.dumps({'request_id': request_id, 'transfer': transfer,
                                       'sample_step_deg': step_deg})
        return response

    def _on_plan(self, request, response):
        """PlanTransfer: validate and start the solve, answer at once (results latched)."""
        try:
            request_id, transfer, step = self._startable(request)
        except Refusal as refusal:
            response.accepted = False
            response.request_id = request.request_id
            response.message = refusal.message
            return response
        self._start(request_id, transfer, step)
        response.accepted = True
        response.request_id = request_id
        response.message = (f'solving {transfer["problem"]} transfer {transfer["name"]!r} '
                            f'({transfer["revolutions"]:g} rev); results on the latched topics '
                            f'under request id {request_id!r}')
        return response

    def _on_validate(self, request, response):
        """ValidateTransfer: check the request as PlanTransfer would, without solving."""
        try:
            _, transfer, _ = self._typed_request(request)
        except Refusal as refusal:
            response.valid = False
            response.field = refusal.field
            response.message = refusal.message
            return response
        response.valid = True
        response.field = ''
        response.message = (f'valid: {transfer["problem"]} transfer {transfer["name"]!r}, '
                            f'{transfer["revolutions"]:g} rev')
        return response

    async def _execute_goal(self, goal):
        """
        OptimiseTransfer: solve the goal's transfer, feedback at each continuation step.

        A goal that cannot start (another solve runs, or the request is invalid) is aborted
        at once with status busy or invalid. Otherwise the coroutine waits for the job's
        future, which `_finish` completes, and ends the goal succeeded, canceled (cancel
        requested through the action) or aborted.
        """
        try:
            request_id, transfer, step = self._startable(goal.request,
                                                         goal.request.sample_step_deg)
        except Refusal as refusal:
            goal.abort()
            self.get_logger().warning(f'goal refused: {refusal.message}')
            return interfaces.result(goal.request.request_id, refusal.status, refusal.message,
                                     {})
        job = self._start(request_id, transfer, step, goal)
        outcome, result = await job.finished
        if outcome == 'succeeded':
            goal.succeed()
        elif outcome == 'cancelled' and goal.is_cancel_requested:
            goal.canceled()
        else:
            goal.abort()
        return result

    def _on_cancel_goal(self, goal):
        """Accept the cancel of the running goal (the solve stops within about 0.1 s)."""
        if self._job is None or self._job.goal is None or (
                bytes(self._job.goal.goal_id.uuid) != bytes(goal.goal_id.uuid)):
            return CancelResponse.REJECT
        self._cancel_job()
        return CancelResponse.ACCEPT

    def _cancel_job(self):
        if self._job.cancel_requested is None:
            self._job.cancel_requested = time.monotonic()
            self._worker.cancel()

    def _on_cancel(self, request, response):
        """Stop the running solve; the status turns to cancelled when it has stopped."""
        del request
        if self._job is None:
            response.success = False
            response.message = 'idle: no solve is running'
            return response
        self._cancel_job()
        response.success = True
        response.message = f'cancelling request {self._job.request_id!r}'
        return response

    def _remember(self, request_id, state):
        self._solved[request_id] = state
        self._solved.move_to_end(request_id)
        while len(self._solved) > SOLVED_IDS_KEPT:
            self._solved.popitem(last=False)

    # Worker events --------------------------------------------------------------------------

    def _poll_worker(self):
        """Timer callback: publish what the worker sent; detect a dead or stuck worker."""
        try:
            self._handle_worker()
        except Exception:  # noqa: B902 (a bug here must not take the node down)
            self.get_logger().error('handling the worker failed:\n' + traceback.format_exc())
            if self._job is not None:
                self._worker.restart()
                self._finish(self._job.request_id, 'failed',
                             'internal error while handling the result (see the node log)',
                             {}, None, status='error')

    def _handle_worker(self):
        for event in self._worker.poll():
            kind, *payload = event
            if kind == 'ready':
                self.get_logger().info(f'solver worker ready (pid {payload[0]})')
            elif kind == 'progress' and self._job and payload[0] == self._job.request_id:
                self._publish_status('solving', payload[0], 'solving', payload[1])
                if self._job.goal is not None:
                    self._job.goal.publish_feedback(interfaces.feedback(payload[1]))
            elif kind == 'done' and self._job and payload[0] == self._job.request_id:
                self._finish(*payload)
        job = self._job
        if not self._worker.alive and (job or time.monotonic() > self._next_idle_restart):
            self._next_idle_restart = time.monotonic() + IDLE_RESTART_PERIOD_S
            code = self._worker.exitcode
            self.get_logger().error(f'solver worker died (exit code {code}); restarting it')
            self._worker.restart()
            if job is not None:
                outcome = 'cancelled' if job.cancel_requested else 'failed'
                self._finish(job.request_id, outcome,
                             f'solver worker crashed (exit code {code}); it was restarted',
                             {}, None, status='crashed')
        elif job and job.cancel_requested and (
                time.monotonic() - job.cancel_requested > CANCEL_GRACE_S):
            self._worker.restart()
            self._finish(job.request_id, 'cancelled',
                         f'the solve did not stop within {CANCEL_GRACE_S:g} s of the cancel; '
                         'its worker was restarted', {}, None, status='cancelled')

    def _finish(self, request_id, outcome, message, summary, profile, status=None):
        """
        Publish the end of the current job: the results on success, then the status.

        :param outcome: succeeded, failed or cancelled.
        :param summary: the solver's summary (empty when the solve did not return).
        :param status: the status of the action result when the summary has none.
        """
        job, self._job = self._job, None
        elapsed = time.monotonic() - job.started
        if outcome == 'failed' and job.cancel_requested is not None:
            # Stopped by the cancel, whatever the solver made of the interrupted propagation.
            outcome = 'cancelled'
        self._remember(request_id, outcome)
        values = {'elapsed_s': elapsed, **summary}
        control = elements = None
        if outcome == 'succeeded':
            stamp = self.get_clock().now().to_msg()
            control = conversions.control_profile(profile, request_id, stamp)
            elements = conversions.osculating_elements(profile, request_id, stamp)
            self._control_pub.publish(control)
            self._elements_pub.publish(elements)
            self._path_pub.publish(conversions.trajectory(
                profile, self.get_parameter('trajectory_frame_id').value, stamp))
            values.update({'result_stamp': conversions.stamp_text(stamp),
                           'samples': len(profile), 'sample_step_deg': job.sample_step_deg})
        self._publish_status(outcome, request_id, message, values)
        if job.finished is not None:
            status = summary.get('status') or status or (
                'error' if 'error' in summary else outcome)
            job.finished.set_result((outcome, interfaces.result(
                request_id, status, message, {'state': outcome, **values}, control,
                elements)))
        text = f'request {request_id!r} {outcome} after {elapsed:.2f} s: {message}'
        if outcome == 'succeeded':
            self.get_logger().info(text)
        else:
            self.get_logger().warning(text)

    # Status ---------------------------------------------------------------------------------

    def _publish_status(self, state, request_id, message, values=None):
        values = dict(values or {})
        values['worker_pid'] = self._worker.pid
        if self._job is not None and 'elapsed_s' not in values:
            values['elapsed_s'] = time.monotonic() - self._job.started
        self._status = conversions.status(self._status_name, state, request_id, message,
                                          values)
        self._status_pub.publish(self._status)
        self._publish_diagnostics()

    def _publish_diagnostics(self):
        array = DiagnosticArray(status=[self._status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics_pub.publish(array)

    def close(self):
        """Stop the worker process (before destroy_node)."""
        self._worker.stop()


def main(args=None, stop=None):
    """
    Run the node until SIGINT or SIGTERM (exit code 0); `entry.optimiser` calls this.

    Signals: rclpy's own handlers are not installed. They trigger the executor's guard
    condition from a thread of their own and raise KeyboardInterrupt anywhere, which raced
    with the shutdown (a segfault was seen when SIGINT came right after start-up). Here a
    Python handler only sets a flag (also replacing a SIGINT disposition of "ignore" that a
    background job of a script inherits); the spin loop sees it within SPIN_TIMEOUT_S, then
    everything is shut down in order: executor, worker, node, context.

    :param args: command line arguments (ROS arguments), sys.argv when None.
    :param stop: a threading.Event whose setting stops the node; when None, SIGINT and
        SIGTERM handlers that set a new one are installed here.
    :return: the exit code: 0, or 2 when the parameters given at start-up are invalid.
    """
    if stop is None:
        stop = threading.Event()
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, lambda *_: stop.set())
    if stop.is_set():
        return 0
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    executor = SingleThreadedExecutor()
    node = None
    code = 0
    try:
        node = OptimiserNode(parameters.params_files(sys.argv if args is None else args))
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (InvalidParameterTypeException, InvalidParameterValueException,
            ParameterException) as error:
        print(f'{NODE_NAME}: invalid parameters: {error}', file=sys.stderr)
        code = 2
    finally:
        executor.shutdown()
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
