"""`syba_ros ego` in-process on a few real KITTI frames and on bad input."""
import re
import shutil

from conftest import bundled_bag, KITTI, read_csv_rows, shifted, textured_scene
import cv2
from helpers import pose_yaw_rates_deg_s
import numpy as np
import pytest
from syba_ros.cli.main import main
from syba_ros.core.ego_motion import EgoMotionConfig


@pytest.fixture
def kitti_folder(tmp_path):
    source = KITTI / 'seqA_straight' / 'image_l'
    if not source.is_dir():
        pytest.skip(f'{source} not available')
    folder = tmp_path / 'frames'
    folder.mkdir()
    for file in sorted(source.glob('*.png'))[:4]:
        shutil.copy(file, folder)
    return folder


def test_ego_writes_csv_depth_and_plots(kitti_folder, tmp_path, capsys):
    out = tmp_path / 'out'
    assert main(['ego', str(kitti_folder), '-o', str(out), '--plots']) == 0
    rows = read_csv_rows(out / 'ego_motion.csv')
    assert [int(r['pair']) for r in rows] == [0, 1, 2]
    for column in ('pair', 'motion', 'confidence', 'left_peak_deg', 'right_peak_deg', 'n_left',
                   'n_right', 'abrupt', 'stamp_ns', 'median_magnitude'):
        assert column in rows[0]
    assert all(r['motion'] == 'approaching' for r in rows)
    assert all(0.0 <= float(r['confidence']) <= 1.0 for r in rows)
    assert all(float(r['left_peak_deg']) < 0 < float(r['right_peak_deg']) for r in rows)
    assert all(float(r['min_ttc_s']) == pytest.approx(float(r['min_ttc_frames']) / 10, abs=0.01)
               for r in rows)  # image folders run at --fps 10
    height, width = cv2.imread(str(next(kitti_folder.iterdir()))).shape[:2]
    for pair in range(3):
        depth = cv2.imread(str(out / 'depth' / f'pair_{pair:06d}.png'))
        assert depth.shape == (height, width, 3)
        plot = cv2.imread(str(out / 'plots' / f'pair_{pair:06d}.png'))
        assert plot.shape == (2 * height, 2 * width, 3)
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 4 and lines[0].startswith('pair 0: approaching')
    assert lines[-1].startswith('3 pairs: approaching 3; 0 abrupt')


def test_quiet_prints_only_the_summary(kitti_folder, tmp_path, capsys):
    out = tmp_path / 'out'
    assert main(['ego', str(kitti_folder), '-o', str(out), '--quiet', '--max-frames', '3']) == 0
    assert capsys.readouterr().out.strip().splitlines() == [
        f'2 pairs: approaching 2; 0 abrupt; wrote {out / "ego_motion.csv"}']
    assert not (out / 'plots').exists()
    assert len(list((out / 'depth').glob('*.png'))) == 2


def test_missing_input_exits_2(tmp_path, capsys):
    assert main(['ego', str(tmp_path / 'nowhere'), '-o', str(tmp_path / 'out')]) == 2
    assert 'no such file' in capsys.readouterr().err
    assert not (tmp_path / 'out' / 'ego_motion.csv').exists()


@pytest.mark.parametrize('option', [['--bin-width-deg', '7'], ['--depth-thresholds-px', '5', '2'],
                                    ['--min-history', str(EgoMotionConfig().history_pairs + 1)]])
def test_bad_option_exits_2(kitti_folder, tmp_path, capsys, option):
    assert main(['ego', str(kitti_folder), '-o', str(tmp_path / 'out')] + option) == 2
    assert 'error' in capsys.readouterr().err


def test_single_frame_exits_2(kitti_folder, tmp_path):
    for file in sorted(kitti_folder.iterdir())[1:]:
        file.unlink()
    assert main(['ego', str(kitti_folder), '-o', str(tmp_path / 'out')]) == 2
    assert not (tmp_path / 'out' / 'ego_motion.csv').exists()  # no empty result either


