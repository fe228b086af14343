"""
Camera input of the nodes that take images.

The transport choice and its sensor-data subscription, decoded inside the node's MessageGuard.
See docs/ros_interface.md, "Camera input".
"""
from dataclasses import dataclass

from sensor_msgs.msg import CompressedImage, Image

from . import qos
from ..conversions.image import compressed_to_array, image_to_array
from ..core.config import check, setting

TRANSPORTS = ('raw', 'compressed')


@dataclass(frozen=True)
class TransportOptions:
    """Which camera topic a node takes."""

    image_transport: str = setting('raw', "camera input: 'raw' subscribes `image` "
                                   "(sensor_msgs/Image), 'compressed' `image/compressed`",
                                   choices=TRANSPORTS)

    def validate(self):
        return check(self)


def subscribe_camera(node, transport, callback, guard):
    """
    Sensor-data subscription to `image` or `image/compressed`; callback(msg, array).

    Decoding happens inside the guard, so an unsupported encoding is logged and counted.
    """
    if transport == 'compressed':
        kind, topic, decode = CompressedImage, 'image/compressed', compressed_to_array
    else:
        kind, topic, decode = Image, 'image', image_to_array
    return node.create_subscription(
        kind, topic, guard.wrap(lambda msg: callback(msg, decode(msg)), topic), qos.SENSOR)


class CameraSubscription:
    """The node's camera subscription, re-created when image_transport changes at runtime."""

    def __init__(self, node, callback, guard):
        self.node, self.callback, self.guard = node, callback, guard
        self.transport = None
        self.subscription = None

    def use(self, transport):
        if transport == self.transport:
            return
        if self.subscription is not None:
            self.node.destroy_subscription(self.subscription)
        self.transport = transport
        self.subscription = subscribe_camera(self.node, transport, self.callback, self.guard)
        self.node.get_logger().info(f'camera: {self.subscription.topic_name} ({transport})')
