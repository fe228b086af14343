"""
`syba_ros play BAG`: publish a rosbag2's messages at their recorded timing (ros2 bag play).

The raw CDR bytes are published as they are, so any message type installed in the environment
plays without conversion. See docs/ros_interface.md, "Running without a ROS install (this venv)".
"""
import argparse
from collections import Counter
from pathlib import Path
import time

from .common import count, non_negative_number, positive_count, positive_number
from ..errors import InputError, one_line
from ..io.frames import open_bag

CLOCK_HZ = 40.0
# Best-effort readers send no acks to wait for; a writer destroyed right after its last message
# loses it for a reader that was busy (measured: 1 run in 5). Stay this long after the end.
LINGER_S = 0.5
MIN_LOOP_NS = 1_000_000  # a loop pass lasts the whole bag: one under 1 ms would only spin


def register(subparsers):
    parser = subparsers.add_parser('play', help='publish a rosbag2 at its recorded timing')
    parser.add_argument('bag', help='rosbag2 folder (mcap or sqlite3)')
    parser.add_argument('--rate', type=positive_number, default=1.0,
                        help='playback speed (default 1)')
    parser.add_argument('--loop', action='store_true', help='play again from the start at the end')
    parser.add_argument('--clock', action='store_true',
                        help=f'publish the bag time on /clock at {CLOCK_HZ:g} Hz')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC', help='play only these topics')
    parser.add_argument('--remap', nargs='+', default=[], metavar='FROM:=TO',
                        help='publish a topic under another name')
    parser.add_argument('--qos', choices=('reliable', 'sensor'), default='reliable',
                        help='publisher QoS: reliable keep-last (default; matches every '
                             'subscriber) or sensor data (best effort)')
    parser.add_argument('--qos-depth', type=positive_count, default=10,
                        help='publisher history depth')
    parser.add_argument('--delay', type=non_negative_number, default=0.0,
                        help='seconds to wait before the first message (after the subscribers '
                             'are there: they may not have matched this player yet)')
    parser.add_argument('--wait-subscribers', type=subscriber_wait, nargs='+', default=[],
                        metavar='[TOPIC=]N',
                        help='before playing, wait (up to 20 s) until every topic has N '
                             "subscribers; TOPIC=N sets a topic's own count (as played, "
                             'before --remap), e.g. 2 /camera/camera_info=1')
    parser.set_defaults(func=run, needs_ros=True)


def _remaps(pairs):
    remaps = {}
    for pair in pairs:
        source, sep, target = pair.partition(':=')
        if not sep or not source or not target:
            raise ValueError(f'--remap takes FROM:=TO, got {pair!r}')
        remaps[source] = target
    return remaps


def _open(bag: Path, topics):
    reader = open_bag(bag)
    connections = [c for c in reader.connections if not topics or c.topic in topics]
    missing = sorted(set(topics or ()) - {c.topic for c in connections})
    if missing or not connections:
        listed = ', '.join(sorted(reader.topics))
        reader.close()
        raise InputError(f'{bag}: no topic {", ".join(missing) or "to play"} '
                         f'(has {listed or "none"})')
    return reader, connections


def run(args) -> int:
    """Play the bag; with ``--clock`` the bag time goes out on /clock (for use_sim_time)."""
    remaps = _remaps(args.remap)
    reader, connections = _open(Path(args.bag), args.topics)
    try:
        messages = sum(c.msgcount for c in connections)
        if args.loop and (messages == 0 or reader.duration < MIN_LOOP_NS):
            raise InputError(f'{args.bag}: cannot loop {messages} message(s) in a bag of '
                             f'{reader.duration / 1e9:.3f} s (it would republish as fast as it '
                             f'can)')
        from ..ros.lifecycle import tool_session

        with tool_session():
            return _play(args, reader, connections, messages, remaps)
    finally:
        reader.close()


