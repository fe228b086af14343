"""The executables stop quietly on a signal that comes while they are still loading."""
import os
import re
import signal
import subprocess

from conftest import REPO
from syba_ros import entry_points


def test_every_console_script_is_a_guarded_entry_point():
    scripts = dict(re.findall(r"'(\w+) = ([\w.]+:\w+)'", (REPO / 'setup.py').read_text()))
    assert scripts == {name: f'syba_ros.entry_points:{name}' for name in entry_points.COMMANDS}


def test_a_signal_while_loading_is_held_until_the_load_ends_then_stops_quietly():
    """The load runs to its end (a signal can land in a C extension's initialisation and
    turn into an ImportError); the held signal then ends the run with the interrupted code,
    and the command's main never starts."""
    steps = []

    def load():
        os.kill(os.getpid(), signal.SIGTERM)
        steps.append('loaded')  # reached: the signal is held
        return lambda: steps.append('main ran')

    before = signal.getsignal(signal.SIGTERM)
    run = entry_points._guarded(lambda: 42)(load)
    assert run() == 42
    assert steps == ['loaded']
    assert signal.getsignal(signal.SIGTERM) is before


def test_without_a_signal_the_command_runs_with_the_handlers_it_had():
    before = signal.getsignal(signal.SIGTERM)
    run = entry_points._guarded(lambda: 42)(
        lambda: lambda: signal.getsignal(signal.SIGTERM))
    assert run() is before


def test_module_command_refuses_an_unknown_command():
    done = subprocess.run(entry_points.module_command('nonsense'), capture_output=True,
                          text=True, timeout=30)
    assert done.returncode == 1
    assert done.stderr.strip().splitlines() == [
        'usage: python -m syba_ros.entry_points '
        '{syba_ros,feature_matcher,ego_motion,surround_monitor} [ARGS...]']
