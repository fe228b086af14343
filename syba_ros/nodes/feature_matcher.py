"""
feature_matcher: camera images in, one SYBA motion field per consecutive pair of frames out.

See docs/ros_interface.md, "`motion_field` (sensor_msgs/PointCloud2)".
"""
from dataclasses import dataclass

from rclpy.node import Node
from sensor_msgs.msg import Image, PointCloud2

from ..conversions.field_cloud import motion_field_to_cloud
from ..conversions.image import array_to_image
from ..conversions.stamps import stamp_ns
from ..core.config import check, setting
from ..core.drawing import draw_motion_field
from ..core.field_estimator import FieldConfig, MotionFieldEstimator
from ..ros import qos
from ..ros.camera import CameraSubscription, TransportOptions
from ..ros.continuity import ContinuityOptions, RestartWatch
from ..ros.counts import NodeCounts
from ..ros.guard import MessageGuard
from ..ros.health import HealthConfig, HealthReporter
from ..ros.lifecycle import main_for
from ..ros.params import ConfigParameters


@dataclass(frozen=True)
class MatcherOptions:
    debug_image: bool = setting(True, 'draw the field on ~/debug/image (only while someone '
                                'subscribes)')

    def validate(self):
        return check(self)


PARAMETER_GROUPS = [('', FieldConfig), ('', TransportOptions), ('', ContinuityOptions),
                    ('', MatcherOptions), ('health', HealthConfig)]


class FeatureMatcherNode(Node):
    """
    The feature_matcher node: a thin wrapper of ``MotionFieldEstimator``.

    Keeps the previous frame's described keypoints (in MotionFieldEstimator). A frame that
    repeats the last one (``skip_repeated``) is skipped and counted: the next field starts from
    the frame before it, and says so in its previous stamp. Starts over, without publishing a
    field, when the stamps go backwards (a bag loop), jump by more than ``max_stamp_jump`` or
    the resolution changes.
    """

    def __init__(self, **kwargs):
        super().__init__('feature_matcher', **kwargs)
        self.params = ConfigParameters(self, PARAMETER_GROUPS, self._reconfigure)
        self.estimator = MotionFieldEstimator(self.params[FieldConfig])
        self.field_publisher = self.create_publisher(PointCloud2, 'motion_field', qos.RESULTS)
        self.debug_publisher = self.create_publisher(Image, '~/debug/image', qos.RESULTS)
        self.previous = (None, None)  # stamp_ns and (width, height) of the reference frame
        self.counts = NodeCounts()
        self.restarts = RestartWatch(self, self.counts)
        self.health = HealthReporter(self, self.counts, self.params[HealthConfig])
        self.camera = CameraSubscription(self, self._on_image,
                                         MessageGuard(self, self.counts, self.health))
        self.camera.use(self.params[TransportOptions].image_transport)

    def _reconfigure(self, params):
        # Same estimator, new knobs: the previous frame is kept, so no field is lost (but
        # for a new max_pixels that resizes the frames: the next frame starts over).
        self.estimator.config = params[FieldConfig]
        self.camera.use(params[TransportOptions].image_transport)
        self.health.configure(params[HealthConfig])

    def _on_image(self, msg, image):
        self.counts.handled['images'] += 1
        stamp = stamp_ns(msg.header.stamp)
        size = (image.shape[1], image.shape[0])
        previous_stamp, previous_size = self.previous
        if self.restarts.restarted(previous_stamp, stamp,
                                   self.params[ContinuityOptions].max_stamp_jump,
                                   previous_size, size):
            self.estimator.reset()
        field = self.estimator.push(image)
        if self.estimator.repeated:  # the next field starts from the frame kept before it
            self.counts.handled['repeated frames'] += 1
            return
        if self.estimator.kept:  # the next field starts here (a frame that raised is not)
            self.previous = (stamp, size)
        if field is None:
            return
        self.field_publisher.publish(motion_field_to_cloud(field, msg.header, previous_stamp))
        self.counts.handled['fields'] += 1
        if (self.params[MatcherOptions].debug_image
                and self.debug_publisher.get_subscription_count() > 0):
            self.debug_publisher.publish(array_to_image(draw_motion_field(image, field),
                                                        msg.header))


main = main_for(FeatureMatcherNode)

if __name__ == '__main__':
    main()