def _play(args, reader, connections, messages, remaps) -> int:
    from rclpy.duration import Duration
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from ..ros import qos
    from ..ros.topics import check_topic_names, message_class

    check_topic_names(remaps.values())
    node = Node('syba_ros_play')
    profile = qos.profile(args.qos, args.qos_depth)
    publishers = {}
    for c in connections:
        if c.topic not in publishers:
            publishers[c.topic] = node.create_publisher(message_class(c.msgtype),
                                                        remaps.get(c.topic, c.topic), profile)
    clock = node.create_publisher(Clock, '/clock', qos.CLOCK) if args.clock else None
    print(f'playing {messages} messages on '
          f'{", ".join(sorted(p.topic_name for p in publishers.values()))} '
          f'({reader.duration / 1e9:.2f} s at {args.rate:g}x)', flush=True)
    published = Counter()  # grows per message, so an interrupted pass is counted too
    try:
        _wait_for_subscribers(publishers, args.wait_subscribers)
        time.sleep(args.delay)
        while True:
            _play_once(reader, connections, publishers, clock, args.rate, published,
                       to_the_end=args.loop)
            if not args.loop:
                break
        for publisher in publishers.values():  # reliable subscribers get the last messages
            publisher.wait_for_all_acked(Duration(seconds=2.0))
        time.sleep(LINGER_S)
    except KeyboardInterrupt:
        print('interrupted', flush=True)
    finally:
        node.destroy_node()
    print(f'published {published["messages"]} messages', flush=True)
    return 0


def subscriber_wait(text: str) -> tuple:
    """Parse --wait-subscribers: 'N' (every topic) or 'TOPIC=N' -> (topic, N)."""
    topic, sep, number = text.rpartition('=')
    if sep and not topic:
        raise argparse.ArgumentTypeError(f'expected N or TOPIC=N, got {text!r}')
    return (topic or None), count(number)


def _wait_for_subscribers(publishers: dict, waits, timeout_s=20.0):
    """Wait until each played topic (bag name -> publisher) has its wanted subscriber count."""
    default = dict(waits).get(None, 0)
    wanted = {publisher: dict(waits).get(topic, default)
              for topic, publisher in publishers.items()}
    unknown = sorted({t for t, _ in waits if t is not None} - set(publishers))
    if unknown:
        print(f'--wait-subscribers names topics not played: {", ".join(unknown)}', flush=True)
    deadline = time.monotonic() + timeout_s
    while any(p.get_subscription_count() < n for p, n in wanted.items()):
        if time.monotonic() > deadline:
            short = [p.topic_name for p, n in wanted.items() if p.get_subscription_count() < n]
            print(f'still waiting for subscribers on {", ".join(short)}; playing anyway',
                  flush=True)
            return
        time.sleep(0.05)


def _messages(reader, connections):
    """
    Yield the bag's messages; a bag damaged in the middle ends them with InputError.

    What was played stays played, whatever rosbags raises for the damage.
    """
    read = 0
    try:
        for message in reader.messages(connections=connections):
            yield message
            read += 1
    except Exception as error:
        raise InputError(f'{reader.path}: bag is corrupt after {read} messages '
                         f'({one_line(error)})') from error


def _play_once(reader, connections, publishers, clock, rate, published: Counter,
               to_the_end=False):
    """
    Publish the messages at their bag times, counting them in ``published['messages']``.

    With to_the_end, the pass lasts until the bag ends (a loop of some of its topics then keeps
    the bag's period, not just theirs).
    """
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock

    def publish_clock(bag_ns):
        if clock is not None:
            clock.publish(Clock(clock=Time(sec=bag_ns // 1_000_000_000,
                                           nanosec=bag_ns % 1_000_000_000)))

    start_wall, start_bag = time.monotonic(), reader.start_time

    def wait_until(bag_ns):
        due = start_wall + (bag_ns - start_bag) / 1e9 / rate
        while True:
            now = time.monotonic()
            if now >= due:
                break
            time.sleep(min(due - now, 1.0 / CLOCK_HZ))
            publish_clock(start_bag + int(min(time.monotonic() - start_wall, due - start_wall)
                                          * rate * 1e9))
        publish_clock(bag_ns)

    for connection, bag_ns, raw in _messages(reader, connections):
        wait_until(bag_ns)
        publishers[connection.topic].publish(raw)
        published['messages'] += 1
    if to_the_end:
        wait_until(reader.end_time)
