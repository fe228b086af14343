"""ego_motion: motion fields in; the camera's ego-motion class, a rough depth image and the
time to contact per depth cell out.

The classifier keeps a short history (smoothing, abrupt-motion checks); it starts over when the
field stamps go backwards or jump by more than ``max_stamp_jump``. The image size comes with
every field's points; an empty field takes that of the last field that went through.
"""
from collections import Counter

import numpy as np

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import Image, PointCloud2

from ..core.depth import DepthConfig, colorize_depth, estimate_depth
from ..core.ego_motion import EgoMotionClassifier, EgoMotionConfig, check_field
from ..ros import qos
from ..ros.camera import ContinuityOptions, discontinuity
from ..ros.conversions import (array_to_image, ego_motion_to_diagnostics,
                               read_motion_field_cloud, stamp_ns)
from ..ros.health import HealthConfig, HealthReporter
from ..ros.params import ConfigParameters
from ..ros.runner import KeyedThrottle, MessageGuard, main_for

PARAMETER_GROUPS = [('', EgoMotionConfig), ('', ContinuityOptions), ('depth', DepthConfig),
                    ('health', HealthConfig)]


class EgoMotion(Node):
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
        self.counts = Counter()
        self.restart_log = KeyedThrottle()  # a line per restart reason, at most one per 5 s
        self.health = HealthReporter(self, self.counts, self.params[HealthConfig])
        guard = MessageGuard(self, self.counts, self.health)
        self.create_subscription(PointCloud2, 'motion_field',
                                 guard.wrap(self._on_field, 'motion_field'),
                                 qos.RESULTS)

    def _reconfigure(self, params):
        # The classifier's history length is part of its config: a new one starts over.
        if params[EgoMotionConfig] != self.classifier.config:
            self.classifier = EgoMotionClassifier(params[EgoMotionConfig])
        self.health.configure(params[HealthConfig])

    def _on_field(self, msg):
        field, field_start = read_motion_field_cloud(msg, default_size=self.image_size)
        check_field(field)  # a message refused here leaves the stream's clock as it was
        stamp = stamp_ns(msg.header.stamp)
        reason = discontinuity(self.previous_stamp, stamp,
                               self.params[ContinuityOptions].max_stamp_jump)
        if reason:
            self.counts[f'restart {reason}'] += 1
            if self.restart_log.ready(reason):
                self.get_logger().info(f'starting over: {reason}')
            self.classifier.reset()
        # time to contact is in units of the field's own span (after a lost frame, two
        # periods); a producer that does not say is taken to pair consecutive fields
        start = field_start if field_start is not None else (
            None if reason else self.previous_stamp)
        period_s = None if start is None else (stamp - start) * 1e-9
        self.previous_stamp = stamp
        self.ego_publisher.publish(ego_motion_to_diagnostics(self.classifier.update(field),
                                                             msg.header))
        self.counts['ego_motion'] += 1
        if min(field.image_size) > 0:  # an empty first field has no size to draw depth in
            self._publish_depth(field, msg.header, period_s)
        self.image_size = field.image_size  # only a field that went through sizes empty ones

    def _publish_depth(self, field, header, period_s):
        result = estimate_depth(field, self.params[DepthConfig], period_s=period_s)
        self.depth_publisher.publish(array_to_image(result.classes, header))
        ttc_s = (result.ttc_s if result.ttc_s is not None  # no period: every cell unknown
                 else np.full(result.ttc_frames.shape, np.nan, np.float32))
        self.ttc_publisher.publish(array_to_image(ttc_s, header))
        if self.debug_publisher.get_subscription_count() > 0:
            self.debug_publisher.publish(array_to_image(
                colorize_depth(result.classes, result.n_classes), header))


main = main_for(EgoMotion)

if __name__ == '__main__':
    main()
