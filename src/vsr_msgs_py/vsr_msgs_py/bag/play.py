"""A bag's messages published again on their topics, with their recorded QoS and timing,
as `ros2 bag play` does: for other nodes, tools or a new recorder."""
import time
from pathlib import Path

import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from vsr_msgs_py.bag.reader import check, messages
from vsr_msgs_py.interfaces import message_type

MAX_PAUSE = 5.0              # seconds: a longer pause in a recording (a resumed run's downtime) is played as this
ACK_TIMEOUT = 5.0            # seconds play waits, at its end, for subscribers to take what it published
KEPT = 1000                  # messages a publisher keeps for late subscribers (a generation's results)


def adapted_qos(offered: list[dict]) -> QoSProfile:
    """QoS that matches every offered profile (qos_dict()s of a bag) and loses nothing they keep:
    reliable and transient-local where all of them are, as rosbag2's adaptive QoS; endpoint
    QoS does not tell the depth, so up to KEPT messages are kept."""
    def every(policy, value):
        return bool(offered) and all(q.get(policy) == value for q in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=KEPT,
                      reliability=ReliabilityPolicy.RELIABLE if every("reliability", "reliable")
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if every("durability", "transient_local")
                      else DurabilityPolicy.VOLATILE)


def play(bag: Path, topics: list[str] | None, rate: float, delay: float) -> tuple[int, int]:
    """Publish the messages of `bag` (on `topics`, default all) `rate` times as fast as they
    were recorded, after `delay` seconds for subscribers to discover the player; the
    messages and topics published. ValueError naming a topic the bag does not have."""
    info = check(bag)
    wanted = topics or sorted(info.topics)
    unknown = sorted(set(wanted) - set(info.topics))
    if unknown:
        raise ValueError(f"{bag} has no topic {', '.join(unknown)}; it has {', '.join(sorted(info.topics))}")
    rclpy.init()
    node = rclpy.create_node("replay")
    try:
        publishers = {name: node.create_publisher(message_type(info.topics[name][0]), name,
                                                  adapted_qos(info.qos[name])) for name in wanted}
        time.sleep(delay)                       # as ros2 bag play --delay: subscribers discover us
        count, started, first, previous = 0, time.monotonic(), None, None
        for topic, _, data, log_time in messages(bag, topics=wanted):
            first = log_time if first is None else first
            if previous is not None and log_time - previous > MAX_PAUSE * 1e9:
                first += log_time - previous - int(MAX_PAUSE * 1e9)     # a stopped run's downtime
            previous = log_time
            wait = started + (log_time - first) / 1e9 / rate - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            publishers[topic].publish(data)
            count += 1
        for publisher in publishers.values():      # latched messages reach the subscribers before we go
            publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))
        return count, len(publishers)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
