"""
The main job: start the node as `ros2 run` does, request the default transfer, serve.

1. Resolve the executable exactly as `ros2 run lowthrust_ros optimiser` does
   (`get_package_prefix('lowthrust_ros')/lib/lowthrust_ros/optimiser`) and the installed
   params file (`get_package_share_directory('lowthrust_ros')/config/optimiser.yaml`), and
   start the node with `--ros-args --params-file <it>`.
2. As a client, send an OptimiseTransfer goal for the node's configured transfer (empty
   `transfer_yaml`) under a fresh request id, print the feedback as progress lines on
   stderr and the summary JSON of the result on stdout.
3. Keep the node serving until Ctrl-C (then stop it with SIGINT and exit with its code), or
   with `--once` stop it right after the first result (exit 0 only if solved and the node
   exited 0).

Needs the environment of the install (`. install/setup.bash`); `make run` does all this.
"""

import argparse
import json
import os
import signal
import subprocess
import sys

from ament_index_python.packages import get_package_prefix, get_package_share_directory
from lowthrust_ros import interfaces, PACKAGE, workspace
from lowthrust_ros.request_client import new_request_id, OptimiserClient, solve
import rclpy
from rclpy.signals import SignalHandlerOptions

STOP_TIMEOUT_S = 20.0


def executable(name='optimiser'):
    """Resolve an executable of the package through the ament index, as `ros2 run` does."""
    return os.path.join(get_package_prefix(PACKAGE), 'lib', PACKAGE, name)


def params_file():
    """Return the installed default params file."""
    return os.path.join(get_package_share_directory(PACKAGE), 'config', 'optimiser.yaml')


def stop(process):
    """SIGINT the node and wait for it; return its exit code."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
    try:
        return process.wait(STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        process.kill()
        return process.wait()


def request_default(timeout):
    """Solve the node's configured transfer by the action; return (goal state, summary)."""
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    client = OptimiserClient(context=context)
    try:
        client.wait_for_node(60.0)
        goal = interfaces.OptimiseTransfer.Goal(request_id=new_request_id('main-job'))
        return solve(client, goal, timeout)
    finally:
        client.close()
        rclpy.try_shutdown(context=context)


def main(argv=None):
    """Entry point of `main_job`."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0].strip())
    parser.add_argument('--once', action='store_true',
                        help='stop the node after the first result (for scripts)')
    parser.add_argument('--timeout', type=float, default=600.0,
                        help='longest wait for the result [s] (default %(default)s)')
    args = parser.parse_args(argv)
    if not interfaces.AVAILABLE:
        print(f'main_job: {workspace.missing_interfaces_message()}', file=sys.stderr)
        return 2
    command = [executable(), '--ros-args', '--params-file', params_file()]
    print('starting: ' + ' '.join(command), file=sys.stderr, flush=True)
    process = subprocess.Popen(command)
    try:
        state, values = request_default(args.timeout)
        print(json.dumps(values, indent=2), flush=True)
        solved = state == 'succeeded'
        if not solved:
            print(f'main_job: goal {state}: {values["message"]}', file=sys.stderr, flush=True)
        if args.once:
            code = stop(process)
            return code if (solved or code) else 1
        print('the node keeps serving; Ctrl-C to stop it', file=sys.stderr, flush=True)
        return process.wait()
    except KeyboardInterrupt:
        return stop(process)
    except (TimeoutError, RuntimeError) as error:
        print(f'main_job: {error}', file=sys.stderr)
        stop(process)
        return 1
    finally:
        if process.poll() is None:
            stop(process)


if __name__ == '__main__':
    sys.exit(main())
