"""Test how the monitor's benchmark feeds the monitor: as the CLI and the node do."""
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
