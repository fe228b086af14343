"""Health diagnostics: the level rules from plain numbers, and a node's report on /diagnostics."""
import math
import subprocess
import sys

from helpers import Listener
import pytest
from syba_ros.ros.counts import NodeCounts
from syba_ros.ros.health import health_status, HealthConfig

CONFIG = HealthConfig()  # stale after 3 s, load 0.9, ERROR above half rejected


def node_counts(labelled) -> NodeCounts:
    """Make NodeCounts from the labels of its summary line: {'skipped image': 2, 'fields': 8}."""
    counts = NodeCounts()
    for label, n in (labelled or {}).items():
        kind = next((kind for kind, prefix in NodeCounts.LABELS.items()
                     if prefix and label.startswith(prefix)), 'handled')
        getattr(counts, kind)[label[len(NodeCounts.LABELS[kind]):]] += n
    return counts


def status(durations=(0.01,) * 10, since=0.05, window=None, total=None, window_s=1.0):
    window = node_counts(window)
    return health_status(window_s, list(durations), since, window,
                         node_counts(total) if total is not None else window, CONFIG)


def test_node_counts_summary_and_window():
    counts = node_counts({'skipped image': 2, 'fields': 8, 'restart stamp_jump': 1})
    earlier = counts.copy()
    counts.dropped['image_missing'] += 1
    counts.handled['fields'] += 2
    counts.callback_errors += 1
    assert counts.summary() == ('callback errors: 1, dropped image_missing: 1, fields: 10, '
                                'restart stamp_jump: 1, skipped image: 2')
    window = counts.since(earlier)
    assert window.summary() == 'callback errors: 1, dropped image_missing: 1, fields: 2'
    assert earlier.summary() == 'fields: 8, restart stamp_jump: 1, skipped image: 2'
    assert NodeCounts().summary() == ''


def test_steady_input_fast_processing_is_ok_with_its_figures():
    result = status(durations=[0.01] * 9 + [0.03])
    assert (result.level, result.message) == ('OK', 'ok')
    values = dict(result.values)
    assert values['input_rate_hz'] == 10.0
    assert values['processing_mean_ms'] == pytest.approx(12.0)
    assert values['processing_max_ms'] == pytest.approx(30.0)
    assert values['load'] == pytest.approx(0.12)
    assert values['rejected'] == values['dropped'] == values['restarts'] == 0


def test_no_input_yet_and_stale_input_warn():
    never = status(durations=(), since=None)
    assert never.level == 'WARN' and never.message == 'no input yet'
    assert math.isnan(dict(never.values)['processing_mean_ms'])
    stale = status(durations=(), since=4.2)
    assert stale.level == 'WARN' and stale.message == 'no input for 4.2 s'
    assert status(durations=(), since=2.9).level == 'OK'  # a slow camera, not a dead one


def test_processing_slower_than_the_input_warns():
    slow = status(durations=[0.1] * 10)  # 10 Hz, 100 ms each: busy the whole period
    assert slow.level == 'WARN' and 'slower than the input' in slow.message
    assert status(durations=[0.085] * 10).level == 'OK'  # 85 % load, under max_load


def test_a_few_rejections_warn_most_rejected_is_an_error_with_causes():
    few = status(window={'skipped image': 2}, total={'skipped image': 5, 'images': 40})
    assert few.level == 'WARN' and few.message == '2 of 10 messages rejected'
    assert dict(few.values)['rejected'] == 5 and dict(few.values)['rejected image'] == 5
    most = status(window={'skipped image': 6, 'skipped motion_field': 1})
    assert most.level == 'ERROR' and most.message.startswith('7 of 10 messages rejected')
    assert dict(most.values)['rejected motion_field'] == 1


def test_drops_warn_and_restarts_are_only_counted():
    dropped = status(window={'dropped image_missing': 1})
    assert dropped.level == 'WARN' and dropped.message == '1 dropped'
    assert dict(dropped.values)['dropped image_missing'] == 1
    restarted = status(window={'restart stamp_backwards': 1})
    assert restarted.level == 'OK' and dict(restarted.values)['restarts'] == 1


