import os
import shutil
import subprocess
import sys

from conftest import bundled_bag, read_csv_rows, REPO, shifted
import cv2
import numpy as np
import pytest
from syba_ros.cli.main import main

COLUMNS = ['pair', 'stamp_ns', 'x0', 'y0', 'x1', 'y1', 'distance', 'gap', 'magnitude',
           'orientation_deg']


def run_cli(*args):
    """Run the installed entry point in a fresh interpreter: what a user sees, stderr too."""
    return subprocess.run([sys.executable, '-m', 'syba_ros.cli.main', *map(str, args)],
                          capture_output=True, text=True, timeout=120, cwd=REPO)


@pytest.fixture
def image_folder(tmp_path, scene):
    folder = tmp_path / 'frames'
    folder.mkdir()
    for k in range(3):
        cv2.imwrite(str(folder / f'{k:03d}.png'), shifted(scene, 3 * k, 0))
    return folder


def test_folder_gives_csv_frames_and_summary(image_folder, tmp_path, capsys):
    out = tmp_path / 'out'
    assert main(['field', str(image_folder), '-o', str(out)]) == 0
    rows = read_csv_rows(out / 'motion_field.csv')
    assert list(rows[0].keys()) == COLUMNS
    assert {row['pair'] for row in rows} == {'0', '1'}
    moving_right = [r for r in rows if abs(float(r['x1']) - float(r['x0']) - 3) < 0.2]
    assert len(moving_right) > 0.9 * len(rows)
    assert all(abs(float(r['orientation_deg']) - 90) < 5 for r in moving_right)
    assert sorted(p.name for p in (out / 'frames').iterdir()) == ['pair_000000.png',
                                                                  'pair_000001.png']
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith('pair 0: ') and lines[-1].startswith('2 pairs')


def test_a_size_change_is_said_and_matching_starts_again(scene, tmp_path):
    """Frames 0-2 at one size, 3-5 at another: pairs 0, 1, 3 and 4, and a note for pair 2."""
    folder = tmp_path / 'frames'
    folder.mkdir()
    for k in range(6):
        image = shifted(scene, 3 * k, 0)
        cv2.imwrite(str(folder / f'{k:03d}.png'), image if k < 3 else image[:, :-40])
    result = run_cli('field', folder, '-o', tmp_path / 'out', '--frames', 'none', '--quiet')
    assert result.returncode == 0, result.stderr
    height, width = scene.shape[:2]
    assert result.stderr.splitlines() == [
        f'syba_ros: note: {folder}: frame 3 is {width - 40}x{height}, the one before '
        f'{width}x{height}: no field for pair 2; matching starts again']
    rows = read_csv_rows(tmp_path / 'out' / 'motion_field.csv')
    assert {row['pair'] for row in rows} == {'0', '1', '3', '4'}


def test_frames_too_small_for_a_region_are_said(tmp_path):
    """A 20x20 video gives pairs without vectors: said once, not silently."""
    folder = tmp_path / 'tiny'
    folder.mkdir()
    for k in range(3):
        cv2.imwrite(str(folder / f'{k}.png'), np.full((20, 20), 40 * k, np.uint8))
    result = run_cli('field', folder, '-o', tmp_path / 'out', '--frames', 'none', '--quiet')
    assert result.returncode == 0, result.stderr
    assert result.stderr.splitlines() == [
        f'syba_ros: note: {folder}: frame 0 is 20x20, smaller than the 30x30 feature region: '
        f'no vectors at this size']


