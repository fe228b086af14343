"""`syba_ros monitor` in-process on a small synthetic clip."""
import csv

import cv2
import numpy as np
import pytest
from syba_ros.cli.main import main
from syba_ros.sim.scene import Scene


@pytest.fixture(scope='module')
def clip(tmp_path_factory):
    folder = tmp_path_factory.mktemp('frames')
    for frame in Scene('passing', moving_camera=False, frames=10):
        cv2.imwrite(str(folder / f'{frame.index:04d}.png'), frame.image)
    return folder


def rows(path):
    with open(path, newline='') as handle:
        return list(csv.DictReader(handle))


@pytest.mark.slow
def test_writes_detections_homography_and_video(clip, tmp_path, capsys):
    out = tmp_path / 'out'
    # 10 frames at 25 Hz are 0.4 s: warnings from a track's second box (no persistence wait)
    assert main(['monitor', str(clip), '-o', str(out), '--fps', '25', '--warn-after-s', '0']) == 0
    detections = rows(out / 'detections.csv')
    assert detections, 'the passing car is reported'
    assert {'frame', 'track_id', 'x', 'y', 'width', 'height', 'event', 'level'} <= set(
        detections[0])
    assert {int(r['frame']) for r in detections} <= set(range(1, 10))
    assert {r['level'] for r in detections} <= {'WARN', 'ERROR'}
    homography = rows(out / 'homography.csv')
    assert [int(r['pair']) for r in homography] == list(range(9))
    assert all(r['status'] == 'ok' and int(r['inliers']) > 0 for r in homography)
    capture = cv2.VideoCapture(str(out / 'monitor.mp4'))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 10
    capture.release()
    assert len([line for line in capsys.readouterr().out.splitlines()
                if line.startswith('pair ')]) == 9


def test_quiet_prints_nothing(clip, tmp_path, capsys):
    assert main(['monitor', str(clip), '-o', str(tmp_path / 'q'), '--quiet',
                 '--max-frames', '3']) == 0
    assert capsys.readouterr().out == ''
    assert len(rows(tmp_path / 'q' / 'homography.csv')) == 2


def test_missing_input_exits_2(tmp_path, capsys):
    assert main(['monitor', str(tmp_path / 'nope'), '-o', str(tmp_path / 'out')]) == 2
    assert 'no such file' in capsys.readouterr().err
    assert not (tmp_path / 'out' / 'detections.csv').exists()


def test_bad_option_exits_2(clip, tmp_path):
    assert main(['monitor', str(clip), '-o', str(tmp_path / 'out'), '--min-area', '0']) == 2


def test_a_prefix_of_an_option_is_no_option(clip, tmp_path, capsys):
    """`--moving-span` (pairs, renamed `--moving-span-s`, seconds) is refused, not taken for it."""
    with pytest.raises(SystemExit) as usage_error:  # argparse's way out: exit code 2
        main(['monitor', str(clip), '-o', str(tmp_path / 'out'), '--moving-span', '1'])
    assert usage_error.value.code == 2
    assert 'unrecognized arguments: --moving-span 1' in capsys.readouterr().err
    assert not (tmp_path / 'out' / 'detections.csv').exists()


def test_a_single_frame_exits_2_and_leaves_no_csv(clip, tmp_path, capsys):
    import shutil

    single = tmp_path / 'single'
    single.mkdir()
    shutil.copy(sorted(clip.iterdir())[0], single)
    assert main(['monitor', str(single), '-o', str(tmp_path / 'out'), '--quiet']) == 2
    assert 'fewer than two frames' in capsys.readouterr().err
    assert not (tmp_path / 'out').exists()  # not even the folder the run made


@pytest.mark.slow
def test_pairs_are_numbered_as_field_numbers_them(tmp_path):
    """
    Pairs are numbered as field numbers them.

    Frames 0-4 at one size, 5-9 cropped: no pair 4 (a new size starts matching again), and
    homography.csv's pairs are those of motion_field.csv (they counted the pairs processed:
    5 where field says 5 was 4 here, and a join on `pair` mismatched rows).
    """
    folder = tmp_path / 'frames'
    folder.mkdir()
    for frame in Scene('passing', moving_camera=False, frames=10):
        image = frame.image if frame.index < 5 else frame.image[:, :-40]
        cv2.imwrite(str(folder / f'{frame.index:04d}.png'), image)
    assert main(['monitor', str(folder), '-o', str(tmp_path / 'monitor'), '--quiet']) == 0
    assert main(['field', str(folder), '-o', str(tmp_path / 'field'), '--quiet',
                 '--frames', 'none']) == 0
    monitor_pairs = [int(r['pair']) for r in rows(tmp_path / 'monitor' / 'homography.csv')]
    field_pairs = sorted({int(r['pair']) for r in rows(tmp_path / 'field' / 'motion_field.csv')})
    assert monitor_pairs == field_pairs == [0, 1, 2, 3, 5, 6, 7, 8]
    assert all(int(r['frame']) == int(r['pair']) + 1
               for r in rows(tmp_path / 'monitor' / 'homography.csv'))


@pytest.fixture(scope='module')
def truth():
    """Scene's ground truth of the clip fixture, per frame index."""
    return {frame.index: frame.truth for frame in Scene('passing', moving_camera=False, frames=10)}


def iou(a, b):
    (ax, ay, aw, ah), (bx, by, bw, bh) = a, b
    w = max(0.0, min(ax + aw, bx + bw) - max(ax, bx))
    h = max(0.0, min(ay + ah, by + bh) - max(ay, by))
    return w * h / (aw * ah + bw * bh - w * h)


