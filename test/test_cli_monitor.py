"""`syba_ros monitor` in-process on a small synthetic clip."""
import csv

import cv2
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


def test_writes_detections_homography_and_video(clip, tmp_path, capsys):
    out = tmp_path / 'out'
    assert main(['monitor', str(clip), '-o', str(out), '--fps', '25']) == 0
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


def test_a_single_frame_exits_2_and_leaves_no_csv(clip, tmp_path, capsys):
    import shutil

    single = tmp_path / 'single'
    single.mkdir()
    shutil.copy(sorted(clip.iterdir())[0], single)
    assert main(['monitor', str(single), '-o', str(tmp_path / 'out'), '--quiet']) == 2
    assert 'fewer than two frames' in capsys.readouterr().err
    assert not (tmp_path / 'out').exists()  # not even the folder the run made


def test_pairs_are_numbered_as_field_numbers_them(tmp_path):
    """Frames 0-4 at one size, 5-9 cropped: no pair 4 (a new size starts matching again), and
    homography.csv's pairs are those of motion_field.csv (they counted the pairs processed:
    5 where field says 5 was 4 here, and a join on `pair` mismatched rows)."""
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