def test_an_unreadable_image_in_a_folder_is_skipped_and_named(scene, tmp_path):
    """
    An unreadable image in a folder is skipped and named.

    One bad file costs its frame, not the run: the frames around it still pair up, and the
    note names the file.
    """
    folder = tmp_path / 'frames'
    folder.mkdir()
    for k in range(5):
        cv2.imwrite(str(folder / f'{k:03d}.png'), shifted(scene, 3 * k, 0))
    (folder / '002.png').write_bytes(b'not a png')
    result = run_cli('field', folder, '-o', tmp_path / 'out', '--frames', 'none', '--quiet')
    assert result.returncode == 0, result.stderr
    assert result.stderr.splitlines() == [
        f'syba_ros: note: {folder}: 1 undecodable frames skipped (002.png); 002.png: not a '
        'file OpenCV decodes as an image']
    rows = read_csv_rows(tmp_path / 'out' / 'motion_field.csv')
    assert {row['pair'] for row in rows} == {'0', '1', '2'}
    shifts = {row['pair']: round(float(row['x1']) - float(row['x0'])) for row in rows}
    assert shifts == {'0': 3, '1': 6, '2': 3}  # 001 -> 003 moved twice as far


def test_an_input_shorter_than_its_header_is_said(scene, capsys):
    """A video whose container lists more frames than it gives (a truncated file)."""
    from argparse import Namespace
    from syba_ros.cli.common import frames_and_fields
    from syba_ros.core.field_estimator import MotionFieldEstimator
    from syba_ros.io.frames import Frame

    class Truncated:
        skipped = []

        def __len__(self):
            return 10

        def __iter__(self):
            return (Frame(k, k, shifted(scene, k, 0)) for k in range(4))

    args = Namespace(input='clip.mp4', max_frames=0, quiet=True)
    fields = [f for _, f, _ in frames_and_fields(Truncated(), MotionFieldEstimator(), args)]
    assert len(fields) == 4 and fields[0] is None and all(f is not None for f in fields[1:])
    assert capsys.readouterr().err.splitlines() == [
        'syba_ros: note: clip.mp4: the input ended after 4 frames; its header lists 10 '
        '(truncated?)']
    list(frames_and_fields(Truncated(), MotionFieldEstimator(), Namespace(
        input='clip.mp4', max_frames=3, quiet=True)))
    assert capsys.readouterr().err == ''  # stopped by --max-frames: nothing lost


@pytest.mark.parametrize('command, folders', [('field', ['frames']), ('ego', ['depth', 'plots'])])
def test_a_failed_run_keeps_the_earlier_folders_and_a_rerun_replaces_them(command, folders, scene,
                                                                          tmp_path, monkeypatch,
                                                                          capsys):
    """
    A failed run keeps the earlier folders and a rerun replaces them.

    Image folders of an output are swapped in whole: a run that fails midway leaves the
    earlier run's files as they were, a shorter rerun leaves none of the longer run's.
    """
    from itertools import islice
    from syba_ros.errors import InputError
    from syba_ros.io.frames import ImageFolder

    frames = tmp_path / 'in'
    frames.mkdir()
    for k in range(5):
        cv2.imwrite(str(frames / f'{k:03d}.png'), shifted(scene, 3 * k, 0))
    plots = ['--plots'] if command == 'ego' else []
    out = tmp_path / 'out'

    def files():
        return {p.relative_to(out): p.read_bytes() for p in out.rglob('*') if p.is_file()}

    (frames / '004.png').rename(tmp_path / '004.png')
    assert main([command, str(frames), '-o', str(out), '--quiet', *plots]) == 0
    earlier = files()
    assert len([p for p in earlier if p.parent.name == folders[0]]) == 3
    (tmp_path / '004.png').rename(frames / '004.png')
    readable = ImageFolder.__iter__

    def failing_after_four_frames(source):  # as a disk that fails midway
        yield from islice(readable(source), 4)
        raise InputError(f'{frames / "004.png"}: read error')

    with monkeypatch.context() as patch:
        patch.setattr(ImageFolder, '__iter__', failing_after_four_frames)
        assert main([command, str(frames), '-o', str(out), '--quiet', *plots]) == 2
    assert 'read error' in capsys.readouterr().err
    assert files() == earlier
    for name in ('004.png', '003.png'):
        (frames / name).unlink()
    assert main([command, str(frames), '-o', str(out), '--quiet', *plots]) == 0
    for folder in folders:
        assert sorted(p.name for p in (out / folder).iterdir()) == ['pair_000000.png',
                                                                    'pair_000001.png']
    assert not [p for p in out.iterdir() if p.name.startswith('.')]


