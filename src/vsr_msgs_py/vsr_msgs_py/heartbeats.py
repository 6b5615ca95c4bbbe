"""Who serves: heartbeats sent by learners and workers, and the table their users keep.

Discovery through heartbeats rather than the ROS graph: the graph keeps the endpoints
of a SIGKILLed process for a long time, a silent heartbeat shows it at once.
"""
import math
import time
from typing import Callable

from rclpy.node import Node

from vsr_msgs.msg import Heartbeat
from vsr_msgs_py import topics

FAST = 5                     # heartbeats per period in a node's first period


def send_heartbeats(node: Node, topic: str, server: str, load: Callable[[], int], group=None) -> None:
    """Publish `server` and its load on `topic` every HEARTBEAT_PERIOD, and FAST times as
    often in the first period: a node that just started is heard while discovery settles,
    so work reaches it at once."""
    publisher = node.create_publisher(Heartbeat, topic, topics.HEARTBEAT_QOS)
    started = time.monotonic()

    def beat():
        publisher.publish(Heartbeat(server=server, load=load()))

    def early():
        if time.monotonic() - started >= topics.HEARTBEAT_PERIOD:
            fast.cancel()
        else:
            beat()
    node.create_timer(topics.HEARTBEAT_PERIOD, beat, callback_group=group)
    fast = node.create_timer(topics.HEARTBEAT_PERIOD / FAST, early, callback_group=group)


class Servers:
    """The servers heard on a heartbeat topic, with the time each was last heard;
    `on_new` is called when one is heard that was not alive, so work reaches it at once."""

    def __init__(self, node: Node, topic: str, group=None, on_new: Callable[[], None] = lambda: None):
        self.last_heard: dict[str, float] = {}
        self.on_new = on_new
        node.create_subscription(Heartbeat, topic, self._heard, topics.HEARTBEAT_QOS, callback_group=group)

    def _heard(self, msg: Heartbeat) -> None:
        now = time.monotonic()
        new = now - self.last_heard.get(msg.server, -math.inf) >= topics.HEARTBEAT_TIMEOUT
        self.last_heard[msg.server] = now
        if new:
            self.on_new()

    def alive(self) -> set[str]:
        now = time.monotonic()
        return {name for name, heard in self.last_heard.items() if now - heard < topics.HEARTBEAT_TIMEOUT}
