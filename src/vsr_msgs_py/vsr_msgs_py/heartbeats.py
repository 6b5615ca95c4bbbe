"""Who serves: heartbeats sent by learners and workers, and the table their users keep.

Discovery through heartbeats rather than the ROS graph: the graph keeps the endpoints
of a SIGKILLed process for a long time, a silent heartbeat shows it at once.
"""
import itertools
import math
import secrets
import time
from typing import Callable

from rclpy.node import Node

from vsr_msgs.msg import Heartbeat
from vsr_msgs_py import topics
from vsr_msgs_py.convert import server_name
from vsr_msgs_py.trust import Trust

FAST = 5                     # heartbeats per period in a node's first period


def send_heartbeats(node: Node, trust: Trust, topic: str, server: str, load: Callable[[], int], group=None) -> None:
    """Publish `server` and its load on `topic` every HEARTBEAT_PERIOD, and FAST times as
    often in the first period: a node that just started is heard while discovery settles,
    so work reaches it at once."""
    publish = trust.publisher(Heartbeat, topic, topics.HEARTBEAT_QOS)
    started, boot, sequence = time.monotonic(), secrets.randbits(64), itertools.count(1)

    def beat():
        publish(Heartbeat(server=server, load=load(), boot=boot, sequence=next(sequence)))

    def early():
        if time.monotonic() - started >= topics.HEARTBEAT_PERIOD:
            fast.cancel()
        else:
            beat()
    node.create_timer(topics.HEARTBEAT_PERIOD, beat, callback_group=group)
    fast = node.create_timer(topics.HEARTBEAT_PERIOD / FAST, early, callback_group=group)


class Servers:
    """The servers heard on a heartbeat topic (signed, with a valid name), with the time
    each was last heard; `on_new` is called when one is heard that was not alive, so work
    reaches it at once."""

    def __init__(self, node: Node, trust: Trust, topic: str, group=None, on_new: Callable[[], None] = lambda: None):
        self.last_heard: dict[str, float] = {}
        self.counts: dict[str, tuple[int, int]] = {}      # server -> (boot, sequence) of its newest heartbeat
        self.boots: dict[str, set[int]] = {}              # server -> every boot heard of it
        self.on_new = on_new
        trust.subscription(Heartbeat, topic, self._heard, topics.HEARTBEAT_QOS, callback_group=group)

    def _heard(self, msg: Heartbeat) -> None:
        now = time.monotonic()
        server = server_name(msg.server)
        boot, sequence = self.counts.get(server, (None, 0))
        if msg.boot == boot and msg.sequence <= sequence or msg.boot != boot and msg.boot in self.boots.get(server, ()):
            raise ValueError(f"a heartbeat of {server} heard before (a replay)")
        self.counts[server] = (msg.boot, msg.sequence)
        self.boots.setdefault(server, set()).add(msg.boot)
        new = now - self.last_heard.get(server, -math.inf) >= topics.HEARTBEAT_TIMEOUT
        self.last_heard[server] = now
        if new:
            self.on_new()

    def alive(self) -> set[str]:
        now = time.monotonic()
        return {name for name, heard in self.last_heard.items() if now - heard < topics.HEARTBEAT_TIMEOUT}