def test_a_rerun_with_other_outputs_removes_the_earlier_ones(image_folder, tmp_path):
    """
    A rerun with other outputs removes the earlier ones.

    After a run succeeds the folder holds its outputs only: no frames/ from an earlier
    --frames both beside a --frames none CSV, no plots/ from an earlier --plots.
    """
    out = tmp_path / 'out'
    assert main(['field', str(image_folder), '-o', str(out), '--quiet', '--frames', 'both']) == 0
    assert (out / 'frames').is_dir() and (out / 'field.mp4').exists()
    assert main(['field', str(image_folder), '-o', str(out), '--quiet', '--frames', 'video']) == 0
    assert not (out / 'frames').exists() and (out / 'field.mp4').exists()
    assert main(['field', str(image_folder), '-o', str(out), '--quiet', '--frames', 'none']) == 0
    assert sorted(p.name for p in out.iterdir()) == ['motion_field.csv']
    assert main(['ego', str(image_folder), '-o', str(out), '--quiet', '--plots']) == 0
    assert (out / 'plots').is_dir()
    assert main(['ego', str(image_folder), '-o', str(out), '--quiet']) == 0
    assert not (out / 'plots').exists() and (out / 'depth').is_dir()


def test_a_video_from_a_bag_plays_at_the_bag_rate(tmp_path):
    """
    A video from a bag plays at the bag rate.

    The bag's frame period comes from its log times: the 25 Hz highway clip gives a 25 fps
    video (it used to be the 10 fps fallback).
    """
    bag = bundled_bag('highway_passing')
    out = tmp_path / 'out'
    assert main(['field', str(bag), '-o', str(out), '--quiet', '--frames', 'video',
                 '--max-frames', '3']) == 0
    video = cv2.VideoCapture(str(out / 'field.mp4'))
    assert video.get(cv2.CAP_PROP_FPS) == pytest.approx(25.0)
    video.release()


def test_quiet_prints_nothing(image_folder, tmp_path, capsys):
    assert main(['field', str(image_folder), '-o', str(tmp_path / 'o'), '--quiet',
                 '--frames', 'none']) == 0
    assert capsys.readouterr().out == ''


def float_images(folder):
    """Return a folder of float32 TIFFs, which OpenCV reads but the pipeline does not take."""
    folder.mkdir()
    for k in range(2):
        cv2.imwrite(str(folder / f'{k}.tiff'), np.full((60, 80), 0.5, np.float32))
    return folder


@pytest.mark.slow
@pytest.mark.parametrize('make_input,reason', [
    (lambda tmp: tmp / 'missing', 'no such file'),
    (lambda tmp: (tmp / 'empty').mkdir() or tmp / 'empty', 'no images'),
    (lambda tmp: (tmp / 'notes.txt').write_text('hello') and tmp / 'notes.txt',
     'not an image folder'),
    (lambda tmp: (tmp / 'broken.mp4').write_bytes(b'\0' * 100) and tmp / 'broken.mp4',
     'not a readable video'),
    (lambda tmp: (tmp / 'broken.mcap').write_bytes(b'garbage') and tmp / 'broken.mcap',
     'not a readable rosbag2'),
    (lambda tmp: '', 'argument input: expected a path, got an empty string'),
    (lambda tmp: float_images(tmp / 'float'),
     'float: frame 0: need a non-empty uint8/uint16 image'),
])
def test_bad_input_exits_nonzero_with_one_line(tmp_path, make_input, reason):
    result = run_cli('field', make_input(tmp_path), '-o', tmp_path / 'out')
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert reason in result.stderr and 'Traceback' not in result.stderr


def test_bad_option_value_is_one_line(image_folder, tmp_path):
    result = run_cli('field', image_folder, '-o', tmp_path / 'out', '--max-keypoints', '0')
    assert result.returncode == 2 and 'max_keypoints' in result.stderr
    assert 'Traceback' not in result.stderr


