"""
The ROS workspace flow as ROS users type it (README.md, "In a ROS 2 workspace").

Each test copies this checkout (its tracked and untracked, not ignored files) into the `src/`
of a fresh workspace and builds it with colcon, with this machine's environment in place of
`source /opt/ros/jazzy/setup.bash`: the venv's bin folder on PATH (its `colcon`) and
AMENT_PREFIX_PATH set to the venv (the ROS wheels' CMake configs, as scripts/build.sh does),
localhost discovery. Two builds in all:

- the README's commands, run as written where this machine has the tool (colcon, the
  sourcing, the ament index lookup of `ros2 run`), checked where it has not (rosdep: the
  packages its crawl finds; pip: the pin of requirements.txt); the node then answers over
  the typed action and over the parameters + Trigger path;
- a plain `colcon build`: lowthrust_ros alone, whose node serves the standard interfaces and
  says once at start-up what is missing and the command that builds it.

The README test runs first: it makes lowthrust_interfaces importable in this process (when
no earlier test did), which the plain-build test, talking standard interfaces only, never
imports.
"""

import os
import re
import shlex
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from lowthrust_ros import conversions
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from ros_fixtures import optimiser_process, RosInstall

pytestmark = pytest.mark.ros

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
README = os.path.join(REPO, 'README.md')
CLONE = os.path.join('src', 'lowthrust')
"""Where the README clones the repository, relative to the workspace root."""
SHORT = {'name': 'workspace-3rev', 'revolutions': 3.0, 'sample_step_deg': 10.0}
"""The node's configured transfer (case A) in 3 revolutions, over the parameters."""
NODE = '/lowthrust_optimiser'
STANDARD_SERVICES = ('optimise', 'cancel', 'get_parameters', 'set_parameters',
                     'set_parameters_atomically', 'list_parameters', 'describe_parameters')
TYPED_SERVICES = ('plan_transfer', 'validate_transfer')


def readme_commands():
    """Return the commands of the README's workspace block, continuation lines joined."""
    with open(README, encoding='utf-8') as stream:
        text = stream.read()
    section = text[text.index('### In a ROS 2 workspace'):]
    block = re.search(r'```bash\n(.*?)```', section, re.S).group(1)
    return [' '.join(line.split()) for line in block.replace('\\\n', ' ').splitlines()
            if line.strip()]


def copy_checkout(destination):
    """Copy this checkout's tracked and untracked, not ignored, files (as a clone has them)."""
    listed = subprocess.run(['git', 'ls-files', '-z', '--cached', '--others',
                             '--exclude-standard'], cwd=REPO, capture_output=True, check=True)
    for name in listed.stdout.decode().split('\0'):
        source = os.path.join(REPO, name)
        if not name or name.split('/')[0] == '.venv' or not os.path.isfile(source):
            continue
        target = os.path.join(destination, name)
        os.makedirs(os.path.dirname(target), exist_ok=True)
        with open(source, 'rb') as reader, open(target, 'wb') as writer:
            writer.write(reader.read())
        os.chmod(target, os.stat(source).st_mode)


