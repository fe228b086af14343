"""
Names that come from users, bags or the graph, checked before use.

Topic names and message type names. See docs/reliability.md, "No code from data".
"""
import importlib
import re

from ..errors import InputError


def check_topic_names(topics):
    """Raise InputError naming the first topic that is no valid ROS name (it carries nothing)."""
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name

    for topic in topics:
        try:
            validate_full_topic_name(topic)
        except InvalidTopicNameException:
            raise InputError(f'{topic}: not a valid topic name') from None


MESSAGE_TYPE = re.compile(r'([a-z][a-z0-9_]*)/msg/([A-Z][A-Za-z0-9]*)')


def message_class(msgtype: str):
    """
    Return the rclpy message class of a type name such as 'sensor_msgs/msg/Image'.

    Imported here as rosidl_runtime_py is not a wheel.

    The name comes from a bag or the graph, so only <package>/msg/<Type> is imported, and only
    a ROS message class is returned.
    """
    match = MESSAGE_TYPE.fullmatch(msgtype)
    if not match:
        raise ValueError(f'{msgtype!r} is not a message type name (<package>/msg/<Type>)')
    package, name = match.groups()
    try:
        cls = getattr(importlib.import_module(f'{package}.msg'), name)
    except (ImportError, AttributeError):
        raise ValueError(f'message type {msgtype} is not installed') from None
    if not hasattr(cls, '__import_type_support__'):
        raise ValueError(f'{msgtype} is not a ROS message class')
    return cls