def centre(box):
    return box.x + box.width / 2, box.y + box.height / 2


@pytest.mark.slow
def test_the_passing_car_is_reported_where_and_as_the_scene_says(clip, truth, tmp_path):
    """
    The passing car is reported where and as the scene says.

    Against Scene's ground truth: one track, boxes at IoU > 0.5, event 'passing', vx/vy
    the signs of the true centre's motion (right, up), vy within 1 px/frame (25 px/s) of it.
    """
    out = tmp_path / 'out'
    assert main(['monitor', str(clip), '-o', str(out), '--fps', '25', '--quiet',
                 '--warn-after-s', '0']) == 0
    detections = rows(out / 'detections.csv')
    assert len(detections) >= 6  # the car is in view and moving in every frame
    assert len({r['track_id'] for r in detections}) == 1
    for r in detections:
        frame = int(r['frame'])
        [now], [before] = truth[frame], truth[frame - 1]
        box = tuple(float(r[k]) for k in ('x', 'y', 'width', 'height'))
        assert iou(box, (now.x, now.y, now.width, now.height)) > 0.5, r
        true_vx, true_vy = np.subtract(centre(now), centre(before))
        assert true_vx > 0 and true_vy < 0  # the car pulls ahead: right and up in the image
        # the centre moves right and up (y down) as the car recedes; never the other way
        assert float(r['vx']) > 0 and float(r['vy']) <= 0, r
    assert detections[-1]['event'] == truth[9][0].event == 'passing'
    assert sum(r['event'] == 'passing' for r in detections) > len(detections) / 2
    late = [r for r in detections if int(r['frame']) >= 5]  # clear of the box's first frames
    for r in late:
        frame = int(r['frame'])
        true_vy = (centre(truth[frame][0])[1] - centre(truth[frame - 1][0])[1]) * 25.0  # px/s
        assert float(r['vy']) == pytest.approx(true_vy, abs=25.0), r
    for r in rows(out / 'homography.csv'):  # the ratio is inliers over the field's vectors
        assert float(r['inlier_ratio']) == pytest.approx(
            int(r['inliers']) / int(r['vectors']), abs=5e-5)


def test_csv_columns_are_the_monitor_result_verbatim(clip, tmp_path, monkeypatch):
    """
    CSV columns are the monitor result verbatim.

    Every detections.csv and homography.csv column is the monitor's own value (here a stub
    whose inlier ratio is not inliers / vectors and whose vx, vy differ), not recomputed; the
    monitor is told each pair's two stamps (frames 100 ms apart at the default --fps 10).
    """
    from syba_ros.cli import monitor as cli_monitor
    from syba_ros.core.monitor import MonitorResult, VehicleWarning

    homography = np.array([[1.0, 0.01, 2.5], [-0.02, 1.0, -3.0], [1e-5, 0.0, 1.0]])
    stamps = []

    class StubMonitor:
        def __init__(self, config):
            pass

        def update(self, previous, image, field, stamp_ns, previous_stamp_ns=None):
            stamps.append((previous_stamp_ns, stamp_ns))
            warning = VehicleWarning(4, 'changing_lane', 'ERROR', 10.5, 20.5, 30.0, 40.0,
                                     1.5, -2.5, 0.0123, 3.25, 2)
            return MonitorResult('ok', homography, 7, 0.125, [], [warning],
                                 np.zeros(image.shape[:2], np.uint8))

    monkeypatch.setattr(cli_monitor, 'SurroundMonitor', StubMonitor)
    out = tmp_path / 'out'
    assert main(['monitor', str(clip), '-o', str(out), '--quiet', '--max-frames', '3']) == 0
    [first, second] = rows(out / 'homography.csv')
    assert (first['status'], first['inliers'], first['inlier_ratio']) == ('ok', '7', '0.1250')
    assert int(first['vectors']) > 7 and first['detections'] == '0'
    assert [float(first[f'h{i}{j}']) for i in range(3) for j in range(3)] == pytest.approx(
        homography.ravel().tolist())
    assert stamps == [(0, 100_000_000), (100_000_000, 200_000_000)]
    detections = rows(out / 'detections.csv')
    assert [int(r['frame']) for r in detections] == [1, 2]
    assert {k: detections[0][k] for k in cli_monitor.DETECTION_COLUMNS[1:]} == {
        'track_id': '4', 'x': '10.5', 'y': '20.5', 'width': '30.0', 'height': '40.0',
        'event': 'changing_lane', 'level': 'ERROR', 'vx': '1.50', 'vy': '-2.50',
        'scale_rate': '0.0123', 'ttc_s': '3.25', 'age': '2'}


@pytest.mark.parametrize('options, fps', [(['--fps', '12'], 12.0),
                                          (['--fps', '12', '--video-fps', '5'], 5.0)])
def test_the_video_plays_at_video_fps_or_else_the_input_rate(clip, tmp_path, options, fps):
    """monitor.mp4's frame rate is --video-fps when given, else the input's (--fps here)."""
    out = tmp_path / 'out'
    assert main(['monitor', str(clip), '-o', str(out), '--quiet', '--max-frames', '3',
                 *options]) == 0
    capture = cv2.VideoCapture(str(out / 'monitor.mp4'))
    assert capture.get(cv2.CAP_PROP_FPS) == pytest.approx(fps)
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 3
    capture.release()
