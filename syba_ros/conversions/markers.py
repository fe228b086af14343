"""
visualization_msgs/MarkerArray of the vehicle warnings, drawn in the image plane.

See docs/ros_interface.md, "`~/debug/markers` (visualization_msgs/MarkerArray)".
"""

MARKER_METRES_PER_PIXEL = 0.01  # image-plane markers: 1 px = 1 cm, x right, y down (z = 0)
_LEVEL_COLOURS = {'WARN': (1.0, 0.65, 0.0), 'ERROR': (1.0, 0.0, 0.0)}


def warnings_to_markers(warnings, header=None, lifetime_s=0.5):
    """
    Return the MarkerArray of VehicleWarnings: a box outline and a label per warning.

    The markers lie in the image plane. The first is DELETEALL, so the boxes of vehicles this
    message does not warn about disappear.
    """
    from builtin_interfaces.msg import Duration
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    def base(marker_id, marker_type, namespace):
        marker = Marker(ns=namespace, id=marker_id, type=marker_type, action=Marker.ADD)
        if header is not None:
            marker.header = header
        marker.pose.orientation.w = 1.0
        marker.lifetime = Duration(sec=int(lifetime_s), nanosec=int(lifetime_s % 1 * 1e9))
        return marker

    scale = MARKER_METRES_PER_PIXEL
    markers = [Marker(action=Marker.DELETEALL)]
    if header is not None:
        markers[0].header = header
    for w in warnings:
        r, g, b = _LEVEL_COLOURS.get(w.level, (1.0, 1.0, 0.0))
        box = base(int(w.track_id), Marker.LINE_STRIP, 'syba/vehicles')
        corners = [(w.x, w.y), (w.x + w.width, w.y), (w.x + w.width, w.y + w.height),
                   (w.x, w.y + w.height), (w.x, w.y)]
        box.points = [Point(x=float(px) * scale, y=float(py) * scale, z=0.0) for px, py in corners]
        box.scale.x = 2.0 * scale
        box.color.r, box.color.g, box.color.b, box.color.a = r, g, b, 1.0
        label = base(int(w.track_id), Marker.TEXT_VIEW_FACING, 'syba/labels')
        label.pose.position.x = float(w.x) * scale
        label.pose.position.y = (float(w.y) - 8.0) * scale
        label.scale.z = 12.0 * scale
        label.text = f'{w.track_id} {w.event}'
        label.color.r, label.color.g, label.color.b, label.color.a = r, g, b, 1.0
        markers += [box, label]
    return MarkerArray(markers=markers)