def test_bundled_bag(tmp_path):
    bag = bundled_bag('kitti_right_turn')
    out = tmp_path / 'out'
    assert main(['field', str(bag), '-o', str(out), '--max-frames', '3', '--quiet',
                 '--frames', 'none']) == 0
    rows = read_csv_rows(out / 'motion_field.csv')
    assert {row['pair'] for row in rows} == {'0', '1'}
    # A right turn: the scene moves left.
    left = [r for r in rows if -135 < float(r['orientation_deg']) < -45]
    assert len(left) > 0.8 * len(rows)


def copy_bag(tmp_path):
    import shutil
    bag = bundled_bag('kitti_right_turn')
    copy = tmp_path / 'bag'
    shutil.copytree(bag, copy)
    return copy


def test_truncated_bag_fails_cleanly_and_keeps_earlier_output(tmp_path, image_folder):
    out = tmp_path / 'out'
    assert main(['field', str(image_folder), '-o', str(out), '--quiet', '--frames', 'none']) == 0
    before = (out / 'motion_field.csv').read_bytes()
    bag = copy_bag(tmp_path)
    mcap = next(bag.glob('*.mcap'))
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    result = run_cli('field', bag, '-o', out, '--quiet', '--frames', 'none')
    assert result.returncode == 2, result.stdout + result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and 'Traceback' not in result.stderr
    assert (out / 'motion_field.csv').read_bytes() == before  # nothing half-written
    assert not any(p.name.startswith('.') for p in out.iterdir())  # no temporary left behind


def test_bag_without_the_topic_names_the_topics(tmp_path):
    result = run_cli('field', copy_bag(tmp_path), '-o', tmp_path / 'out', '--topic', '/nope')
    assert result.returncode == 2
    assert "no image topic '/nope'" in result.stderr and '/camera/image_raw' in result.stderr


def test_boolean_settings_switch_both_ways(tmp_path):
    bag = bundled_bag('kitti_right_turn')
    counts = {}
    for value in ('true', 'false'):
        out = tmp_path / value
        assert main(['field', str(bag), '-o', str(out), '--quiet', '--frames', 'none',
                     '--max-frames', '2', '--refine', value]) == 0
        counts[value] = len(read_csv_rows(out / 'motion_field.csv'))
    assert counts['false'] > counts['true']  # the polish drops doubtful matches
    result = run_cli('field', bag, '-o', tmp_path / 'x', '--refine', 'maybe')
    assert result.returncode == 2 and 'expected true or false' in result.stderr


@pytest.mark.slow
@pytest.mark.parametrize('fps', ['0', 'nan', '-3', '1e-300', '1e300'])
def test_a_frame_rate_that_is_no_rate_is_a_one_line_error(image_folder, tmp_path, fps):
    result = run_cli('field', image_folder, '-o', tmp_path / 'out', '--fps', fps)
    assert result.returncode == 2
    assert result.stderr.strip() == ('syba_ros field: error: argument --fps: expected a '
                                     f"number from 1e-06 to 1e+06, got '{fps}'")


def test_a_single_frame_leaves_no_csv(image_folder, tmp_path):
    for image in sorted(image_folder.iterdir())[1:]:
        image.unlink()
    result = run_cli('field', image_folder, '-o', tmp_path / 'out')
    assert result.returncode == 2 and 'fewer than two frames' in result.stderr
    assert not (tmp_path / 'out' / 'motion_field.csv').exists()


def test_csv_angles_stay_in_range_after_rounding():
    """-179.96 deg rounds to 180.0 in the csv, not to -180.0 (outside (-180, 180])."""
    import csv
    import io

    from syba_ros.cli.field import write_field_rows
    from syba_ros.core.motion_field import MotionField

    motion = MotionField(np.float32([[100, 100]]), np.float32([[99.999, 102]]),
                         np.zeros(1, np.int32), np.zeros(1, np.int32), (200, 200))
    assert -180 < motion.orientation_deg[0] < -179.95
    text = io.StringIO()
    write_field_rows(csv.writer(text), 0, 0, motion)
    assert text.getvalue().strip().endswith(',180.0')


