"""
ego_motion: motion fields in; ego-motion class and rates, rough depth, time to contact out.

The time to contact is one value per depth cell.
See docs/ros_interface.md, "`ego_motion` (diagnostic_msgs/DiagnosticArray)" and the two after it.
"""
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, PointCloud2

from ..conversions.camera_info import camera_info_to_intrinsics
from ..conversions.diagnostics import ego_motion_to_diagnostics
from ..conversions.field_cloud import read_motion_field_cloud
from ..conversions.image import array_to_image
from ..conversions.stamps import stamp_ns
from ..core.depth import DepthConfig, estimate_depth
from ..core.drawing import colorize_depth
from ..core.ego_motion import check_field, EgoMotionClassifier, EgoMotionConfig
from ..ros import qos
from ..ros.continuity import ContinuityOptions, RestartWatch
from ..ros.counts import NodeCounts
from ..ros.guard import KeyedThrottle, MessageGuard
from ..ros.health import HealthConfig, HealthReporter
from ..ros.lifecycle import main_for
from ..ros.params import ConfigParameters

PARAMETER_GROUPS = [('', EgoMotionConfig), ('', ContinuityOptions), ('depth', DepthConfig),
                    ('health', HealthConfig)]


class EgoMotionNode(Node):
    """
    The ego_motion node: a thin wrapper of ``EgoMotionClassifier`` and ``estimate_depth``.

    The classifier keeps a short history (the camera model's prior and overlay cells, pooled
    evidence, abrupt-motion checks); it starts over when the field stamps go backwards or jump
    by more than ``max_stamp_jump``. Intrinsics come from ``camera_info`` when one is published
    for the fields' image size; without them the model assumes a field of view and the rates
    stay in px per frame. The image size comes with every field's points; an empty field takes
    that of the last field accepted.
    """

    def __init__(self, **kwargs):
        super().__init__('ego_motion', **kwargs)
        self.params = ConfigParameters(self, PARAMETER_GROUPS, self._reconfigure)
        self.classifier = EgoMotionClassifier(self.params[EgoMotionConfig])
        self.ego_publisher = self.create_publisher(DiagnosticArray, 'ego_motion', qos.RESULTS)
        self.depth_publisher = self.create_publisher(Image, 'depth', qos.RESULTS)
        self.ttc_publisher = self.create_publisher(Image, 'time_to_contact', qos.RESULTS)
        self.debug_publisher = self.create_publisher(Image, '~/debug/depth', qos.RESULTS)
        self.previous_stamp = None
        self.image_size = (0, 0)
        self.camera_info = None  # (Intrinsics, (width, height)) of the last good camera_info
        self.counts = NodeCounts()
        self.restarts = RestartWatch(self, self.counts)
        self.size_note = KeyedThrottle()  # the camera_info-size line, at most one per 5 s
        self.health = HealthReporter(self, self.counts, self.params[HealthConfig])
        guard = MessageGuard(self, self.counts, self.health)
        self.create_subscription(PointCloud2, 'motion_field',
                                 guard.wrap(self._on_field, 'motion_field'), qos.RESULTS)
        self.create_subscription(CameraInfo, 'camera_info',
                                 guard.wrap(self._on_camera_info, 'camera_info'), qos.SENSOR)

    def _reconfigure(self, params):
        # The classifier's history length is part of its config: a new one starts over.
        if params[EgoMotionConfig] != self.classifier.config:
            self.classifier = EgoMotionClassifier(params[EgoMotionConfig])
        self.health.configure(params[HealthConfig])

    def _on_camera_info(self, msg):
        intrinsics, size = camera_info_to_intrinsics(msg)  # a bad one is refused and counted
        if self.camera_info is None or self.camera_info != (intrinsics, size):
            self.get_logger().info(f'camera_info: fx {intrinsics.fx:.1f} fy {intrinsics.fy:.1f} '
                                   f'cx {intrinsics.cx:.1f} cy {intrinsics.cy:.1f} for '
                                   f'{size[0]}x{size[1]} images')
        self.camera_info = (intrinsics, size)
        self.counts.handled['camera_info'] += 1

    def _intrinsics_for(self, image_size):
        """
        Return the camera_info's intrinsics for fields of this size, else None.

        Fields of the camera's frames shrunk (the feature matcher's ``max_pixels``) get them
        scaled.
        """
        if self.camera_info is None:
            return None
        intrinsics, size = self.camera_info
        scaled = intrinsics.for_frames(size, image_size)
        if scaled is not None:
            return scaled
        if self.size_note.ready('camera_info size'):
            self.get_logger().warning(f'camera_info is for {size[0]}x{size[1]} images, the '
                                      f'motion field for {image_size[0]}x{image_size[1]}: '
                                      f'running uncalibrated')
        return None

    def _on_field(self, msg):
        field, field_start = read_motion_field_cloud(msg, default_size=self.image_size)
        check_field(field)  # a message refused here leaves the stream's clock as it was
        stamp = stamp_ns(msg.header.stamp)
        reason = self.restarts.restarted(self.previous_stamp, stamp,
                                         self.params[ContinuityOptions].max_stamp_jump)
        if reason:
            self.classifier.reset()
        # rates are per frame of the field's own span (a skipped repeated frame: two
        # periods); a producer that does not say is taken to pair consecutive fields
        start = field_start if field_start is not None else (
            None if reason else self.previous_stamp)
        period_s = None if start is None else (stamp - start) * 1e-9
        self.previous_stamp = stamp
        if min(field.image_size) > 0:
            self.classifier.intrinsics = self._intrinsics_for(field.image_size)
        result = self.classifier.update(field, stamp, start)
        self.ego_publisher.publish(ego_motion_to_diagnostics(result, msg.header))
        self.counts.handled['ego_motion'] += 1
        if min(field.image_size) > 0:  # an empty first field has no size to draw depth in
            self._publish_depth(field, msg.header, period_s, result.camera)
        self.image_size = field.image_size  # only a field that went through sizes empty ones

    def _publish_depth(self, field, header, period_s, camera):
        result = estimate_depth(field, self.params[DepthConfig], period_s, camera)
        self.depth_publisher.publish(array_to_image(result.classes, header))
        ttc_s = (result.ttc_s if result.ttc_s is not None  # no period: every cell unknown
                 else np.full(result.ttc_frames.shape, np.nan, np.float32))
        self.ttc_publisher.publish(array_to_image(ttc_s, header))
        if self.debug_publisher.get_subscription_count() > 0:
            self.debug_publisher.publish(array_to_image(
                colorize_depth(result.classes, result.n_classes), header))


main = main_for(EgoMotionNode)

if __name__ == '__main__':
    main()
