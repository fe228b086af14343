"""Camera input shared by the nodes that take images: transport choice, QoS, stream restarts."""
from dataclasses import dataclass

from sensor_msgs.msg import CompressedImage, Image

from ..core.config import check, setting
from . import qos
from .conversions import compressed_to_array, image_to_array

TRANSPORTS = ('raw', 'compressed')


@dataclass(frozen=True)
class TransportOptions:
    """Which camera topic a node takes."""

    image_transport: str = setting('raw', "camera input: 'raw' subscribes `image` "
                                   "(sensor_msgs/Image), 'compressed' `image/compressed`",
                                   choices=TRANSPORTS)

    def validate(self):
        return check(self)


@dataclass(frozen=True)
class ContinuityOptions:
    """When a node forgets its history and starts over."""

    max_stamp_jump: float = setting(0.5, 'start over when consecutive stamps are further apart '
                                    'than this, s (a stamp going backwards always does)',
                                    0.001, 3600.0)

    def validate(self):
        return check(self)


def discontinuity(previous_stamp, stamp, max_jump_s, previous_size=None, size=None):
    """Why a stream restarts between the previous frame and this one, or None (stamps in ns)."""
    if previous_stamp is None:
        return None
    if size != previous_size:
        return 'resolution_change'
    if stamp <= previous_stamp:
        return 'stamp_backwards'
    if stamp - previous_stamp > max_jump_s * 1e9:
        return 'stamp_jump'
    return None


def subscribe_camera(node, transport, callback, guard):
    """Sensor-data subscription to `image` or `image/compressed`; callback(msg, array).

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
