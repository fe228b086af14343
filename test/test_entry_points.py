"""The executables stop quietly on a signal that comes while they are still loading."""
import re
import signal
import subprocess
import threading

from conftest import REPO
import pytest
from syba_ros import entry_points
from syba_ros.ros.processes import module_command


def test_every_console_script_is_a_guarded_entry_point():
    scripts = dict(re.findall(r"'(\w+) = ([\w.]+:\w+)'", (REPO / 'setup.py').read_text()))
    assert scripts == {name: f'syba_ros.entry_points:{name}' for name in entry_points.COMMANDS}


@pytest.fixture
def handlers():
    """Return the test process's SIGINT/SIGTERM handlers and signal mask, put back afterwards."""
    saved = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, [])
    yield saved, mask
    for signum, handler in saved.items():
        signal.signal(signum, handler)


@pytest.mark.parametrize('signals', [[signal.SIGTERM], [signal.SIGINT, signal.SIGTERM]])
def test_a_signal_while_loading_is_held_until_the_load_ends_then_stops_quietly(signals,
                                                                               handlers):
    """
    A signal while loading is held until the load ends then stops quietly.

    The load runs to its end (a signal can land in a C extension's initialisation and
    turn into an ImportError); then the run ends with the interrupted code, the command's
    main never starts, and signals that follow are ignored while it stops (two at once used
    to raise the second inside the handling of the first).
    """
    steps = []

    def load():
        for signum in signals:
            signal.pthread_kill(threading.get_ident(), signum)
        steps.append('loaded')  # reached: the signals are held
        return lambda: steps.append('main ran')

    assert entry_points._guarded(lambda: 42)(load)() == 42
    assert steps == ['loaded']
    assert signal.pthread_sigmask(signal.SIG_BLOCK, []) == handlers[1]
    assert signal.getsignal(signal.SIGINT) == signal.getsignal(signal.SIGTERM) == signal.SIG_IGN


def test_a_signal_the_process_was_started_to_ignore_stays_ignored(handlers):
    """
    A signal the process was started to ignore stays ignored.

    A parent that ignores SIGINT for its child (a shell's `cmd &`): the signal stays pending
    while held, and must not stop the command when it is let through.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def load():
        signal.pthread_kill(threading.get_ident(), signal.SIGINT)
        return lambda: 'main ran'

    assert entry_points._guarded(lambda: 42)(load)() == 'main ran'
    assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN


def test_without_a_signal_the_command_runs_with_the_handlers_and_mask_it_had(handlers):
    run = entry_points._guarded(lambda: 42)(lambda: lambda: (
        signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM),
        signal.pthread_sigmask(signal.SIG_BLOCK, [])))
    saved, mask = handlers
    assert run() == (saved[signal.SIGINT], saved[signal.SIGTERM], mask)


def test_module_command_refuses_an_unknown_command():
    done = subprocess.run(module_command('nonsense'), capture_output=True,
                          text=True, timeout=30)
    assert done.returncode == 1
    assert done.stderr.strip().splitlines() == [
        'usage: python -m syba_ros.entry_points '
        '{syba_ros,feature_matcher,ego_motion,surround_monitor} [ARGS...]']