def test_a_video_that_cannot_be_written_fails_in_one_line_and_leaves_nothing(
        image_folder, tmp_path, monkeypatch, capsys):
    """A writer OpenCV cannot open (no codec, say)."""
    import syba_ros.io.outputs as outputs

    class Unopened:
        def __init__(self, *args):
            pass

        def isOpened(self):
            return False

    monkeypatch.setattr(outputs.cv2, 'VideoWriter', Unopened)
    assert main(['field', str(image_folder), '-o', str(tmp_path / 'out'), '--frames', 'video',
                 '--quiet']) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert 'cannot write a 320x240 video at 10 fps' in line, line
    assert not (tmp_path / 'out').exists()  # the run made it, and leaves it not even empty


@pytest.mark.slow
@pytest.mark.parametrize('fps, plays_at', [(100000.0, 120.0), (0.001, 1.0), (25.0, 25.0)])
def test_the_video_plays_at_the_streams_rate_kept_within_what_mp4v_plays(
        image_folder, tmp_path, fps, plays_at):
    """
    The video plays at the streams rate kept within what mp4v plays.

    0.001 and 100000 fps failed to open the writer at the first frame, after OpenCV's own
    error lines; the stamps (and so any time in seconds) keep the stream's real rate.
    """
    result = run_cli('field', image_folder, '-o', tmp_path / 'out', '--frames', 'video',
                     '--fps', fps, '--quiet')
    assert result.returncode == 0 and not result.stderr, result.stderr
    video = cv2.VideoCapture(str(tmp_path / 'out' / 'field.mp4'))
    assert video.get(cv2.CAP_PROP_FPS) == pytest.approx(plays_at, rel=1e-3)
    assert video.get(cv2.CAP_PROP_FRAME_COUNT) == len(list(image_folder.iterdir())) - 1
    stamps = {row['stamp_ns'] for row in read_csv_rows(tmp_path / 'out' / 'motion_field.csv')}
    assert str(round(1e9 / fps)) in stamps  # pair 0 ends at frame 1, one period in


def test_sigterm_stops_a_run_like_ctrl_c_and_leaves_no_partial_file(tmp_path):
    import signal

    from helpers import wait_until

    bag = bundled_bag('highway_passing')
    out = tmp_path / 'out'
    run = subprocess.Popen([sys.executable, '-m', 'syba_ros.cli.main', 'field', str(bag), '-o',
                            str(out), '--quiet'], cwd=REPO, stderr=subprocess.PIPE, text=True)
    wait_until(lambda: list(out.glob('.*.partial*')), 60.0)  # the run writes its outputs
    run.send_signal(signal.SIGTERM)
    _, err = run.communicate(timeout=60)
    # 130 from our handler. Now and then CPython ends the process by SIGINT instead: when the
    # interrupt passes through a string exec (a library building a dataclass or namedtuple as
    # the stream starts), run_eval_code_obj sets the runtime's unhandled-KeyboardInterrupt flag
    # although main() catches it, and Py_RunMain honours that flag under `python -m` (the
    # console script exits 130). A shell shows 130 either way; the run stopped and cleaned up.
    assert run.returncode in (130, -signal.SIGINT), err
    assert 'syba_ros: interrupted' in err and 'Traceback' not in err
    assert not list(out.rglob('*.partial*')) and not (out / 'motion_field.csv').exists()


def test_a_video_keeps_every_frame_when_the_size_changes(tmp_path):
    """A video has one size: later frames of another size are scaled to it, not dropped."""
    from syba_ros.io.outputs import AtomicVideo

    video = AtomicVideo(tmp_path / 'v.mp4', 10.0)
    for k in range(6):
        video.write(np.full((120, 160, 3) if k < 3 else (240, 320, 3), 40 * k, np.uint8))
    video.close()
    capture = cv2.VideoCapture(str(tmp_path / 'v.mp4'))
    frames = 0
    while capture.read()[0]:
        frames += 1
    assert frames == 6


