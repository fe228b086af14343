"""
The package built with colcon like in a ROS workspace, installed and started.

The package builds with colcon like in a ROS workspace, the installed node starts with its
installed params file (what `ros2 run syba_ros feature_matcher` executes), and the launch file
describes the graph.
"""
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys

from conftest import bundled_bag, REPO
from helpers import LineReader
import pytest
COLCON = shutil.which('colcon') or shutil.which('colcon', path=str(Path(sys.executable).parent))
SOURCES = ('package.xml', 'setup.py', 'setup.cfg', 'resource', 'syba_ros', 'config', 'launch')

needs_colcon = pytest.mark.skipif(COLCON is None, reason='colcon is not installed')


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    workspace = tmp_path_factory.mktemp('ws')
    package = workspace / 'src' / 'syba_ros'
    package.mkdir(parents=True)
    for name in SOURCES:
        source = REPO / name
        if source.is_dir():
            shutil.copytree(source, package / name,
                            ignore=shutil.ignore_patterns('__pycache__', '*.pyc'))
        elif source.exists():
            shutil.copy2(source, package / name)
    env = dict(os.environ, PATH=f'{Path(sys.executable).parent}:{os.environ.get("PATH", "")}')
    built = subprocess.run([COLCON, 'build', '--base-paths', 'src'], cwd=workspace, env=env,
                           capture_output=True, text=True, timeout=180)
    assert built.returncode == 0, built.stdout + built.stderr
    log = (workspace / 'log' / 'latest_build' / 'logger_all.log').read_text()
    assert "with type 'ros.ament_python'" in log  # a bad manifest falls back to plain python
    return workspace / 'install'


