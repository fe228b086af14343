"""
The nodes as child processes, for `syba_ros launch` and the benchmarks.

Their command lines, environment, start, readiness in the graph and stop. See
docs/ros_interface.md, "Running without a ROS install (this venv)".
"""
import os
from pathlib import Path
import signal
import subprocess
import sys

from .node_setup import node_settings, shm_profile
from ..io.signals import INTERRUPTED_EXIT, STOP_HUNG_EXIT

STARTUP_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 10.0


def module_command(command, *args):
    """
    Return the command line that runs an executable with this interpreter (no install needed).

    Through ``-c``, not ``-m``: under ``-m`` CPython ends the process by SIGINT (exit -2) once
    a KeyboardInterrupt has passed through an ``exec``, as inside a dataclass being created,
    even one the command caught (an interrupted ``syba_ros`` command that reads a bag).
    """
    return [sys.executable, '-c', 'import sys; from syba_ros.entry_points import run; '
            'sys.exit(run(sys.argv[1:]))', command, *map(str, args)]


def node_command(node, params: Path, topic, transport, use_sim_time=False):
    """Return the command line of one node, as `ros2 run syba_ros <node>` with our remaps."""
    overrides, remaps = node_settings(node, topic, transport, use_sim_time)
    command = module_command(node, '--ros-args', '--params-file', params / f'{node}.yaml')
    for name, value in overrides.items():
        command += ['-p', f'{name}:={str(value).lower() if isinstance(value, bool) else value}']
    for source, target in remaps:
        command += ['-r', f'{source}:={target}']
    return command


def child_environment():
    """Return our environment plus the shared-memory profile (see ``shm_profile``)."""
    env = dict(os.environ)
    profile = shm_profile()
    if profile:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profile)
    env.setdefault('RCUTILS_CONSOLE_OUTPUT_FORMAT', '[{severity}] [{name}]: {message}')
    env['PYTHONUNBUFFERED'] = '1'
    return env


def start_process(command, env):
    """Return a child in its own session: a terminal's Ctrl-C reaches only us, and we stop it."""
    return subprocess.Popen(command, env=env, start_new_session=True)


def nodes_ready(node, topic, namespace='/') -> bool:
    """
    Return True once the graph shows each node's own subscriptions (others' do not count).

    The nodes are those running in ``namespace``.
    """
    from rclpy.node import NodeNameNonExistentError

    field = namespace.rstrip('/') + '/motion_field'
    wanted = {'feature_matcher': {topic}, 'ego_motion': {field},
              'surround_monitor': {topic, field}}
    try:
        return all(topics <= {t for t, _ in node.get_subscriber_names_and_types_by_node(
            name, namespace)} for name, topics in wanted.items())
    except NodeNameNonExistentError:
        return False


# How a process launch (or a Ctrl-C to the whole group) stopped may end: cleanly, as a
# command that says it was interrupted (`play` while still loading), or by the signal itself
# (Python's own start and end, before and after any handler of ours).
STOPPED = (0, INTERRUPTED_EXIT, -signal.SIGINT, -signal.SIGTERM)


def stop_processes(processes: dict) -> int:
    """Send SIGINT to every process still running and wait; return 1 if any ended badly or hung."""
    for process in processes.values():
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
    code = 0
    for name, process in processes.items():
        try:
            process.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
            print(f'syba_ros launch: {name} did not stop on SIGINT; killed', file=sys.stderr)
        if process.returncode == STOP_HUNG_EXIT:
            print(f'syba_ros launch: {name} hung in its cleanup and was ended by its stop '
                  f'watchdog (exit code {STOP_HUNG_EXIT})', file=sys.stderr)
            code = 1
        elif process.returncode not in STOPPED:
            print(f'syba_ros launch: {name} exited with code {process.returncode}',
                  file=sys.stderr)
            code = 1
    return code
