"""Test how the monitor's benchmark feeds the monitor: as the CLI and the node do."""
import pytest

from syba_ros.bench.monitor import run_pairs
from syba_ros.core.field_estimator import FieldConfig
from syba_ros.core.monitor import SurroundMonitor
from syba_ros.sim.scene import Scene


def test_each_field_is_monitored_with_the_frame_it_starts_on(monkeypatch):
    """A field that starts frames back (a keyframe, a skipped repeat) is not given the last one."""
    seen = []
    update = SurroundMonitor.update

    def spy(self, prev_image, image, field, stamp_ns, previous_stamp_ns=None):
        seen.append((prev_image, previous_stamp_ns))
        return update(self, prev_image, image, field, stamp_ns, previous_stamp_ns)

    monkeypatch.setattr(SurroundMonitor, 'update', spy)
    frames = list(Scene('empty', frames=7))
    # every field spans from the last kept frame, kept every 3rd frame at most
    config = FieldConfig(keyframe_frames=3, keyframe_motion_px=100.0)
    ended = [frame.index for frame, _, _ in run_pairs(frames, field_config=config)]
    assert ended == [1, 2, 3, 4, 5, 6]
    starts = [0, 0, 0, 3, 3, 3]
    assert [stamp for _, stamp in seen] == [frames[i].stamp_ns for i in starts]
    assert all(image is frames[i].image for (image, _), i in zip(seen, starts))


def test_a_scenario_filmed_at_another_rate_is_the_same_drive_in_time():
    """At 50 fps the car and the camera are where they were at 25 fps, at the same time."""
    import numpy as np
    from syba_ros.bench.monitor import filmed_at

    own, fast, slow = (filmed_at('changing_lane', fps) for fps in (25.0, 50.0, 12.5))
    assert (len(own), len(fast), len(slow)) == (40, 80, 20)
    assert fast.ego_speed * 50.0 == own.ego_speed * 25.0 == slow.ego_speed * 12.5
    (trajectory, _), = own.vehicles
    (twice, _), = fast.vehicles
    (half, _), = slow.vehicles
    np.testing.assert_allclose(twice.x[::2], trajectory.x)
    np.testing.assert_allclose(twice.z_rear[::2], trajectory.z_rear)
    np.testing.assert_allclose(half.x, trajectory.x[::2])


def test_a_scenario_without_a_vehicle_has_no_trajectory_to_film():
    """`empty` has no car: asking for its car's drive names the scenarios that have one."""
    import pytest
    from syba_ros.bench.monitor import filmed_at

    with pytest.raises(ValueError, match="no vehicle trajectory for 'empty'") as raised:
        filmed_at('empty', 50.0)
    assert 'passing' in str(raised.value) and 'empty' not in str(raised.value).split(';')[1]


def test_a_rear_end_replay_is_filmed_at_the_rate_asked_for(monkeypatch):
    """The same approach at 50 fps: twice the frames, its truth per frame of that rate."""
    import syba_ros.bench.monitor as bench
    from syba_ros.sim.rear_end import rear_end

    filmed = []

    def no_pairs(scene, config=None, field_config=None):
        filmed.append((scene.fps, scene.frames))
        return iter(())

    monkeypatch.setattr(bench, 'run_pairs', no_pairs)
    frames = [bench.rear_end_replay('stationary', 75.0, fps=fps)[3] for fps in (25.0, 50.0)]
    assert frames == [rear_end('stationary', 75.0).frames,
                      rear_end('stationary', 75.0, fps=50.0).frames]
    assert filmed == [(25.0, frames[0]), (50.0, frames[1])]
    assert abs(frames[1] - 2 * frames[0]) <= 2


def test_the_labelled_shares_carry_their_95_percent_wilson_interval():
    """
    Test the labelled tables' interval of a share of a few boxes.

    7 true boxes of 8 are 87.5 %, 53-98 % (so the 90 % target is within reach of chance);
    0 of 10 is 0-28 %, 10 of 10 72-100 %, never outside [0, 1]; each interval holds its share
    and narrows as the boxes grow (70 of 80: 78-93 %). None of none.
    """
    from syba_ros.bench.monitor import _share, wilson_interval

    for hits, total, low, high in ((7, 8, 0.529, 0.978), (0, 10, 0.0, 0.278),
                                   (10, 10, 0.722, 1.0), (70, 80, 0.785, 0.931)):
        interval = wilson_interval(hits, total)
        assert interval == pytest.approx((low, high), abs=1e-3)
        assert interval[0] <= hits / total <= interval[1]
    assert _share(7, 8) == '87.5% (7/8, 53-98)'
    assert _share(0, 0) == '-' and all(v != v for v in wilson_interval(0, 0))
