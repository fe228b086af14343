"""
`syba_ros record -o OUT TOPIC...`: write topics to a rosbag2 (ros2 bag record).

Ctrl-C, SIGTERM or ``--duration`` end the recording and close the bag properly. See
docs/ros_interface.md, "Running without a ROS install (this venv)".
"""
from collections import Counter
from pathlib import Path
import time

from .common import non_negative_number
from ..errors import InputError

HISTORY_DEPTH = 100  # a burst of big messages must not overwrite the subscriber's queue


def register(subparsers):
    parser = subparsers.add_parser('record', help='record topics to a rosbag2')
    parser.add_argument('topics', nargs='+', metavar='TOPIC')
    parser.add_argument('-o', '--output', required=True, help='bag folder to create')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    parser.add_argument('--duration', type=non_negative_number, default=0.0,
                        help='stop after S seconds (0 = until Ctrl-C)')
    parser.add_argument('--use-sim-time', action='store_true',
                        help='stamp messages in the bag with /clock time')
    parser.set_defaults(func=run, needs_ros=True)


def run(args) -> int:
    from rosbags.rosbag2 import StoragePlugin, Writer

    from ..ros.topics import check_topic_names

    output = Path(args.output)
    if output.exists():
        raise InputError(f'{output}: already exists')
    topics = [t if t.startswith('/') else '/' + t for t in args.topics]
    check_topic_names(topics)
    storage = StoragePlugin.MCAP if args.storage == 'mcap' else StoragePlugin.SQLITE3
    writer = Writer(output, version=9, storage_plugin=storage)
    writer.open()
    try:
        from ..ros.lifecycle import tool_session

        with tool_session():
            counts = _record(args, topics, writer)
    finally:
        writer.close()
    total = sum(counts.values())
    detail = ', '.join(f'{t}: {counts[t]}' for t in topics)
    print(f'recorded {total} messages to {output} ({detail})', flush=True)
    return 0


def _qos_like_publishers(node, topic):
    from rclpy.qos import ReliabilityPolicy

    from ..ros import qos

    publishers = node.get_publishers_info_by_topic(topic)
    reliable = publishers and all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                                  for p in publishers)
    return qos.profile('reliable' if reliable else 'sensor', HISTORY_DEPTH)


def _record(args, topics, writer) -> Counter:
    """
    Record the topics until Ctrl-C or --duration; return the messages written per topic.

    Subscriptions are raw (CDR bytes go to the bag untouched), made as soon as each topic
    appears in the graph, with the publishers' reliability so nothing is dropped on the way.
    """
    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rosbags.typesys import Stores, get_typestore

    from ..ros.topics import message_class

    typestore = get_typestore(Stores.ROS2_JAZZY)
    node = Node('syba_ros_record',
                parameter_overrides=[Parameter('use_sim_time', value=args.use_sim_time)])
    counts = Counter(dict.fromkeys(topics, 0))
    subscribed = {}

    def write(connection, topic):
        def callback(raw):
            writer.write(connection, node.get_clock().now().nanoseconds, raw)
            counts[topic] += 1
        return callback

    def subscribe_new_topics():
        for topic, types in node.get_topic_names_and_types():
            if topic in topics and topic not in subscribed and node.count_publishers(topic):
                msgtype = types[0]
                if msgtype not in typestore.types:
                    raise InputError(f'{topic}: type {msgtype} is unknown to the bag writer')
                connection = writer.add_connection(topic, msgtype, typestore=typestore)
                subscribed[topic] = node.create_subscription(
                    message_class(msgtype), topic, write(connection, topic),
                    _qos_like_publishers(node, topic), raw=True)
                print(f'recording {topic} ({msgtype})', flush=True)

    # discovery runs on the steady clock: sim time stands still until the first /clock
    node.create_timer(0.1, subscribe_new_topics, clock=Clock(clock_type=ClockType.STEADY_TIME))
    subscribe_new_topics()
    deadline = time.monotonic() + args.duration if args.duration > 0 else None
    try:
        while deadline is None or time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
    return counts