def test_a_video_that_does_not_read_back_whole_is_an_error(image_folder, tmp_path,
                                                           monkeypatch, capsys):
    """
    A video that does not read back whole is an error.

    OpenCV's writer says nothing when the disk fills up: the video must read back with
    every frame, or the run fails and leaves no field.mp4.
    """
    real = cv2.VideoWriter

    class FullDisk:  # keeps only the first frame, like a writer whose disk filled up
        def __init__(self, *args):
            self.writer, self.frames = real(*args), 0

        def isOpened(self):
            return self.writer.isOpened()

        def write(self, image):
            self.frames += 1
            if self.frames == 1:
                self.writer.write(image)

        def release(self):
            self.writer.release()

    out = tmp_path / 'out'
    assert main(['field', str(image_folder), '-o', str(out), '--quiet', '--frames', 'both',
                 '--max-frames', '2']) == 0
    earlier = {p.relative_to(out): p.read_bytes() for p in out.rglob('*') if p.is_file()}
    monkeypatch.setattr(cv2, 'VideoWriter', FullDisk)
    assert main(['field', str(image_folder), '-o', str(out), '--quiet', '--frames', 'both']) == 2
    assert 'the video holds 1 of its 2 frames' in capsys.readouterr().err
    # nothing of the failed run is put in place, the CSV and frames/ included
    assert {p.relative_to(out): p.read_bytes() for p in out.rglob('*') if p.is_file()} == earlier


@pytest.mark.parametrize('command, folder', [('field', 'frames'), ('ego', 'plots'),
                                             ('ego', 'depth')])
def test_an_input_that_is_one_of_the_outputs_is_refused(command, folder, image_folder, tmp_path,
                                                        capsys):
    """`field OUT/frames -o OUT` would replace (or, with --frames none, remove) its own input."""
    out = tmp_path / 'out'
    inside = out / folder
    inside.mkdir(parents=True)
    for image in image_folder.iterdir():
        (inside / image.name).write_bytes(image.read_bytes())
    before = sorted(p.name for p in inside.iterdir())
    assert main([command, str(inside), '-o', str(out), '--quiet']) == 2
    assert 'the input is the output' in capsys.readouterr().err
    assert sorted(p.name for p in inside.iterdir()) == before


@pytest.mark.parametrize('kind', ['with a file of its own', 'empty', 'a symlink'])
def test_a_folder_of_the_user_s_own_with_an_output_name_is_not_removed(kind, image_folder,
                                                                       tmp_path):
    """Only a folder of our pair_*.png goes: the user's own, an empty one or a link stays."""
    out = tmp_path / 'out'
    out.mkdir()
    if kind == 'a symlink':
        (tmp_path / 'elsewhere').mkdir()
        (tmp_path / 'elsewhere' / 'pair_000000.png').write_bytes(b'mine')
        (out / 'frames').symlink_to(tmp_path / 'elsewhere')
    else:
        (out / 'frames').mkdir()
        if kind == 'with a file of its own':
            (out / 'frames' / 'notes.txt').write_text('mine')
    assert main(['field', str(image_folder), '-o', str(out), '--quiet', '--frames', 'none']) == 0
    assert (out / 'frames').exists()
    if kind == 'a symlink':
        assert (tmp_path / 'elsewhere' / 'pair_000000.png').read_bytes() == b'mine'


def test_an_output_folder_taken_by_a_file_fails_before_the_run(image_folder, tmp_path, capsys):
    out = tmp_path / 'out'
    out.mkdir()
    (out / 'frames').write_text('mine')
    assert main(['field', str(image_folder), '-o', str(out), '--quiet']) == 2
    assert 'is a file, not a folder' in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ['frames']
    assert (out / 'frames').read_text() == 'mine'