def test_bench_variants_derive_labels_exactly():
    from syba_ros.bench.ego import variant_of
    images = [np.arange(6, dtype=np.uint8).reshape(2, 3) + 10 * k for k in range(3)]
    labels = ['approaching', 'pan_right']
    mirrored, mirrored_labels = variant_of(images, labels, 'mirrored')
    assert (mirrored[0] == images[0][:, ::-1]).all()
    assert mirrored_labels == ['approaching', 'pan_left']
    backwards, backwards_labels = variant_of(images, labels, 'reversed')
    assert [b[0, 0] for b in backwards] == [20, 10, 0]
    assert backwards_labels == ['pan_left', 'receding']  # pair (2 -> 1) first
    assert variant_of(images, labels, 'mirrored+reversed')[1] == ['pan_right', 'receding']


def test_a_histogram_peak_is_drawn_on_its_bar():
    """
    A histogram peak is drawn on its bar.

    The chart runs over the bins' own circle: votes at -178 deg (the bin 175..-175 that
    wraps round past 180) and the peak line at -178 both land at the chart's right end.
    """
    from syba_ros.core.drawing import CYAN, WHITE, draw_histogram
    from syba_ros.core.ego_motion import EgoMotionConfig

    edges = EgoMotionConfig().bin_edges_deg
    histogram = np.zeros(len(edges) - 1)
    histogram[-1] = 5.0
    picture = draw_histogram(histogram, edges, (400, 200), 'left', -178.0)
    bar_columns = np.flatnonzero((picture[100] == WHITE).all(axis=1))
    peak_columns = np.flatnonzero((picture[100] == CYAN).all(axis=1))
    assert len(bar_columns) and len(peak_columns) == 1
    assert bar_columns.min() <= peak_columns[0] <= bar_columns.max() + 1
    assert bar_columns.min() > 300  # the right end of a 40..385 px chart


def test_a_histogram_with_non_finite_votes_still_draws():
    """An inf vote (a float32 length that overflowed) or an inf peak crashed the plot."""
    from syba_ros.core.drawing import draw_histogram
    from syba_ros.core.ego_motion import EgoMotionConfig

    edges = EgoMotionConfig().bin_edges_deg
    histogram = np.ones(len(edges) - 1)
    histogram[[3, 7]] = (np.inf, np.nan)
    for peak in (np.inf, np.nan, 10.0):
        assert draw_histogram(histogram, edges, (400, 200), 'left', peak).shape == (200, 400, 3)


def turn_folder(tmp_path, name, order, crop_from=None):
    """
    Copy KITTI's right-turn clip in the given frame order into tmp_path/name.

    KITTI's right-turn clip played in the given frame order into tmp_path/name: forward
    pairs pan right, a step back pans left. Frames from position `crop_from` on are cut to
    1000x360 (a resolution change; the motion in the image stays the same).
    """
    source = KITTI / 'seqB_right_turn' / 'image_l'
    if not source.is_dir():
        pytest.skip(f'{source} not available')
    folder = tmp_path / name
    folder.mkdir()
    for position, frame in enumerate(order):
        image = cv2.imread(str(source / f'{frame:06d}.png'), cv2.IMREAD_GRAYSCALE)
        if crop_from is not None and position >= crop_from:
            image = image[8:368, 120:1120]
        cv2.imwrite(str(folder / f'{position:06d}.png'), image)
    return folder


FOE_AND_TTC = ('foe_x', 'foe_y', 'min_ttc_frames', 'min_ttc_s')


def test_foe_and_time_to_contact_are_written_only_for_approaching_pairs(tmp_path):
    """
    FOE and time to contact are written only for approaching pairs.

    On a right turn (pan_right pairs) the FOE and time-to-contact columns stay empty: the
    formula assumes a camera translating forward.
    """
    folder = turn_folder(tmp_path, 'turn', [12, 13, 14, 15])
    out = tmp_path / 'out'
    assert main(['ego', str(folder), '-o', str(out), '--quiet']) == 0
    rows = read_csv_rows(out / 'ego_motion.csv')
    assert [r['motion'] for r in rows] == ['pan_right'] * 3
    for row in rows:
        assert all(row[column] == '' for column in FOE_AND_TTC), row


