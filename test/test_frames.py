"""Frame sources (image folder, video, rosbag2): order, stamps, pixels and skipped inputs."""
import cv2
from helpers import write_image_bag
import numpy as np
import pytest
from syba_ros.errors import InputError
from syba_ros.io.frames import open_frames

EPOCH_NS = 1317646046_000_000_000


def picture(k, height=32, width=40):
    """Gray frame k: every pixel its own value, different in every frame."""
    return ((np.arange(height * width).reshape(height, width) + 37 * k) % 256).astype(np.uint8)


def folder_of(tmp_path, names, broken=()):
    """Write picture(k) as the k-th name into a folder; the ``broken`` names hold no image."""
    folder = tmp_path / 'frames'
    folder.mkdir()
    for k, name in enumerate(names):
        if name in broken:
            (folder / name).write_bytes(b'not an image')
        else:
            assert cv2.imwrite(str(folder / name), picture(k))
    return folder


def test_a_folder_yields_its_images_sorted_by_name_at_position_over_fps(tmp_path):
    """Files in name order, other suffixes ignored, stamp = position / fps, pixels as stored."""
    folder = folder_of(tmp_path, ['a.png', 'b.png', 'c.png'])
    (folder / 'notes.txt').write_text('not a frame')
    (folder / 'b.png').rename(folder / '0.png')  # now first by name: picture(1)
    frames = list(open_frames(folder, fps=4.0))
    assert [f.index for f in frames] == [0, 1, 2]
    assert [f.stamp_ns for f in frames] == [0, 250_000_000, 500_000_000]
    for frame, k in zip(frames, [1, 0, 2]):
        np.testing.assert_array_equal(frame.image, picture(k))


def test_an_unreadable_file_is_skipped_and_named_and_leaves_its_gap_in_the_stamps(tmp_path):
    """The frame after an unreadable file keeps its position's stamp; indices stay consecutive."""
    names = [f'{k:03d}.png' for k in range(5)]
    source = open_frames(folder_of(tmp_path, names, broken={'002.png'}), fps=10.0)
    frames = list(source)
    assert [f.index for f in frames] == [0, 1, 2, 3]
    assert [f.stamp_ns for f in frames] == [0, 100_000_000, 300_000_000, 400_000_000]
    np.testing.assert_array_equal(frames[2].image, picture(3))
    assert source.skipped == ['002.png']


def test_a_folder_image_with_alpha_comes_as_bgr(tmp_path):
    """A BGRA PNG yields its BGR channels, alpha dropped."""
    folder = tmp_path / 'frames'
    folder.mkdir()
    bgra = np.dstack([np.full((32, 40), v, np.uint8) for v in (30, 20, 10)] + [picture(0)])
    assert cv2.imwrite(str(folder / '0.png'), bgra)
    [frame] = open_frames(folder)
    assert frame.image.shape == (32, 40, 3) and (frame.image == (30, 20, 10)).all()


def test_a_video_stamps_its_frames_index_over_its_own_fps(tmp_path):
    """A 25 fps video: frame k is stamped k x 40 ms, whatever fps is asked for folders."""
    path = tmp_path / 'clip.avi'
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*'MJPG'), 25.0, (40, 32))
    for k in range(4):
        writer.write(cv2.cvtColor(picture(k), cv2.COLOR_GRAY2BGR))
    writer.release()
    frames = list(open_frames(path, fps=10.0))
    assert [f.index for f in frames] == [0, 1, 2, 3]
    assert [f.stamp_ns for f in frames] == [0, 40_000_000, 80_000_000, 120_000_000]


# --- rosbag2 --------------------------------------------------------------------------------