def test_skipped_repeated_frames_are_neither_rejections_nor_drops():
    """
    Skipped repeated frames are neither rejections nor drops.

    The matcher's 'repeated frames' (frame-rate conversion, a frame every 5th) are good
    input it need not pair: a stream of them stays OK, with nothing rejected or dropped.
    """
    result = status(window={'repeated frames': 2, 'fields': 8},
                    total={'repeated frames': 40, 'fields': 160})
    assert (result.level, result.message) == ('OK', 'ok')
    values = dict(result.values)
    assert values['rejected'] == values['dropped'] == values['restarts'] == 0


def test_a_stream_that_restarts_at_most_frames_warns():
    """
    A stream that restarts at most frames warns.

    A 1 Hz camera against max_stamp_jump 0.5 s, or frames all stamped 0: every frame
    starts the stream over and nothing comes out, which must not read as ok.
    """
    slow = status(durations=[0.01], window={'restart stamp_jump': 1})
    assert slow.level == 'WARN'
    assert slow.message == ('1 restarts in 1 messages (stamp_jump 1): the history starts over '
                            'all the time')
    frozen = status(window={'restart stamp_backwards': 9})
    assert frozen.level == 'WARN' and 'stamp_backwards 9' in frozen.message
    # one bag-loop restart at a 2 Hz camera is only counted
    assert status(durations=[0.01] * 2, window={'restart stamp_backwards': 1}).level == 'OK'


def test_an_error_and_warnings_are_all_named():
    both = status(durations=[0.2] * 5, since=5.0, window={'skipped image': 4})
    assert both.level == 'ERROR'
    assert both.message.split('; ')[0] == '4 of 5 messages rejected'
    assert 'no input for 5.0 s' in both.message and 'slower than the input' in both.message


def test_config_ranges_are_checked():
    with pytest.raises(ValueError, match='max_load'):
        HealthConfig(max_load=1.5).validate()


# --- a node's report over DDS ----------------------------------------------------------------

@pytest.mark.graph
def test_a_node_publishes_its_health_on_diagnostics(ros_env):
    from diagnostic_msgs.msg import DiagnosticArray

    listener = Listener('health_test_listener', {'/diagnostics': DiagnosticArray})
    node = subprocess.Popen([sys.executable, '-m', 'syba_ros.nodes.ego_motion', '--ros-args',
                             '-p', 'health.period_s:=0.2', '-p', 'health.stale_input_s:=0.5'],
                            env=ros_env, text=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    try:
        def ours():
            return [s for m in listener.messages['/diagnostics'] for s in m.status
                    if s.name == 'syba_ros/ego_motion']
        assert listener.wait_for(lambda: len(ours()) >= 3, 30.0), 'no health report'
    finally:
        listener.close()
        node.terminate()
        node.communicate(timeout=15)
    report = ours()[-1]
    values = {kv.key: kv.value for kv in report.values}
    assert report.level == b'\x01' and report.message == 'no input yet'  # WARN: no camera
    assert report.hardware_id == '/ego_motion'
    assert {'input_rate_hz', 'processing_mean_ms', 'processing_max_ms', 'load',
            'since_input_s', 'rejected', 'dropped', 'restarts'} <= set(values)
    assert float(values['input_rate_hz']) == 0.0


def test_a_bad_message_on_another_topic_is_logged_within_the_throttle():
    """
    A bad message on another topic is logged within the throttle.

    The skip line is throttled per input: a bad cloud a second after a bad image is
    logged too (rclpy's throttle per call site kept it quiet); a second bad image is not.
    """
    from types import SimpleNamespace
    from syba_ros.ros.guard import MessageGuard

    lines = []
    node = SimpleNamespace(context=SimpleNamespace(ok=lambda: True),
                           get_logger=lambda: SimpleNamespace(warning=lines.append))
    counts = NodeCounts()
    guard = MessageGuard(node, counts, SimpleNamespace(record=lambda seconds: None))

    def bad(msg):
        raise ValueError(f'bad {msg}')

    on_image, on_field = guard.wrap(bad, 'image'), guard.wrap(bad, 'motion_field')
    on_image(1), on_image(2), on_field(3)
    assert counts.rejected == {'image': 2, 'motion_field': 1}
    assert lines == ['image: skipped a message (ValueError: bad 1); 1 skipped so far',
                     'motion_field: skipped a message (ValueError: bad 3); 1 skipped so far']
