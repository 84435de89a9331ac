"""
Fixtures of the ROS 2 integration tests: a colcon-built workspace, nodes, clients.

- `ros_install` (session, conftest.py): builds both packages (lowthrust_interfaces,
  lowthrust_ros) with colcon into a temporary workspace once (scripts/build.sh, as `make
  run` does), gives the environment that sourcing its `install/setup.bash` gives, and makes
  the generated interfaces importable in the test process (`RosInstall.import_interfaces`).
- `OptimiserProcess`: the `optimiser` executable resolved through the ament index exactly
  as `ros2 run lowthrust_ros optimiser` does, started as a subprocess with the installed
  params file, in a domain id of its own (ros-domain-coordinator), with localhost
  discovery and ROS_PYTHON_CHECK_FIELDS=1; `client` is an OptimiserClient in an
  rclpy.Context of the test process bound to the same domain (`typed=False`: the standard
  interfaces only, for a node built without lowthrust_interfaces).
"""

import contextlib
import ctypes
import glob
import os
import signal
import subprocess
import sys
import time

import domain_coordinator
from lowthrust_ros import PACKAGE
import pytest
import rclpy
from rclpy.signals import SignalHandlerOptions

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROS_ENV = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_PYTHON_CHECK_FIELDS': '1'}


@contextlib.contextmanager
def environment(values):
    """Set os.environ values for the duration of the block."""
    saved = {key: os.environ.get(key) for key in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


class RosInstall:
    """A colcon workspace with the package installed, and the environment of its setup."""

    def __init__(self, root):
        self.root = root
        self.install = os.path.join(root, 'install')
        self.env = None

    def build(self):
        """Build both packages into the workspace with scripts/build.sh (raises on failure)."""
        command = ['bash', os.path.join(REPO, 'scripts', 'build.sh'), self.root]
        done = subprocess.run(command, cwd=self.root, capture_output=True, text=True,
                              timeout=900, env=dict(os.environ, PYTHON=sys.executable))
        assert done.returncode == 0, done.stdout + done.stderr
        self.source_setup(os.environ)

    def source_setup(self, base_env):
        """Take the environment that sourcing install/setup.bash on top of base_env gives."""
        setup = os.path.join(self.install, 'setup.bash')
        dump = subprocess.run(['bash', '-c', f'. "{setup}" && env -0'], capture_output=True,
                              check=True, timeout=60, env=base_env)
        self.env = dict(item.split('=', 1) for item in dump.stdout.decode().split('\0')
                        if '=' in item)
        self.env.update(ROS_ENV)

    def import_interfaces(self):
        """
        Make lowthrust_interfaces importable here, as sourcing install/setup.bash would.

        The test process started before the build, so its sys.path and its dynamic loader
        path lack the install: the Python package is put on sys.path, and the generated
        libraries are loaded by path (global symbols) so that the Python extensions find
        them by name; LD_LIBRARY_PATH is set for the type support that rosidl looks up at
        run time.
        """
        prefix = os.path.join(self.install, 'lowthrust_interfaces')
        sys.path.insert(0, glob.glob(os.path.join(prefix, 'lib', 'python3*',
                                                  'site-packages'))[0])
        library_dir = os.path.join(prefix, 'lib')
        os.environ['LD_LIBRARY_PATH'] = os.pathsep.join(
            filter(None, [library_dir, os.environ.get('LD_LIBRARY_PATH')]))
        pending = sorted(glob.glob(os.path.join(library_dir, 'lib*.so')))
        while pending:  # In dependency order, by retrying those whose dependencies are missing.
            failed = []
            for path in pending:
                try:
                    ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
                except OSError:
                    failed.append(path)
            assert len(failed) < len(pending), f'cannot load {failed}'
            pending = failed

    def resolve(self):
        """Resolve (executable, params file) through the ament index of the install."""
        from ament_index_python.packages import (get_package_prefix,
                                                 get_package_share_directory)
        with environment({'AMENT_PREFIX_PATH': self.env['AMENT_PREFIX_PATH']}):
            prefix = get_package_prefix(PACKAGE)
            share = get_package_share_directory(PACKAGE)
        return (os.path.join(prefix, 'lib', PACKAGE, 'optimiser'),
                os.path.join(share, 'config', 'optimiser.yaml'))


def build_install(tmp_path_factory):
    """
    Build both packages with colcon into a temporary workspace (the `ros_install` fixture).

    The fixture itself is defined in conftest.py: a session fixture imported into several
    test modules would be a fixture of each module, built once per module.
    """
    os.environ.update(ROS_ENV)  # The test process is a ROS participant too.
    install = RosInstall(str(tmp_path_factory.mktemp('ros_ws')))
    install.build()
    install.import_interfaces()
    return install


class OptimiserProcess:
    """One `optimiser` node process and a client of it, in a domain of their own."""

    def __init__(self, install, domain_id, log_path, extra_args=(), typed=None):
        from lowthrust_ros.request_client import OptimiserClient
        self.executable, self.params_file = install.resolve()
        env = dict(install.env, ROS_DOMAIN_ID=str(domain_id))
        self.env = env  # For more processes of this domain (the request executable).
        self.log_path = log_path
        self._log = open(log_path, 'w')
        self.command = [self.executable, '--ros-args', '--params-file', self.params_file,
                        *extra_args]
        self.process = subprocess.Popen(self.command, env=env, stdout=self._log,
                                        stderr=subprocess.STDOUT)
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.client = OptimiserClient(context=self.context, typed=typed)
        self.client.wait_for_node(60.0)

    def log(self):
        """Return what the node printed so far."""
        with open(self.log_path) as stream:
            return stream.read()

    def interrupt(self, timeout=30.0):
        """Send SIGINT; return (exit code, seconds to exit)."""
        started = time.monotonic()
        self.process.send_signal(signal.SIGINT)
        code = self.process.wait(timeout)
        return code, time.monotonic() - started

    def close(self):
        """Stop the client and, if still running, the node."""
        self.client.close()
        rclpy.try_shutdown(context=self.context)
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(30.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._log.close()


def module_node(name):
    """Make a module-scoped fixture: one OptimiserProcess for the tests of a module."""
    @pytest.fixture(scope='module')
    def node(ros_install, tmp_path_factory):
        log = tmp_path_factory.mktemp(name) / 'optimiser.log'
        with optimiser_process(ros_install, str(log)) as process:
            yield process
        print(process.log())
    return node


@contextlib.contextmanager
def optimiser_process(install, log_path, extra_args=(), typed=None):
    """Start an OptimiserProcess in a fresh domain id; stop it afterwards."""
    with domain_coordinator.domain_id() as domain_id:
        node = OptimiserProcess(install, domain_id, log_path, extra_args, typed)
        try:
            yield node
        finally:
            node.close()
