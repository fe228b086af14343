"""
Check the docstrings in the ROS 2 style, as `ros2 pkg create` writes the test.

ament_pep257 runs pydocstyle with ament's list of ignored codes.
It checks the package root: syba_ros/, test/, launch/, tools/ and setup.py.
"""
from ament_pep257.main import main
from conftest import REPO
import pytest


@pytest.mark.linter
@pytest.mark.pep257
@pytest.mark.slow
def test_pep257(monkeypatch):
    monkeypatch.chdir(REPO)  # ament_pep257 checks the paths it is given from the current folder
    rc = main(argv=['.', 'test'])
    assert rc == 0, 'Found code style errors / warnings'
