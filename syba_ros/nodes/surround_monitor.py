"""
surround_monitor: camera images + motion fields in, vehicle warnings out.

A StampPairing (ros/stamp_pairing.py) pairs each field with its images, dropping and counting
those that cannot pair. See docs/ros_interface.md, "`warnings` (diagnostic_msgs/DiagnosticArray)".
"""
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import Image, PointCloud2
from visualization_msgs.msg import MarkerArray

from ..conversions.diagnostics import warnings_to_diagnostics
from ..conversions.field_cloud import read_motion_field_cloud
from ..conversions.image import array_to_image
from ..conversions.markers import warnings_to_markers
from ..conversions.stamps import stamp_ns
from ..core.config import check, setting
from ..core.drawing import draw_monitor
from ..core.monitor import MonitorConfig, SurroundMonitor
from ..ros import qos
from ..ros.camera import CameraSubscription, TransportOptions
from ..ros.continuity import ContinuityOptions, RestartWatch
from ..ros.counts import NodeCounts
from ..ros.guard import KeyedThrottle, MessageGuard
from ..ros.health import HealthConfig, HealthReporter
from ..ros.lifecycle import main_for
from ..ros.params import ConfigParameters
from ..ros.stamp_pairing import StampPairing


@dataclass(frozen=True)
class PairingOptions:
    image_buffer: int = setting(10, 'recent images kept to pair with motion fields by stamp',
                                2, 200)

    def validate(self):
        return check(self)


PARAMETER_GROUPS = [('', MonitorConfig), ('', TransportOptions), ('', ContinuityOptions),
                    ('', PairingOptions), ('health', HealthConfig)]


class SurroundMonitorNode(Node):
    """
    The surround_monitor node: pairs fields with their images and runs ``SurroundMonitor``.

    Each field is paired with the image of its stamp and of the stamp it starts from by a
    StampPairing, which drops and counts the fields that cannot pair.
    """

    def __init__(self, **kwargs):
        super().__init__('surround_monitor', **kwargs)
        self.params = ConfigParameters(self, PARAMETER_GROUPS, self._reconfigure)
        self.monitor = SurroundMonitor(self.params[MonitorConfig])
        self.warning_publisher = self.create_publisher(DiagnosticArray, 'warnings', qos.RESULTS)
        self.marker_publisher = self.create_publisher(MarkerArray, '~/debug/markers', qos.RESULTS)
        self.debug_publisher = self.create_publisher(Image, '~/debug/image', qos.RESULTS)
        self.pairing = StampPairing(self.params[PairingOptions].image_buffer, self._drop)
        self.previous_stamp = None
        self.counts = NodeCounts()
        self.restarts = RestartWatch(self, self.counts)
        self.drop_log = KeyedThrottle()  # a line per drop reason, at most one per 5 s each
        self.health = HealthReporter(self, self.counts, self.params[HealthConfig])
        guard = MessageGuard(self, self.counts, self.health)
        self.camera = CameraSubscription(self, self._on_image, guard)
        self.camera.use(self.params[TransportOptions].image_transport)
        self.create_subscription(PointCloud2, 'motion_field',
                                 guard.wrap(self._on_field, 'motion_field'), qos.RESULTS)

    def _reconfigure(self, params):
        if params[MonitorConfig] != self.monitor.config:
            self.monitor = SurroundMonitor(params[MonitorConfig])  # tracks restart, new knobs
        self.pairing.capacity = params[PairingOptions].image_buffer
        self.camera.use(params[TransportOptions].image_transport)
        self.health.configure(params[HealthConfig])

    def _on_image(self, msg, image):
        self.counts.handled['images'] += 1
        for pair in self.pairing.add_image(stamp_ns(msg.header.stamp), image):
            self._monitor(pair)

    def _on_field(self, msg):
        self.counts.handled['fields'] += 1
        field, previous = read_motion_field_cloud(msg)
        for pair in self.pairing.add_field(msg.header, stamp_ns(msg.header.stamp), field,
                                           previous):
            self._monitor(pair)

    def _drop(self, reason):
        self.counts.dropped[reason] += 1
        if self.drop_log.ready(reason):
            self.get_logger().warning(f'motion field dropped: {reason} '
                                      f'({self.counts.dropped[reason]} so far)')

    def _monitor(self, pair):
        if self.restarts.restarted(self.previous_stamp, pair.stamp,
                                   self.params[ContinuityOptions].max_stamp_jump):
            self.monitor.reset()
        self.previous_stamp = pair.stamp
        result = self.monitor.update(pair.previous_image, pair.image, pair.field, pair.stamp,
                                     pair.previous_stamp)
        self.warning_publisher.publish(warnings_to_diagnostics(result.warnings, pair.header))
        self.counts.handled['pairs'] += 1
        self.marker_publisher.publish(warnings_to_markers(result.warnings, pair.header))
        if self.debug_publisher.get_subscription_count() > 0:
            self.debug_publisher.publish(array_to_image(draw_monitor(pair.image, result),
                                                        pair.header))


main = main_for(SurroundMonitorNode)

if __name__ == '__main__':
    main()
