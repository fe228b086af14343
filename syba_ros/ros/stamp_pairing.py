"""
Pairs each motion field with the images it was made from, by stamp, as surround_monitor needs.

Pure Python: tested without a ROS graph.
See docs/ros_interface.md, "`warnings` (diagnostic_msgs/DiagnosticArray)".
"""
from collections import deque, OrderedDict
from typing import Any, Callable, NamedTuple, Optional


class FieldPair(NamedTuple):
    """A field ready for the monitor, with the two images it joins."""

    header: Any  # the field message's header: the outputs are stamped with it
    stamp: int  # ns, the current image's
    previous_stamp: int  # ns, the image the field starts from
    previous_image: Any
    image: Any
    field: Any


class StampPairing:
    """
    The last ``capacity`` images keyed by stamp, and the fields waiting for theirs.

    A field is paired with the image of its stamp and of the stamp it starts from (a producer
    that does not say gets the newest buffered image before it). Fields usually arrive after
    their image; one whose image has not come yet waits. One whose image or previous image was
    lost or left the buffer, whose image size is not the images' (another camera, or a
    resize), or that waited too long is dropped: ``on_drop(reason)`` is called with
    'stream_restarted', 'field_waited_too_long', 'image_missing', 'no_previous_image' or
    'size_mismatch'. Images and fields come in stamp order; one older than the newest starts
    the stream over (a bag loop).
    """

    def __init__(self, capacity: int, on_drop: Callable[[str], None]):
        self.capacity, self.on_drop = capacity, on_drop
        self.images = OrderedDict()  # stamp_ns -> image, oldest first
        self.pending = deque()  # (header, stamp, field, previous stamp or None)

    def add_image(self, stamp: int, image) -> list:
        """Buffer an image; return the FieldPairs it completes, in stamp order."""
        if self.images:
            newest_stamp, newest = next(reversed(self.images.items()))
            if stamp <= newest_stamp or newest.shape[:2] != image.shape[:2]:
                self.images.clear()  # a loop or a new resolution: the old images cannot pair
        self.images[stamp] = image
        while len(self.images) > self.capacity:
            self.images.popitem(last=False)
        return self._ready()

    def add_field(self, header, stamp: int, field, previous_stamp: Optional[int]) -> list:
        """
        Queue a field and return the FieldPairs ready now, in stamp order.

        previous_stamp: where the field starts, None when it does not say.
        """
        # One older than those waiting means the stream started over: they cannot pair.
        while self.pending and self.pending[-1][1] >= stamp:
            self.pending.pop()
            self.on_drop('stream_restarted')
        self.pending.append((header, stamp, field, previous_stamp))
        while len(self.pending) > self.capacity:
            self.pending.popleft()
            self.on_drop('field_waited_too_long')
        return self._ready()

    def _ready(self) -> list:
        pairs = []
        while self.pending:
            header, stamp, field, previous = self.pending[0]
            if stamp not in self.images:
                if self.images and stamp < next(reversed(self.images)):
                    self.pending.popleft()  # images come in stamp order: this one was lost
                    self.on_drop('image_missing')
                    continue
                break  # its image has not arrived yet
            self.pending.popleft()
            if previous is None:
                previous = max((s for s in self.images if s < stamp), default=None)
            if previous not in self.images:
                self.on_drop('no_previous_image')
                continue
            if not field.made_on(self.images[stamp].shape):
                self.on_drop('size_mismatch')
                continue
            pairs.append(FieldPair(header, stamp, previous, self.images[previous],
                                   self.images[stamp], field))
        return pairs