def test_an_interrupt_while_the_outputs_are_put_in_place_lands_after_them(image_folder, tmp_path,
                                                                          monkeypatch):
    """
    An interrupt while the outputs are put in place lands after them.

    Ctrl-C while an earlier run's frames/ is being removed (seconds, for a long run) waits
    until the last rename: the folder then holds the new run's outputs only, never the new
    frames and video beside the old CSV, and no hidden leftover.
    """
    import os
    import signal

    from syba_ros.io import outputs

    out = tmp_path / 'out'
    assert main(['field', str(image_folder), '-o', str(out), '--quiet', '--frames', 'both',
                 '--max-frames', '2']) == 0
    real_rmtree = outputs.shutil.rmtree

    def interrupted_rmtree(path, *args, **kwargs):
        if str(path).endswith('.earlier') and os.path.exists(path):
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C now, in the middle of the commit
        return real_rmtree(path, *args, **kwargs)

    monkeypatch.setattr(outputs.shutil, 'rmtree', interrupted_rmtree)
    assert main(['field', str(image_folder), '-o', str(out), '--quiet', '--frames', 'both']) == 130
    assert {row['pair'] for row in read_csv_rows(out / 'motion_field.csv')} == {'0', '1'}
    assert sorted(p.name for p in (out / 'frames').iterdir()) == ['pair_000000.png',
                                                                  'pair_000001.png']
    video = cv2.VideoCapture(str(out / 'field.mp4'))
    assert video.get(cv2.CAP_PROP_FRAME_COUNT) == 2
    video.release()
    assert not [p for p in out.iterdir() if p.name.startswith('.')]


# --- names, folders and encodings a run cannot use as they are ------------------------------

NOT_UTF8 = os.fsdecode(b'caf\xe9')  # a Latin-1 name: its stray byte is a surrogate in Python


def test_an_image_whose_name_is_not_utf8_is_read_like_any_other(image_folder, tmp_path,
                                                                capsys):
    """Such a name segfaulted OpenCV (exit 139, partial files left)."""
    folder = tmp_path / 'latin1'
    folder.mkdir()
    files = sorted(image_folder.iterdir())[:3]
    for file, name in zip(files, ['000.png', '001.png', f'{NOT_UTF8}.png']):
        shutil.copy(file, folder / name)
    assert main(['field', str(folder), '-o', str(tmp_path / 'out'), '--quiet']) == 0
    assert {row['pair'] for row in read_csv_rows(tmp_path / 'out' / 'motion_field.csv')} == {
        '0', '1'}


def test_a_video_or_video_output_whose_name_is_not_utf8_is_refused_in_one_line(
        image_folder, tmp_path, capsys):
    video = tmp_path / f'{NOT_UTF8}.avi'
    writer = cv2.VideoWriter(str(tmp_path / 'clip.avi'), cv2.VideoWriter_fourcc(*'MJPG'), 10.0,
                             (320, 240))
    for file in sorted(image_folder.iterdir())[:3]:
        writer.write(cv2.imread(str(file)))
    writer.release()
    (tmp_path / 'clip.avi').rename(video)
    assert main(['field', str(video), '-o', str(tmp_path / 'out'), '--quiet']) == 2
    out = tmp_path / f'out_{NOT_UTF8}'
    assert main(['field', str(image_folder), '-o', str(out), '--frames', 'both']) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2 and all('not valid UTF-8' in line for line in lines), lines
    assert not (tmp_path / 'out').exists() and not out.exists()
    assert main(['field', str(image_folder), '-o', str(out), '--frames', 'png', '--quiet']) == 0
    assert len(list((out / 'frames').glob('pair_*.png'))) == len(list(image_folder.iterdir())) - 1


@pytest.mark.parametrize('command, folder', [('field', 'frames'), ('ego', 'depth')])
def test_a_folder_of_the_users_where_an_output_folder_goes_is_never_replaced(
        image_folder, tmp_path, capsys, command, folder):
    """
    A folder of the users where an output folder goes is never replaced.

    `-o` at a project folder with its own depth/ or frames/: the run used to replace it
    with its images and delete what was in it.
    """
    out = tmp_path / 'project'
    (out / folder).mkdir(parents=True)
    (out / folder / 'calib.txt').write_text('mine')
    assert main([command, str(image_folder), '-o', str(out), '--quiet']) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert 'holds files that are not syba_ros output' in line, line
    assert (out / folder / 'calib.txt').read_text() == 'mine'
    assert sorted(p.name for p in out.iterdir()) == [folder]  # nothing else written