def test_approaching_pairs_do_get_foe_and_time_to_contact(kitti_folder, tmp_path):
    """
    Approaching pairs do get FOE and time to contact.

    The other side of the rule: driving straight, every pair has an FOE inside the frame's
    margin and a finite positive time to contact.
    """
    out = tmp_path / 'out'
    assert main(['ego', str(kitti_folder), '-o', str(out), '--quiet']) == 0
    for row in read_csv_rows(out / 'ego_motion.csv'):
        assert row['motion'] == 'approaching'
        assert all(row[column] != '' for column in FOE_AND_TTC), row
        assert float(row['min_ttc_frames']) > 0


def test_the_abrupt_column_marks_a_turn_spliced_into_the_clip(tmp_path, capsys):
    """
    The abrupt column marks a turn spliced into the clip.

    Three pairs panning right, then the clip steps back: that pair's own yaw turns left, a
    sudden change of the yaw rate against the history, abrupt = 1 with its reason; the column
    agrees with the reason and the summary count.
    """
    folder = turn_folder(tmp_path, 'splice', [12, 13, 14, 15, 14])
    out = tmp_path / 'out'
    assert main(['ego', str(folder), '-o', str(out), '--quiet']) == 0
    rows = read_csv_rows(out / 'ego_motion.csv')
    assert [r['motion'] for r in rows][:3] == ['pan_right'] * 3
    assert all(float(r['yaw_px']) > 20 for r in rows[:3]) and float(rows[3]['yaw_px']) < -20
    assert [r['abrupt'] for r in rows] == ['0', '0', '0', '1']
    before, after = map(float, re.fullmatch(r'yaw rate (\S+) -> (\S+) deg/s',
                                            rows[3]['abrupt_reason'].split('; ')[0]).groups())
    assert before > 10 and after < -10  # the uncalibrated rates, from the assumed field of view
    assert all(r['abrupt'] == str(int(bool(r['abrupt_reason']))) for r in rows)
    assert re.search(rf'^4 pairs: .*; 1 abrupt; wrote {re.escape(str(out))}/ego_motion.csv$',
                     capsys.readouterr().out.strip().splitlines()[-1])


def test_table1_marks_the_spliced_turn_as_a_class_flip(tmp_path, capsys):
    """
    Table1 marks the spliced turn as a class flip.

    The paper's rule (--method table1) on the same splice: the step back pans left, a flip
    from the pan right of the history, abrupt with its 'class' reason.
    """
    folder = turn_folder(tmp_path, 'splice', [12, 13, 14, 15, 14])
    out = tmp_path / 'out'
    assert main(['ego', str(folder), '-o', str(out), '--quiet', '--method', 'table1']) == 0
    rows = read_csv_rows(out / 'ego_motion.csv')
    assert [r['method'] for r in rows] == ['table1'] * 4
    assert [r['motion'] for r in rows] == ['pan_right'] * 3 + ['pan_left']
    assert [r['abrupt'] for r in rows] == ['0', '0', '0', '1']
    assert 'class pan_right -> pan_left' in rows[3]['abrupt_reason']
    assert all(r['yaw_px'] == '' for r in rows)  # no camera model under table1
    assert capsys.readouterr().out.strip().endswith(
        f'4 pairs: pan_left 1, pan_right 3; 1 abrupt; wrote {out / "ego_motion.csv"}')


def test_a_resolution_change_forgets_the_history(tmp_path):
    """
    A resolution change forgets the history.

    The same splice with the frames after the turn at another size: the frame where the size
    changes has no field, the classifier starts again, so the pan left that follows has no
    history to break with and is not abrupt.
    """
    folder = turn_folder(tmp_path, 'resized', [12, 13, 14, 15, 15, 14, 13], crop_from=4)
    out = tmp_path / 'out'
    assert main(['ego', str(folder), '-o', str(out), '--quiet']) == 0
    rows = read_csv_rows(out / 'ego_motion.csv')
    assert [int(r['pair']) for r in rows] == [0, 1, 2, 4, 5]  # no pair 3 across the change
    assert [r['motion'] for r in rows] == ['pan_right'] * 3 + ['pan_left'] * 2
    assert [r['abrupt'] for r in rows] == ['0'] * 5
    assert all(r['abrupt_reason'] == '' for r in rows)


