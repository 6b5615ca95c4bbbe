"""Who serves: heartbeats sent by learners and workers, and the table their users keep.

Discovery through heartbeats rather than the ROS graph: the graph keeps the endpoints
of a SIGKILLed process for a long time, a silent heartbeat shows it at once.
"""
import time
from typing import Callable

from rclpy.node import Node

from vsr_msgs.msg import Heartbeat
from vsr_msgs_py import topics


def send_heartbeats(node: Node, topic: str, server: str, load: Callable[[], int], group=None) -> None:
    """Publish `server` and its load on `topic` every HEARTBEAT_PERIOD."""
    publisher = node.create_publisher(Heartbeat, topic, topics.HEARTBEAT_QOS)
    node.create_timer(topics.HEARTBEAT_PERIOD, lambda: publisher.publish(Heartbeat(server=server, load=load())),
                      callback_group=group)


class Servers:
    """The servers heard on a heartbeat topic, with the time each was last heard."""

    def __init__(self, node: Node, topic: str, group=None):
        self.last_heard: dict[str, float] = {}
        node.create_subscription(Heartbeat, topic, self._heard, topics.HEARTBEAT_QOS, callback_group=group)

    def _heard(self, msg: Heartbeat) -> None:
        self.last_heard[msg.server] = time.monotonic()

    def alive(self) -> set[str]:
        now = time.monotonic()
        return {name for name, heard in self.last_heard.items() if now - heard < topics.HEARTBEAT_TIMEOUT}
