"""
Check the code with flake8 in the ROS 2 style, as `ros2 pkg create` writes the test.

ament_flake8 has its own configuration (line length 99, the ROS 2 plugins).
It checks the package root: syba_ros/, test/, launch/, tools/ and setup.py.
"""
from ament_flake8.main import main_with_errors
from conftest import REPO
import pytest


@pytest.mark.flake8
@pytest.mark.linter
@pytest.mark.slow
def test_flake8(monkeypatch):
    monkeypatch.chdir(REPO)  # ament_flake8 checks the current folder
    rc, errors = main_with_errors(argv=[])
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + \
        '\n'.join(errors)