def installed_env(install):
    prefix = install / 'syba_ros'
    site = next(prefix.glob('lib/python3*/site-packages'))
    env = dict(os.environ)
    env.pop('RMW_IMPLEMENTATION', None)
    env.update(PYTHONPATH=str(site), AMENT_PREFIX_PATH=str(prefix),
               ROS_DOMAIN_ID=str(os.getpid() % 50 + 150),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return env


@needs_colcon
@pytest.mark.slow
def test_install_layout(install):
    share = install / 'syba_ros' / 'share' / 'syba_ros'
    for name in ('feature_matcher.yaml', 'ego_motion.yaml', 'surround_monitor.yaml',
                 'fastdds_shm.xml'):
        assert (share / 'config' / name).exists()
    assert (share / 'launch' / 'syba.launch.py').exists()
    assert (install / 'syba_ros' / 'share' / 'ament_index' / 'resource_index' / 'packages' /
            'syba_ros').exists()
    for executable in ('feature_matcher', 'ego_motion', 'surround_monitor', 'syba_ros'):
        assert os.access(install / 'syba_ros' / 'lib' / 'syba_ros' / executable, os.X_OK)


@needs_colcon
@pytest.mark.slow
def test_installed_config_is_found(install):
    found = subprocess.run([sys.executable, '-c',
                            'from syba_ros.ros.node_setup import config_dir; print(config_dir())'],
                           env=installed_env(install), capture_output=True, text=True,
                           timeout=60, cwd=install)
    assert found.returncode == 0, found.stderr
    assert Path(found.stdout.strip()) == install / 'syba_ros' / 'share' / 'syba_ros' / 'config'


@needs_colcon
@pytest.mark.graph
@pytest.mark.slow
def test_installed_feature_matcher_starts_and_stops_on_sigint(install):
    share = install / 'syba_ros' / 'share' / 'syba_ros'
    executable = install / 'syba_ros' / 'lib' / 'syba_ros' / 'feature_matcher'
    node = subprocess.Popen([str(executable), '--ros-args', '--params-file',
                             str(share / 'config' / 'feature_matcher.yaml')],
                            env=installed_env(install), cwd=install, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    log = LineReader(node.stdout)  # its log lines, wherever rcutils writes them
    # up once it subscribes to its camera (it logs the topic then)
    assert log.wait_for('camera: /image (raw)', 30.0), log.text() if node.poll() else log.lines
    assert node.poll() is None, log.text()
    node.send_signal(signal.SIGINT)
    node.wait(timeout=15)
    err = log.text()
    assert node.returncode == 0, err
    assert 'Traceback' not in err


@pytest.fixture
def launch_file(monkeypatch, tmp_path):
    """
    Load syba.launch.py against recording stand-ins for launch and launch_ros.

    syba.launch.py against recording stand-ins for launch/launch_ros (not wheels here);
    ``launch_file.setup(**arguments)`` gives the actions its OpaqueFunction returns.
    """
    import importlib.util
    import types

    class Recorded:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    class LaunchConfiguration(Recorded):
        def perform(self, context):
            return context[self.args[0]]

    modules = {name: types.ModuleType(name) for name in (
        'launch', 'launch.actions', 'launch.substitutions', 'launch_ros', 'launch_ros.actions')}
    modules['launch'].LaunchDescription = lambda actions: list(actions)
    modules['launch.substitutions'].LaunchConfiguration = LaunchConfiguration
    for module, names in (('launch.actions', ('DeclareLaunchArgument', 'ExecuteProcess',
                                              'LogInfo', 'OpaqueFunction',
                                              'SetEnvironmentVariable')),
                          ('launch_ros.actions', ('Node',))):
        for name in names:
            setattr(modules[module], name, type(name, (Recorded,), {}))
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)
    import ament_index_python.packages as packages
    monkeypatch.setattr(packages, 'get_package_share_directory', lambda name: str(REPO))

    spec = importlib.util.spec_from_file_location('syba_launch',
                                                  REPO / 'launch' / 'syba.launch.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    declared = module.generate_launch_description()
    defaults = {a.args[0]: a.kwargs['default_value'] for a in declared
                if type(a).__name__ == 'DeclareLaunchArgument'}
    (setup,) = [a.kwargs['function'] for a in declared if type(a).__name__ == 'OpaqueFunction']

    def actions(**arguments):
        by_kind = {}
        for action in setup(defaults | arguments):
            by_kind.setdefault(type(action).__name__, []).append(action)
        return by_kind

    return types.SimpleNamespace(setup=actions)


def test_launch_file_starts_the_three_nodes_on_the_default_camera(launch_file, monkeypatch):
    monkeypatch.delenv('FASTRTPS_DEFAULT_PROFILES_FILE', raising=False)
    actions = launch_file.setup()
    nodes = actions['Node']
    assert [n.kwargs['executable'] for n in nodes] == ['feature_matcher', 'ego_motion',
                                                       'surround_monitor']
    assert all(n.kwargs['package'] == 'syba_ros' for n in nodes)
    assert [n.kwargs['remappings'] for n in nodes] == [
        [('image', '/camera/image_raw')], [('camera_info', '/camera/camera_info')],
        [('image', '/camera/image_raw')]]
    assert nodes[0].kwargs['parameters'] == [
        str(REPO / 'config' / 'feature_matcher.yaml'),
        {'use_sim_time': False, 'image_transport': 'raw'}]
    assert 'ExecuteProcess' not in actions  # no bag, no player
    (shm,) = actions['SetEnvironmentVariable']
    assert shm.args == ('FASTRTPS_DEFAULT_PROFILES_FILE', str(REPO / 'config' / 'fastdds_shm.xml'))


def test_launch_file_takes_the_camera_from_the_bag_and_plays_it_after_the_nodes(launch_file,
                                                                                monkeypatch):
    """
    Launch file takes the camera from the bag and plays it after the nodes.

    The compressed highway bag: the nodes take image/compressed, the player waits for
    them, and use_sim_time:=True (YAML, as the nodes read it) adds --clock. A profile the
    user set wins over the shared-memory one.
    """
    monkeypatch.setenv('FASTRTPS_DEFAULT_PROFILES_FILE', '/my/profile.xml')
    bag = str(bundled_bag('highway_passing'))
    actions = launch_file.setup(bag=bag, use_sim_time='True')
    feature_matcher = actions['Node'][0]
    assert feature_matcher.kwargs['remappings'] == [('image/compressed',
                                                     '/camera/image_raw/compressed')]
    assert feature_matcher.kwargs['parameters'][1] == {'use_sim_time': True,
                                                       'image_transport': 'compressed'}
    (play,) = actions['ExecuteProcess']
    command = play.kwargs['cmd']
    assert command[:4] == ['ros2', 'bag', 'play', bag] and command[-1] == '--clock'
    assert command[command.index('--topics') + 1] == '/camera/image_raw/compressed'
    assert float(command[command.index('--delay') + 1]) >= 1.0
    assert 'SetEnvironmentVariable' not in actions


def test_launch_file_refuses_a_missing_bag_with_the_reason(launch_file, tmp_path):
    with pytest.raises(RuntimeError, match='no such bag'):
        launch_file.setup(bag=str(tmp_path / 'missing'))


def test_launch_file_compressed_without_a_bag_and_its_shm_switch(launch_file, monkeypatch,
                                                                 tmp_path):
    """
    Launch file compressed without a bag and its shm switch.

    transport:=compressed alone takes the raw camera's /compressed topic (not the raw topic,
    whose type would not match); shm reads as launch conditions do (1/0, true/false), and the
    profile is the package's whatever params_dir says.
    """
    monkeypatch.delenv('FASTRTPS_DEFAULT_PROFILES_FILE', raising=False)
    actions = launch_file.setup(transport='compressed', shm='1', params_dir=str(tmp_path))
    assert actions['Node'][0].kwargs['remappings'] == [('image/compressed',
                                                        '/camera/image_raw/compressed')]
    (shm,) = actions['SetEnvironmentVariable']
    assert shm.args[1] == str(REPO / 'config' / 'fastdds_shm.xml')
    assert 'SetEnvironmentVariable' not in launch_file.setup(shm='0')
    with pytest.raises(RuntimeError, match="expected true, false, 1 or 0, got 'maybe'"):
        launch_file.setup(shm='maybe')
