"""How `syba_ros launch` judges the way its child processes ended (no ROS graph needed)."""
import signal
import subprocess
import sys

from syba_ros.io.signals import STOP_HUNG_EXIT
from syba_ros.ros.processes import stop_processes


def ended(code):
    child = subprocess.Popen([sys.executable, '-c', f'import sys; sys.exit({code})'])
    child.wait()
    return child


def test_a_node_ended_by_its_stop_watchdog_is_a_failure_named_as_such(capsys):
    """A cleanup that hung is no clean stop: launch exits 1 and says which node hung."""
    assert stop_processes({'surround_monitor': ended(STOP_HUNG_EXIT),
                           'ego_motion': ended(0)}) == 1
    [line] = capsys.readouterr().err.splitlines()
    assert line == ('syba_ros launch: surround_monitor hung in its cleanup and was ended by '
                    f'its stop watchdog (exit code {STOP_HUNG_EXIT})')


def test_processes_still_running_get_sigint_and_a_clean_stop_is_no_failure(capsys):
    sleeper = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])
    assert stop_processes({'feature_matcher': sleeper}) == 0
    assert sleeper.returncode == -signal.SIGINT  # Python ends by the signal it did not catch
    assert 'hung' not in capsys.readouterr().err