@pytest.mark.parametrize('compressed', [False, True], ids=['Image', 'CompressedImage'])
def test_bag_frames_carry_their_header_stamps_and_pixels(tmp_path, compressed):
    """Stamps are the messages' header stamps, not their log times or a position x period."""
    stamps = [EPOCH_NS, EPOCH_NS + 100_000_000, EPOCH_NS + 350_000_000]
    bag = write_image_bag(tmp_path / 'bag', [(10**9 + k * 40_000_000, stamp, picture(k))
                                             for k, stamp in enumerate(stamps)], compressed)
    frames = list(open_frames(bag))
    assert [(f.index, f.stamp_ns) for f in frames] == list(enumerate(stamps))
    for k, frame in enumerate(frames):
        np.testing.assert_array_equal(frame.image, picture(k))


def test_undecodable_bag_messages_are_skipped_and_named_by_their_position(tmp_path):
    """Messages 1 and 3 cut to 40 bytes cost a frame each; the rest keep their header stamps."""
    stamps = [EPOCH_NS + k * 100_000_000 for k in range(5)]
    bag = write_image_bag(tmp_path / 'bag', [(stamp, stamp, b'\0' * 40 if k in (1, 3)
                                              else picture(k)) for k, stamp in enumerate(stamps)])
    source = open_frames(bag)
    frames = list(source)
    assert [(f.index, f.stamp_ns) for f in frames] == [(0, stamps[0]), (1, stamps[2]),
                                                       (2, stamps[4])]
    np.testing.assert_array_equal(frames[2].image, picture(4))
    assert source.skipped == ['message 1', 'message 3']


@pytest.mark.parametrize('log_ms, period_ns', [
    ([0, 40, 80, 120], 40_000_000),  # 25 Hz log times, whatever the header stamps say
    ([0, 0, 0, 40, 80], 40_000_000),  # messages logged at once are no period of 0 or 20 ms
    ([0, 40, 80, 120, 1000], 40_000_000),  # the median: one pause does not change the rate
    ([0], 0),  # one message: unknown
])
def test_a_bag_s_frame_period_is_the_median_step_of_its_log_times(tmp_path, log_ms, period_ns):
    """period_ns (the rate of videos made from the bag) comes from the log times, 0 if unknown."""
    bag = write_image_bag(tmp_path / 'bag', [(10**9 + ms * 1_000_000, EPOCH_NS + k * 10**8,
                                              picture(k)) for k, ms in enumerate(log_ms)])
    assert open_frames(bag).period_ns == period_ns


def test_a_bag_with_several_image_topics_needs_one_picked(tmp_path):
    """Two image topics and no --topic is an InputError naming both; a topic not there too."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    bag = tmp_path / 'bag'
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for topic in ('/left', '/right'):
            writer.add_connection(topic, 'sensor_msgs/msg/Image', typestore=store)
    with pytest.raises(InputError, match=r'several image topics \(/left, /right\)'):
        open_frames(bag)
    with pytest.raises(InputError, match=r"no image topic '/centre' \(image topics: /left, "
                                         r'/right\)'):
        open_frames(bag, topic='/centre')
    assert open_frames(bag, topic='/right').topic == '/right'
    # launch picks its camera by the same rule (it took the first, even an empty one)
    from types import SimpleNamespace
    from syba_ros.ros.node_setup import camera_choice

    with pytest.raises(InputError, match=r'several image topics \(/left, /right\); pick one'):
        camera_choice(SimpleNamespace(bag=str(bag), topic=None, transport=None))
    assert camera_choice(SimpleNamespace(bag=str(bag), topic='right', transport=None)) == (
        '/right', 'raw')


def test_an_os_error_reads_path_and_reason_with_both_paths_of_a_rename(tmp_path):
    """Not Python's "[Errno 2] No such file or directory: 'a' -> 'b'": both paths, then why."""
    import os

    from syba_ros.errors import one_line

    with pytest.raises(OSError) as failed:
        os.replace(tmp_path / 'gone', tmp_path / 'target')
    assert one_line(failed.value) == (f'{tmp_path / "gone"} -> {tmp_path / "target"}: '
                                      f'No such file or directory')
    with pytest.raises(OSError) as failed:
        open(tmp_path / 'gone')
    assert one_line(failed.value) == f'{tmp_path / "gone"}: No such file or directory'