def test_time_to_contact_in_seconds_uses_the_stamps_period(kitti_folder, tmp_path):
    """
    Time to contact in seconds uses the stamps period.

    At --fps 25 the frames are 40 ms apart: stamp_ns = frame index * 40 ms and
    min_ttc_s = min_ttc_frames * 0.04 s (not the default 10 fps period).
    """
    out = tmp_path / 'out'
    assert main(['ego', str(kitti_folder), '-o', str(out), '--quiet', '--fps', '25']) == 0
    rows = read_csv_rows(out / 'ego_motion.csv')
    assert len(rows) == 3
    for row in rows:
        assert int(row['stamp_ns']) == (int(row['pair']) + 1) * 40_000_000
        assert row['min_ttc_frames'] != ''
        # rounded to 0.01 s and 0.1 frame, the two agree within 0.005 + 0.05 * 0.04 = 0.007 s
        assert float(row['min_ttc_s']) == pytest.approx(float(row['min_ttc_frames']) * 0.04,
                                                        abs=0.0075)


# --- intrinsics: --calib and the bag's camera_info -------------------------------------------

KITTI_K = (718.856, 0.0, 607.1928, 0.0, 718.856, 185.2157, 0.0, 0.0, 1.0)  # seqB's calib.txt P0


def calibration_yaml(path, k=KITTI_K, width=1241, height=376, extra=''):
    """Return a camera_info YAML as camera_calibration writes one."""
    path.write_text(f'image_width: {width}\nimage_height: {height}\ncamera_name: left\n'
                    f'camera_matrix:\n  rows: 3\n  cols: 3\n  data: [{", ".join(map(str, k))}]\n'
                    'distortion_model: plumb_bob\n'
                    'distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n'
                    + extra)
    return path