def machine_env():
    """Return this machine's stand-in for `source /opt/ros/jazzy/setup.bash` (docstring)."""
    env = {key: value for key, value in os.environ.items()
           if key not in ('PYTHONPATH', 'AMENT_PREFIX_PATH', 'CMAKE_PREFIX_PATH',
                          'COLCON_PREFIX_PATH')}
    # Drop what the session's workspace put on the loader path (ros_fixtures).
    env['LD_LIBRARY_PATH'] = os.pathsep.join(
        part for part in env.get('LD_LIBRARY_PATH', '').split(os.pathsep)
        if part and 'lowthrust_interfaces' not in part)
    env.update(PATH=os.path.dirname(sys.executable) + os.pathsep + env['PATH'],
               AMENT_PREFIX_PATH=sys.prefix, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return env


def bash(command, cwd, env, timeout=900):
    done = subprocess.run(['bash', '-c', command], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)
    assert done.returncode == 0, f'{command}\n{done.stdout}\n{done.stderr}'
    return done.stdout


def colcon_list(root, env, *arguments):
    return sorted(bash(shlex.join(['colcon', 'list', '--names-only', *arguments]), root,
                       env).split())


def node_graph(client, services_expected, timeout=30.0):
    """
    Return (service names, action names) of the optimiser node, as the graph shows them.

    The graph fills in as discovery proceeds: it is read again until it holds the node and
    `services_expected`, or `timeout` [s] passed.
    """
    from rclpy.action import get_action_server_names_and_types_by_node
    node = client.node
    deadline = time.monotonic() + timeout
    while True:
        if 'lowthrust_optimiser' in node.get_node_names():
            services = {name for name, _ in node.get_service_names_and_types_by_node(
                'lowthrust_optimiser', '/')}
            actions = {name for name, _ in get_action_server_names_and_types_by_node(
                node, 'lowthrust_optimiser', '/')}
            if services_expected <= services or time.monotonic() > deadline:
                return services, actions
        elif time.monotonic() > deadline:
            raise TimeoutError('the node lowthrust_optimiser is not in the graph')
        time.sleep(0.1)


def receive(context, kind, topic, timeout):
    """Return the first message on `topic`, received by a node of its own in `context`."""
    listener = rclpy.create_node('workspace_test_listener', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(listener)
    received = []
    listener.create_subscription(kind, topic, received.append, 10)
    deadline = time.monotonic() + timeout
    try:
        while not received and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.shutdown()
        listener.destroy_node()
    assert received, f'nothing on {topic} within {timeout} s'
    return received[0]


def solve_over_parameters(client, request_id):
    """Set the short transfer with a new request id, trigger ~/optimise, wait for the end."""
    response, result = client.request(SHORT, request_id, timeout=300.0)
    assert response.success, response.message
    assert result.state == 'succeeded', result.message
    assert result.values['converged'] is True and result.values['revolutions'] == 3.0
    assert result.values['max_residual'] <= 1e-10
    assert len(result.control_profile.points) == result.values['samples'] == 3 * 36 + 1
    assert result.control_profile.header.frame_id == request_id
    return result


def run_readme_commands(root):
    """Run the README's workspace commands in `root` (see the docstring); return the install."""
    env = machine_env()
    install = RosInstall(root)
    commands = readme_commands()
    started = None
    for command in commands:
        words = shlex.split(command)
        if command == 'source /opt/ros/jazzy/setup.bash':
            continue  # This machine's ROS is the venv's wheels: machine_env().
        if re.fullmatch(r'mkdir -p (\S+)/src && cd \1', command):
            os.makedirs(os.path.join(root, 'src'))
        elif words[:2] == ['git', 'clone']:
            assert words[-1] == CLONE, command
            copy_checkout(os.path.join(root, CLONE))
        elif words[:2] == ['rosdep', 'install']:
            # rosdep finds the packages of its paths as catkin_pkg does: both must be found
            # (--ignore-src then takes lowthrust_interfaces from source, not from a key).
            from catkin_pkg.packages import find_packages
            paths = words[words.index('--from-paths') + 1:words.index('--ignore-src')]
            found = set()
            for path in paths:
                found.update(package.name for package in
                             find_packages(os.path.join(root, path)).values())
            assert found == {'lowthrust_ros', 'lowthrust_interfaces'}, command
        elif words[:2] == ['pip', 'install']:
            with open(os.path.join(REPO, 'requirements.txt'), encoding='utf-8') as stream:
                pins = stream.read().split()
            assert set(words[2:]) <= set(pins), command  # The venv has requirements.txt.
        elif words[:2] == ['colcon', 'build']:
            both = ['lowthrust_interfaces', 'lowthrust_ros']
            assert colcon_list(root, env, *words[2:]) == both
            bash(command, root, env)  # As written.
        elif command == 'source install/setup.bash':
            install.source_setup(env)
        elif words[:3] == ['ros2', 'run', 'lowthrust_ros']:
            # `ros2 run` and `ros2 pkg prefix` resolve through the ament index, as
            # OptimiserProcess does (ros2cli is not on PyPI).
            assert command == ('ros2 run lowthrust_ros optimiser --ros-args --params-file '
                               '$(ros2 pkg prefix lowthrust_ros)/share/lowthrust_ros/config/'
                               'optimiser.yaml')
            started = True
        else:
            pytest.fail(f'a README command this test does not know: {command}')
    assert started and install.env is not None, commands
    return install


def check_both_interfaces(install, log_path):
    """Start the installed node; solve over the typed action, then over the parameters."""
    if 'lowthrust_interfaces' not in sys.modules:
        install.import_interfaces()
    from lowthrust_interfaces.action import OptimiseTransfer
    with optimiser_process(install, log_path, typed=True) as node:
        assert node.executable == os.path.join(install.install, 'lowthrust_ros', 'lib',
                                               'lowthrust_ros', 'optimiser')
        expected = {f'{NODE}/{name}' for name in STANDARD_SERVICES + TYPED_SERVICES}
        services, actions = node_graph(node.client, expected)
        assert expected <= services
        assert f'{NODE}/optimise_transfer' in actions
        feedback = []
        state, result = node.client.optimise_transfer(
            OptimiseTransfer.Goal(overrides=['revolutions=3.0'], request_id='readme-action',
                                  sample_step_deg=10.0), feedback.append, timeout=300.0)
        assert state == 'succeeded', result.message
        assert result.converged and result.revolutions == 3.0 and result.max_residual <= 1e-10
        assert feedback and feedback[-1].tau == 1.0
        assert len(result.control_profile.points) == 3 * 36 + 1
        latched = solve_over_parameters(node.client, 'readme-trigger')
        # The same transfer and sampling by both paths: the same profile.
        assert latched.values['final_mass_kg'] == result.final_mass_kg
        assert latched.control_profile.points == result.control_profile.points
        assert 'typed interfaces unavailable' not in node.log()


def test_readme_workspace_commands_build_both_and_serve_both_interfaces(tmp_path):
    install = run_readme_commands(str(tmp_path / 'ros2_ws'))
    check_both_interfaces(install, str(tmp_path / 'optimiser.log'))


def test_plain_colcon_build_serves_the_standard_interfaces_and_logs_the_typed_ones(tmp_path):
    root = str(tmp_path / 'ws')
    env = machine_env()
    copy_checkout(os.path.join(root, CLONE))
    assert colcon_list(root, env) == ['lowthrust_ros']  # The crawl stops at the root.
    bash('colcon build', root, env)
    install = RosInstall(root)
    install.source_setup(env)
    probe = subprocess.run(
        [sys.executable, '-c', 'from ament_index_python.packages import get_packages_with_'
         'prefixes as p; import lowthrust_ros.interfaces as i; print(sorted(p()), i.AVAILABLE)'],
        env=install.env, cwd=root, capture_output=True, text=True, timeout=60)
    assert 'lowthrust_interfaces' not in probe.stdout and probe.stdout.split()[-1] == 'False', (
        probe.stdout + probe.stderr)

    with optimiser_process(install, str(tmp_path / 'optimiser.log'), typed=False) as node:
        client = node.client
        assert client.get(['revolutions'])['revolutions'] == 20.0  # The params file's.
        solve_over_parameters(client, 'plain-trigger')
        # Read after a solve, when discovery is long done: the typed ones are not there.
        expected = {f'{NODE}/{name}' for name in STANDARD_SERVICES}
        services, actions = node_graph(client, expected)
        assert expected <= services
        assert not {f'{NODE}/{name}' for name in TYPED_SERVICES} & services
        assert f'{NODE}/optimise_transfer' not in actions
        diagnostics = receive(node.context, DiagnosticArray, '/diagnostics', 10.0)
        assert diagnostics.status[0].name == 'lowthrust_optimiser: optimiser'
        assert conversions.status_values(diagnostics.status[0])['request_id'] == 'plain-trigger'
        log = node.log()
    lines = [line for line in log.splitlines() if 'typed interfaces unavailable' in line]
    print('MEASURED start-up log without lowthrust_interfaces:', *lines, sep='\n')
    assert len(lines) == 1, log
    for name in ('~/optimise_transfer', '~/plan_transfer', '~/validate_transfer'):
        assert name in lines[0]
    readme_build = next(command for command in readme_commands()
                        if command.startswith('colcon build'))
    assert f'cd {shlex.quote(root)} && {readme_build};' in lines[0]
