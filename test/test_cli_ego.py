"""`syba_ros ego` in-process on a few real KITTI frames and on bad input."""
import shutil

import cv2
import numpy as np
import pytest

from conftest import KITTI, read_csv_rows
from syba_ros.cli.main import main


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
                                    ['--min-history', '9']])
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
    """The chart runs over the bins' own circle: votes at -178 deg (the bin 175..-175 that
    wraps round past 180) and the peak line at -178 both land at the chart's right end."""
    from syba_ros.cli.ego import CYAN, WHITE, draw_histogram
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
    from syba_ros.cli.ego import draw_histogram
    from syba_ros.core.ego_motion import EgoMotionConfig

    edges = EgoMotionConfig().bin_edges_deg
    histogram = np.ones(len(edges) - 1)
    histogram[[3, 7]] = (np.inf, np.nan)
    for peak in (np.inf, np.nan, 10.0):
        assert draw_histogram(histogram, edges, (400, 200), 'left', peak).shape == (200, 400, 3)


def turn_folder(tmp_path, name, order, crop_from=None):
    """KITTI's right-turn clip played in the given frame order into tmp_path/name: forward
    pairs pan right, a step back pans left. Frames from position `crop_from` on are cut to
    1000x360 (a resolution change; the motion in the image stays the same)."""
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
    """On a right turn (pan_right pairs) the FOE and time-to-contact columns stay empty: the
    formula assumes a camera translating forward."""
    folder = turn_folder(tmp_path, 'turn', [12, 13, 14, 15])
    out = tmp_path / 'out'
    assert main(['ego', str(folder), '-o', str(out), '--quiet']) == 0
    rows = read_csv_rows(out / 'ego_motion.csv')
    assert [r['motion'] for r in rows] == ['pan_right'] * 3
    for row in rows:
        assert all(row[column] == '' for column in FOE_AND_TTC), row


def test_approaching_pairs_do_get_foe_and_time_to_contact(kitti_folder, tmp_path):
    """The other side of the rule: driving straight, every pair has an FOE inside the frame's
    margin and a finite positive time to contact."""
    out = tmp_path / 'out'
    assert main(['ego', str(kitti_folder), '-o', str(out), '--quiet']) == 0
    for row in read_csv_rows(out / 'ego_motion.csv'):
        assert row['motion'] == 'approaching'
        assert all(row[column] != '' for column in FOE_AND_TTC), row
        assert float(row['min_ttc_frames']) > 0


def test_the_abrupt_column_marks_a_turn_spliced_into_the_clip(tmp_path, capsys):
    """Three pairs panning right, then the clip steps back (pans left): that pair is a class
    flip, abrupt = 1 with its reason; the column agrees with the reason and the summary count."""
    folder = turn_folder(tmp_path, 'splice', [12, 13, 14, 15, 14])
    out = tmp_path / 'out'
    assert main(['ego', str(folder), '-o', str(out), '--quiet']) == 0
    rows = read_csv_rows(out / 'ego_motion.csv')
    assert [r['motion'] for r in rows] == ['pan_right'] * 3 + ['pan_left']
    assert [r['abrupt'] for r in rows] == ['0', '0', '0', '1']
    assert 'class pan_right -> pan_left' in rows[3]['abrupt_reason']
    assert all(r['abrupt'] == str(int(bool(r['abrupt_reason']))) for r in rows)
    assert capsys.readouterr().out.strip().endswith(
        f'4 pairs: pan_left 1, pan_right 3; 1 abrupt; wrote {out / "ego_motion.csv"}')


def test_a_resolution_change_forgets_the_history(tmp_path):
    """The same splice with the frames after the turn at another size: the frame where the size
    changes has no field, the classifier starts again, so the pan left that follows has no
    history to break with and is not abrupt."""
    folder = turn_folder(tmp_path, 'resized', [12, 13, 14, 15, 15, 14, 13], crop_from=4)
    out = tmp_path / 'out'
    assert main(['ego', str(folder), '-o', str(out), '--quiet']) == 0
    rows = read_csv_rows(out / 'ego_motion.csv')
    assert [int(r['pair']) for r in rows] == [0, 1, 2, 4, 5]  # no pair 3 across the change
    assert [r['motion'] for r in rows] == ['pan_right'] * 3 + ['pan_left'] * 2
    assert [r['abrupt'] for r in rows] == ['0'] * 5
    assert all(r['abrupt_reason'] == '' for r in rows)


def test_time_to_contact_in_seconds_uses_the_stamps_period(kitti_folder, tmp_path):
    """At --fps 25 the frames are 40 ms apart: stamp_ns = frame index * 40 ms and
    min_ttc_s = min_ttc_frames * 0.04 s (not the default 10 fps period)."""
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
