"""surround_monitor pairs each motion field with its two images, also across a bag loop."""
import os
import random

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')
from sensor_msgs.msg import Image  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from syba_ros.core.motion_field import MotionField  # noqa: E402
from syba_ros.nodes.surround_monitor import SurroundMonitor  # noqa: E402
from syba_ros.ros.conversions import motion_field_to_cloud  # noqa: E402


@pytest.fixture
def node():
    os.environ['ROS_DOMAIN_ID'] = str(random.randint(120, 200))
    context = rclpy.Context()
    rclpy.init(context=context, args=[])
    node = SurroundMonitor(context=context)
    yield node
    node.destroy_node()
    rclpy.try_shutdown(context=context)


def test_a_bag_loop_drops_the_old_pass_field_and_pairs_every_new_one(node):
    """`play --loop` starts the next pass at once, so the old pass's last field can arrive
    after the new pass's first image. It cannot pair any more (its images are gone) and must
    not hold up the new pass's fields behind it."""
    paired = []
    node._monitor = lambda header, stamp, prev, image, field: paired.append(stamp // 10**9)

    def header(second):
        h = Header(frame_id='camera')
        h.stamp.sec = second
        return h

    def image(second):
        node._on_image(Image(header=header(second)), np.full((40, 60), second, np.uint8))

    def field(second):
        node._on_field(motion_field_to_cloud(MotionField.empty((60, 40)), header(second)))

    for second in range(1, 21):
        image(second)
        if second < 20:
            field(second)
    image(1)
    field(20)  # the old pass's last field, after the new pass's first image
    for second in range(2, 21):
        image(second)
        field(second)
    assert paired == list(range(2, 20)) + list(range(2, 21))
    assert node.counts['dropped stream_restarted'] == 1
    assert 'dropped field_waited_too_long' not in node.counts
