"""surround_monitor: camera images + motion fields in, vehicle warnings out.

A field is paired with the image of the same stamp and the image of the stamp it starts from
(which the matcher sends with it; a producer that does not gets the newest buffered image
before it), so the node keeps the last ``image_buffer`` images keyed by stamp. Fields usually
arrive after their image (the matcher needs time); a field whose image has not come yet
waits; one whose image or previous image was lost or has left the buffer, or whose image
size is not the images' (the node's camera topic is not the matcher's), is dropped and
counted.
"""
from collections import Counter, OrderedDict, deque
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import Image, PointCloud2
from visualization_msgs.msg import MarkerArray

from ..core.config import check, setting
from ..core.monitor import MonitorConfig, SurroundMonitor as Monitor, draw_monitor
from ..ros import qos
from ..ros.camera import CameraSubscription, ContinuityOptions, TransportOptions, discontinuity
from ..ros.conversions import (array_to_image, read_motion_field_cloud, stamp_ns,
                               warnings_to_diagnostics, warnings_to_markers)
from ..ros.health import HealthConfig, HealthReporter
from ..ros.params import ConfigParameters
from ..ros.runner import KeyedThrottle, MessageGuard, main_for


@dataclass(frozen=True)
class PairingOptions:
    image_buffer: int = setting(10, 'recent images kept to pair with motion fields by stamp',
                                2, 200)

    def validate(self):
        return check(self)


PARAMETER_GROUPS = [('', MonitorConfig), ('', TransportOptions), ('', ContinuityOptions),
                    ('', PairingOptions), ('health', HealthConfig)]


class SurroundMonitor(Node):
    def __init__(self, **kwargs):
        super().__init__('surround_monitor', **kwargs)
        self.params = ConfigParameters(self, PARAMETER_GROUPS, self._reconfigure)
        self.monitor = Monitor(self.params[MonitorConfig])
        self.warning_publisher = self.create_publisher(DiagnosticArray, 'warnings', qos.RESULTS)
        self.marker_publisher = self.create_publisher(MarkerArray, '~/debug/markers', qos.RESULTS)
        self.debug_publisher = self.create_publisher(Image, '~/debug/image', qos.RESULTS)
        self.images = OrderedDict()  # stamp_ns -> image, oldest first
        self.pending = deque()  # (header, field, previous stamp) waiting for their image
        self.previous_stamp = None
        self.counts = Counter()
        self.drop_log = KeyedThrottle()  # a line per drop reason, at most one per 5 s each
        self.health = HealthReporter(self, self.counts, self.params[HealthConfig])
        guard = MessageGuard(self, self.counts, self.health)
        self.camera = CameraSubscription(self, self._on_image, guard)
        self.camera.use(self.params[TransportOptions].image_transport)
        self.create_subscription(PointCloud2, 'motion_field',
                                 guard.wrap(self._on_field, 'motion_field'), qos.RESULTS)

    def _reconfigure(self, params):
        if params[MonitorConfig] != self.monitor.config:
            self.monitor = Monitor(params[MonitorConfig])  # tracks restart with the new knobs
        self.camera.use(params[TransportOptions].image_transport)
        self.health.configure(params[HealthConfig])

    def _on_image(self, msg, image):
        self.counts['images'] += 1
        stamp = stamp_ns(msg.header.stamp)
        if self.images:
            newest_stamp, newest = next(reversed(self.images.items()))
            if stamp <= newest_stamp or newest.shape[:2] != image.shape[:2]:
                self.images.clear()  # a loop or a new resolution: the old images cannot pair
        self.images[stamp] = image
        while len(self.images) > self.params[PairingOptions].image_buffer:
            self.images.popitem(last=False)
        self._process_pending()

    def _on_field(self, msg):
        self.counts['fields'] += 1
        field, previous = read_motion_field_cloud(msg)
        stamp = stamp_ns(msg.header.stamp)
        # Fields come in stamp order: one older than those waiting means the stream started
        # over (a bag loop), and the waiting ones belong to the old pass: they cannot pair.
        while self.pending and stamp_ns(self.pending[-1][0].stamp) >= stamp:
            self.pending.pop()
            self._drop('stream_restarted')
        self.pending.append((msg.header, field, previous))
        while len(self.pending) > self.params[PairingOptions].image_buffer:
            self.pending.popleft()
            self._drop('field_waited_too_long')
        self._process_pending()

    def _process_pending(self):
        while self.pending:
            header, field, previous = self.pending[0]
            stamp = stamp_ns(header.stamp)
            if stamp not in self.images:
                if self.images and stamp < next(reversed(self.images)):
                    self.pending.popleft()  # images come in stamp order: this one was lost
                    self._drop('image_missing')
                    continue
                return  # its image has not arrived yet
            self.pending.popleft()
            if previous is None:  # a producer that does not say: the newest image before
                previous = max((s for s in self.images if s < stamp), default=None)
            if previous not in self.images:
                self._drop('no_previous_image')
                continue
            if not field.made_on(self.images[stamp].shape):  # the camera topic is another
                self._drop('size_mismatch')  # than the matcher's, or resized
                continue
            self._monitor(header, stamp, previous, self.images[previous], self.images[stamp],
                          field)

    def _drop(self, reason):
        self.counts[f'dropped {reason}'] += 1
        if self.drop_log.ready(reason):
            self.get_logger().warning(f'motion field dropped: {reason} '
                                      f'({self.counts[f"dropped {reason}"]} so far)')

    def _monitor(self, header, stamp, previous_stamp, prev_image, image, field):
        reason = discontinuity(self.previous_stamp, stamp,
                               self.params[ContinuityOptions].max_stamp_jump)
        if reason:
            self.counts[f'restart {reason}'] += 1
            self.monitor.reset()
        self.previous_stamp = stamp
        result = self.monitor.update(prev_image, image, field, stamp, previous_stamp)
        self.warning_publisher.publish(warnings_to_diagnostics(result.warnings, header))
        self.counts['pairs'] += 1
        self.marker_publisher.publish(warnings_to_markers(result.warnings, header))
        if self.debug_publisher.get_subscription_count() > 0:
            self.debug_publisher.publish(array_to_image(draw_monitor(image, result), header))


main = main_for(SurroundMonitor)

if __name__ == '__main__':
    main()
