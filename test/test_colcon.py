"""The package builds with colcon like in a ROS workspace, the installed node starts with its
installed params file (what `ros2 run syba_ros feature_matcher` executes), and the launch file
describes the graph."""
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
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
               ROS_DOMAIN_ID=str(os.getpid() % 50 + 150), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return env


@needs_colcon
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
def test_installed_config_is_found(install):
    found = subprocess.run([sys.executable, '-c', 'from syba_ros.cli.launch import config_dir; '
                                                  'print(config_dir())'],
                           env=installed_env(install), capture_output=True, text=True,
                           timeout=60, cwd=install)
    assert found.returncode == 0, found.stderr
    assert Path(found.stdout.strip()) == install / 'syba_ros' / 'share' / 'syba_ros' / 'config'


@needs_colcon
def test_installed_feature_matcher_starts_and_stops_on_sigint(install):
    share = install / 'syba_ros' / 'share' / 'syba_ros'
    executable = install / 'syba_ros' / 'lib' / 'syba_ros' / 'feature_matcher'
    node = subprocess.Popen([str(executable), '--ros-args', '--params-file',
                             str(share / 'config' / 'feature_matcher.yaml')],
                            env=installed_env(install), cwd=install, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    time.sleep(4.0)
    assert node.poll() is None, node.communicate()[1]
    node.send_signal(signal.SIGINT)
    out, err = node.communicate(timeout=15)
    assert node.returncode == 0, err
    assert 'camera: /image (raw)' in err + out and 'Traceback' not in err


def test_launch_file_describes_the_three_nodes(monkeypatch, tmp_path):
    """syba.launch.py against recording stand-ins for launch/launch_ros (not wheels here)."""
    import importlib.util
    import types

    class Recorded:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    modules = {name: types.ModuleType(name) for name in (
        'launch', 'launch.actions', 'launch.conditions', 'launch.substitutions', 'launch_ros',
        'launch_ros.actions')}
    modules['launch'].LaunchDescription = lambda actions: list(actions)
    for module, names in (('launch.actions', ('DeclareLaunchArgument', 'ExecuteProcess',
                                              'SetEnvironmentVariable')),
                          ('launch.conditions', ('IfCondition',)),
                          ('launch.substitutions', ('LaunchConfiguration', 'PathJoinSubstitution',
                                                    'PythonExpression')),
                          ('launch_ros.actions', ('Node',))):
        for name in names:
            setattr(modules[module], name, type(name, (Recorded,), {}))
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)
    import ament_index_python.packages as packages
    monkeypatch.setattr(packages, 'get_package_share_directory', lambda name: str(tmp_path))

    spec = importlib.util.spec_from_file_location('syba_launch', REPO / 'launch' / 'syba.launch.py')
    launch_file = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(launch_file)
    actions = launch_file.generate_launch_description()
    nodes = [a for a in actions if type(a).__name__ == 'Node']
    assert [n.kwargs['executable'] for n in nodes] == ['feature_matcher', 'ego_motion',
                                                       'surround_monitor']
    assert all(n.kwargs['package'] == 'syba_ros' for n in nodes)
    assert [len(n.kwargs['remappings']) for n in nodes] == [2, 0, 2]
    plays = [a for a in actions if type(a).__name__ == 'ExecuteProcess']
    assert [a.kwargs['cmd'][:3] for a in plays] == [['ros2', 'bag', 'play']] * 2
    shm = next(a for a in actions if type(a).__name__ == 'SetEnvironmentVariable')
    assert shm.args == ('FASTRTPS_DEFAULT_PROFILES_FILE',
                        os.path.join(str(tmp_path), 'config', 'fastdds_shm.xml'))