def test_calib_yaml_gives_the_rotation_in_degrees_per_second(tmp_path, capsys):
    """
    Calib YAML gives the rotation in degrees per second.

    With the clip's own K (--calib) the right turn's yaw_deg_s is filled, and each pair's
    rate is the poses' within 1 deg/s; pitch and roll rates are filled too.
    """
    order = [12, 13, 14, 15]
    folder = turn_folder(tmp_path, 'turn', order)
    calib = calibration_yaml(tmp_path / 'left.yaml')
    out = tmp_path / 'out'
    assert main(['ego', str(folder), '-o', str(out), '--calib', str(calib)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == (f'intrinsics from {calib}: fx 718.9 fy 718.9 cx 607.2 cy 185.2 '
                        '(1241x376)')
    assert all(re.search(r'yaw \+\d+\.\d deg/s', line) for line in lines[1:4]), lines
    rows = read_csv_rows(out / 'ego_motion.csv')
    truth = pose_yaw_rates_deg_s('seqB_right_turn')
    assert len(rows) == 3
    for row, first in zip(rows, order):
        assert row['motion'] == 'pan_right'
        assert float(row['yaw_deg_s']) == pytest.approx(truth[first], abs=1.0), row
        assert row['pitch_deg_s'] != '' and row['roll_deg_s'] != ''


def test_a_calibration_for_another_image_size_is_not_used(tmp_path, capsys):
    """
    A calibration for another image size is not used.

    A 640x480 calibration on 1241x376 frames: the run is uncalibrated (rates in px per
    frame, yaw_deg_s empty) and a note says why.
    """
    folder = turn_folder(tmp_path, 'turn', [12, 13, 14])
    calib = calibration_yaml(tmp_path / 'other.yaml', width=640, height=480)
    out = tmp_path / 'out'
    assert main(['ego', str(folder), '-o', str(out), '--calib', str(calib), '--quiet']) == 0
    rows = read_csv_rows(out / 'ego_motion.csv')
    assert [r['yaw_deg_s'] for r in rows] == ['', ''] and all(float(r['yaw_px']) > 20
                                                              for r in rows)
    assert capsys.readouterr().err.splitlines() == [
        f'syba_ros: note: {calib} is for 640x480 images, the input 1241x376: ran uncalibrated']


BAD_CALIBRATIONS = {
    'zero_k': ({'k': (0,) * 9}, 'focal lengths must be positive, got fx=0.0, fy=0.0'),
    'negative_fx': ({'k': (-718.856,) + KITTI_K[1:]}, 'focal lengths must be positive'),
    'nan_cx': ({'k': KITTI_K[:2] + ('.nan',) + KITTI_K[3:]}, 'must be finite numbers'),
    'eight_values': ({'k': KITTI_K[:8]}, 'camera_matrix has 8 values, not 9'),
    'zero_width': ({'width': 0}, 'the calibration is for 0x376 images: no size'),
    'no_width': (None, "a 3x3 camera_matrix ('image_width')"),
    'not_yaml': ('image_width: [1241\n', 'not a camera_info YAML'),
}


@pytest.mark.parametrize('case', list(BAD_CALIBRATIONS))
def test_a_bad_calibration_exits_2_in_one_line_before_any_output(case, kitti_folder, tmp_path,
                                                                 capsys):
    """
    A bad calibration exits 2 in one line before any output.

    A YAML that is no pinhole camera's calibration: exit 2, one line naming the file and
    the reason, and no output folder made.
    """
    content, reason = BAD_CALIBRATIONS[case]
    calib = tmp_path / 'bad.yaml'
    if isinstance(content, dict):
        calibration_yaml(calib, **content)
    elif content is None:
        calib.write_text('image_height: 376\ncamera_matrix: {data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}\n')
    else:
        calib.write_text(content)
    out = tmp_path / 'out'
    assert main(['ego', str(kitti_folder), '-o', str(out), '--calib', str(calib)]) == 2
    [line] = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f'syba_ros ego: error: {calib}: ') and reason in line, line
    assert not out.exists()


def test_a_missing_calibration_file_is_named_once(kitti_folder, tmp_path, capsys):
    """--calib of a file that is not there: exit 2, 'PATH: No such file or directory'."""
    calib = tmp_path / 'missing.yaml'
    assert main(['ego', str(kitti_folder), '-o', str(tmp_path / 'out'), '--calib',
                 str(calib)]) == 2
    assert capsys.readouterr().err.strip() == (f'syba_ros ego: error: {calib}: No such file or '
                                               'directory')


@pytest.mark.slow
def test_the_bag_s_own_camera_info_makes_the_rates_degrees_per_second(tmp_path, capsys):
    """
    The bag's own camera info makes the rates degrees per second.

    bags/kitti_right_turn carries /camera/camera_info: without --calib the run uses it, and
    every pair's yaw rate is the poses' right turn (about 25-27 deg/s) within 1 deg/s.
    """
    bag = bundled_bag('kitti_right_turn')
    out = tmp_path / 'out'
    assert main(['ego', str(bag), '-o', str(out)]) == 0
    assert capsys.readouterr().out.splitlines()[0] == (
        'intrinsics from /camera/camera_info in the bag: fx 718.9 fy 718.9 cx 607.2 cy 185.2 '
        '(1241x376)')
    rows = read_csv_rows(out / 'ego_motion.csv')
    truth = pose_yaw_rates_deg_s('seqB_right_turn')
    assert len(rows) == len(truth) == 25
    rates = [float(r['yaw_deg_s']) for r in rows]
    assert all(20.0 < rate < 30.0 for rate in rates), rates
    np.testing.assert_allclose(rates, truth, atol=1.0)
    assert [r['motion'] for r in rows] == ['pan_right'] * 25


# --- repeated frames ------------------------------------------------------------------------

def panning_folder(tmp_path, name, steps):
    """
    Write the frames of a camera turning right over a textured scene.

    A textured scene seen by a camera turning right: frame k shows the scene moved 4 px left
    per step ``steps[k]`` (a step repeated: a frame shown twice).
    """
    scene = textured_scene(240, 320, seed=5)
    folder = tmp_path / name
    folder.mkdir()
    for position, step in enumerate(steps):
        cv2.imwrite(str(folder / f'{position:06d}.png'), shifted(scene, -4 * step, 0))
    return folder


def test_a_repeated_frame_gets_a_held_row_and_the_next_pair_spans_two_frames(tmp_path):
    """
    A repeated frame gets a held row and the next pair spans two frames.

    Frame 5 repeats frame 4 (a frame stuck in place of the next): its row holds the class of
    the row before with repeated_frame 1; the next pair starts from frame 4, spans two frames
    and still turns 4 px per frame, as every other pair.
    """
    folder = panning_folder(tmp_path, 'stuck', [0, 1, 2, 3, 4, 4, 6, 7, 8])
    out = tmp_path / 'out'
    assert main(['ego', str(folder), '-o', str(out), '--quiet']) == 0
    rows = read_csv_rows(out / 'ego_motion.csv')
    assert len(rows) == 8  # one per frame after the first
    assert [r['repeated_frame'] for r in rows] == ['0'] * 4 + ['1'] + ['0'] * 3
    held, before, after = rows[4], rows[3], rows[5]
    assert held['motion'] == before['motion'] == 'pan_right'
    assert int(held['stamp_ns']) == 500_000_000 and held['abrupt'] == '0'
    assert (int(after['stamp_ns']), after['baseline_frames']) == (600_000_000, '2')
    assert [r['baseline_frames'] for r in rows if r is not after] == ['1'] * 7
    assert all(float(r['yaw_px']) == pytest.approx(4.0, abs=0.2) for r in rows), rows
    assert all(r['abrupt'] == '0' for r in rows)


def test_with_skip_repeated_off_the_repeat_is_a_frozen_pair_that_holds_the_class(tmp_path):
    """
    With skip repeated off the repeat is a frozen pair that holds the class.

    --skip-repeated false: the repeated frame is paired (a field of zero motion) and the
    classifier holds the moving class over it (a car does not stop for one frame); the pair
    after it moves two steps in one frame.
    """
    folder = panning_folder(tmp_path, 'stuck', [0, 1, 2, 3, 4, 4, 6, 7, 8])
    out = tmp_path / 'out'
    assert main(['ego', str(folder), '-o', str(out), '--quiet', '--skip-repeated', 'false']) == 0
    rows = read_csv_rows(out / 'ego_motion.csv')
    assert [int(r['pair']) for r in rows] == list(range(8))
    assert [r['baseline_frames'] for r in rows] == ['1'] * 8
    assert [r['motion'] for r in rows] == ['pan_right'] * 8
    assert [r['repeated_frame'] for r in rows] == ['0'] * 4 + ['1'] + ['0'] * 3
    assert float(rows[5]['yaw_px']) == pytest.approx(8.0, abs=0.4)


def test_every_row_has_its_own_pair_number_around_a_repeated_frame(tmp_path):
    """
    Every row has its own pair number around a repeated frame.

    One row per frame pair: the held row and the pair after it must not share a number
    (a join with field's or monitor's CSV on pair would match both).
    """
    folder = panning_folder(tmp_path, 'stuck', [0, 1, 2, 3, 4, 4, 6, 7, 8])
    out = tmp_path / 'out'
    assert main(['ego', str(folder), '-o', str(out), '--quiet']) == 0
    pairs = [int(r['pair']) for r in read_csv_rows(out / 'ego_motion.csv')]
    assert len(set(pairs)) == len(pairs), pairs


def test_frame_rate_conversion_raises_no_abrupt_warning(tmp_path):
    """
    Frame rate conversion raises no abrupt warning.

    A steady turn converted to a higher frame rate (source frame 4 shown twice, the clip
    goes on from source frame 5): no abrupt motion happened. The pair after the skipped repeat
    spans two frames of stamps but one step of the scene's motion, and turns 4 px per frame as
    every other pair (where a frame stuck in place of the next, the scene moved on: two).
    """
    folder = panning_folder(tmp_path, 'converted', [0, 1, 2, 3, 4, 4, 5, 6, 7])
    out = tmp_path / 'out'
    assert main(['ego', str(folder), '-o', str(out), '--quiet']) == 0
    rows = read_csv_rows(out / 'ego_motion.csv')
    assert rows[4]['repeated_frame'] == '1'
    after = rows[5]
    assert (int(after['stamp_ns']), after['baseline_frames']) == (600_000_000, '1')
    assert all(float(r['yaw_px']) == pytest.approx(4.0, abs=0.2) for r in rows), rows
    assert [r['abrupt_reason'] for r in rows] == [''] * len(rows)
