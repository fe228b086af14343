"""surround_monitor's pairing of motion fields with their images, by stamp (no ROS graph)."""
import numpy as np
import pytest
from syba_ros.core.motion_field import MotionField
from syba_ros.ros.stamp_pairing import StampPairing

S = 10**9  # ns per second: the tests stamp in whole seconds


class Feed:
    """
    Images and fields fed to a StampPairing, and the pairs it gives.

    Images whose pixels hold their second, fields of one vector (or empty); ``pairs`` holds
    (second, previous image's second, image's second) of each pair the monitor would get.
    """

    def __init__(self, capacity=10):
        self.drops = []
        self.pairing = StampPairing(capacity, self.drops.append)
        self.pairs = []

    def _took(self, pairs):
        self.pairs += [(p.stamp // S, int(p.previous_image[0, 0]), int(p.image[0, 0]))
                       for p in pairs]

    def image(self, second, size=(60, 40)):
        self._took(self.pairing.add_image(second * S, np.full(size[::-1], second, np.uint8)))

    def field(self, second, previous=None, size=(60, 40)):
        """Feed an empty field, which says no start, or one vector from ``previous``."""
        if previous is None:
            field = MotionField.empty(size)
        else:
            field = MotionField(np.float32([[10, 10]]), np.float32([[12, 10]]), np.int32([5]),
                                np.int32([50]), size)
        self._took(self.pairing.add_field(f'header {second}', second * S, field,
                                          None if previous is None else previous * S))


@pytest.fixture
def feed():
    return Feed()


def test_fields_pair_with_their_images_by_stamp(feed):
    """Order, waiting, loss, loops."""
    image, field = feed.image, feed.field
    image(1), image(2), field(2)          # the usual order: image, then its field
    field(3), image(3)                    # a field before its image waits for it
    image(5), field(4), field(5)          # image 4 lost here: its field is dropped
    image(1), image(2), field(2)          # the bag looped: only the new run pairs
    assert feed.pairs == [(2, 1, 2), (3, 2, 3), (5, 3, 5), (2, 1, 2)]
    assert feed.drops == ['image_missing']


def test_a_pair_carries_the_field_s_header_and_both_stamps(feed):
    feed.image(1), feed.image(2)
    feed.field(2, previous=1)
    [pair] = feed.pairing.add_field('h', 3 * S, MotionField.empty((60, 40)), None) or [None]
    assert pair is None  # image 3 has not come
    [pair] = feed.pairing.add_image(3 * S, np.full((40, 60), 3, np.uint8))
    assert (pair.header, pair.stamp, pair.previous_stamp) == ('h', 3 * S, 2 * S)


def test_a_field_pairs_with_the_image_it_starts_from(feed):
    """
    A field pairs with the image it starts from.

    The matcher lost image 2, the monitor did not: the field 1 -> 3 must not be paired with
    image 2 (its homography would warp the wrong frame). A field whose starting image the
    monitor never got cannot pair.
    """
    image, field = feed.image, feed.field
    image(1), image(2), image(3)
    field(3, previous=1)
    image(5), field(5, previous=4)        # image 4 reached the matcher, not the monitor
    image(6), field(6, previous=5)
    assert feed.pairs == [(3, 1, 3), (6, 5, 6)]
    assert feed.drops == ['no_previous_image']


def test_a_field_made_on_frames_of_another_size_is_dropped(feed):
    """
    A field made on frames of another size is dropped.

    The monitor's camera topic remapped to another (or a resized) camera than the
    matcher's: its fields' vectors point into other frames, so they are dropped, not monitored
    as if they were these images'.
    """
    image, field = feed.image, feed.field
    image(1), image(2), field(2, previous=1, size=(800, 484))
    image(3), field(3, previous=2)
    assert feed.pairs == [(3, 2, 3)]
    assert feed.drops == ['size_mismatch']


def test_a_bag_loop_drops_the_old_pass_field_and_pairs_every_new_one(feed):
    """
    A bag loop drops the old pass field and pairs every new one.

    `play --loop` starts the next pass at once, so the old pass's last field can arrive
    after the new pass's first image. It cannot pair any more (its images are gone) and must
    not hold up the new pass's fields behind it.
    """
    image, field = feed.image, feed.field
    for second in range(1, 21):
        image(second)
        if second < 20:
            field(second)
    image(1)
    field(20)  # the old pass's last field, after the new pass's first image
    for second in range(2, 21):
        image(second)
        field(second)
    assert [second for second, _, _ in feed.pairs] == list(range(2, 20)) + list(range(2, 21))
    assert feed.drops == ['no_previous_image', 'stream_restarted']  # field 1: nothing before


def test_fields_that_wait_longer_than_the_buffer_are_dropped_oldest_first():
    feed = Feed(capacity=3)
    feed.image(1)
    for second in range(2, 7):
        feed.field(second)                # images 2.. never come
    assert feed.drops == ['field_waited_too_long'] * 2
    feed.image(6)                         # 4 and 5 are lost now; 6 pairs with 1
    assert feed.pairs == [(6, 1, 6)]
    assert feed.drops[2:] == ['image_missing'] * 2


def test_the_buffer_keeps_the_newest_images_and_a_new_resolution_clears_it():
    feed = Feed(capacity=3)
    for second in range(1, 6):
        feed.image(second)
    assert list(feed.pairing.images) == [3 * S, 4 * S, 5 * S]
    feed.image(6, size=(80, 50))
    assert list(feed.pairing.images) == [6 * S]
    feed.field(6, previous=5, size=(80, 50))
    assert feed.drops == ['no_previous_image']