@pytest.mark.parametrize('name, frames', [('motion_field.csv', 'both'), ('field.mp4', 'video')])
def test_a_folder_where_an_output_file_goes_is_refused_before_the_run(image_folder, tmp_path,
                                                                      capsys, name, frames):
    """
    A folder where an output file goes is refused before the run.

    It failed only when that file was put in place, after every frame (the CSV: after the
    frames and video were in place).
    """
    (tmp_path / 'out' / name).mkdir(parents=True)
    assert main(['field', str(image_folder), '-o', str(tmp_path / 'out'), '--frames', frames,
                 '--quiet']) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert f'{name}: is a folder, not a file' in line, line
    assert sorted(p.name for p in (tmp_path / 'out').iterdir()) == [name]


def test_a_bag_of_an_encoding_syba_cannot_read_says_which(scene, tmp_path, capsys):
    """
    A bag of an encoding syba cannot read says which.

    Every message of a Bayer camera is undecodable: the error said only 'fewer than two
    frames' for a bag of four.
    """
    from helpers import write_image_bag

    bag = write_image_bag(tmp_path / 'bayer', [(k, k, scene) for k in range(1, 5)],
                          encoding='bayer_rggb8')
    assert main(['field', str(bag), '-o', str(tmp_path / 'out'), '--quiet']) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert 'fewer than two frames (4 undecodable; message 0: ' in err, err
    assert "'bayer_rggb8'" in err, err


@pytest.mark.parametrize('command, folder', [('field', 'frames'), ('ego', 'depth')])
def test_a_file_managers_metadata_does_not_make_an_output_folder_the_users(
        image_folder, tmp_path, command, folder):
    """
    A file managers metadata does not make an output folder the users.

    A file manager's .DS_Store or .directory in an earlier run's image folder: the folder
    is still the tool's to replace.
    """
    out = tmp_path / 'out'
    assert main([command, str(image_folder), '-o', str(out), '--quiet']) == 0
    (out / folder / '.DS_Store').write_bytes(b'finder')
    (out / folder / '.directory').write_text('[Dolphin]')
    assert main([command, str(image_folder), '-o', str(out), '--quiet']) == 0
    assert sorted(p.name for p in (out / folder).iterdir())[0].startswith('pair_')


def test_a_link_where_an_output_folder_goes_is_refused_before_the_run(image_folder, tmp_path,
                                                                      capsys):
    """
    A link where an output folder goes is refused before the run.

    Replacing a link moved the link and left one the next run could not remove: every later
    run failed after all its frames.
    """
    out = tmp_path / 'out'
    (tmp_path / 'elsewhere').mkdir()
    out.mkdir()
    (out / 'frames').symlink_to(tmp_path / 'elsewhere')
    assert main(['field', str(image_folder), '-o', str(out), '--quiet']) == 2
    assert 'is a link; pick another output folder' in capsys.readouterr().err
    assert (out / 'frames').is_symlink() and not list((tmp_path / 'elsewhere').iterdir())


@pytest.mark.parametrize('command, flag', [('field', ['--max-width', '640']),
                                           ('monitor', ['--max-width=640'])])
def test_a_renamed_option_is_refused_with_its_successor_named(tmp_path, capsys, command, flag):
    """The old ``--max-width`` is refused in one line naming ``--max-pixels``; nothing written."""
    out = tmp_path / 'out'
    assert main([command, str(tmp_path / 'clip.mp4'), *flag, '-o', str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and '--max-width is now --max-pixels' in err[0], err
    assert not out.exists()


def test_a_file_named_like_the_renamed_option_is_read_as_a_file(tmp_path, capsys):
    """After ``--`` an argument named ``--max-width`` is the input's path, not the old option."""
    assert main(['field', '-o', str(tmp_path / 'out'), '--', '--max-width']) == 2
    err = capsys.readouterr().err
    assert 'is now' not in err and '--max-width' in err, err
