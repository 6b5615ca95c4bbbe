"""What a node takes from the wire: signed messages only, each checked before use, and
one log line per kind of problem however often it comes (a broken or hostile sender can
send thousands a second; the log must stay readable and the node must go on serving).
"""
import re
import time
from typing import Callable

from rclpy.node import Node
from rclpy.serialization import deserialize_message

from vsr_msgs_py.signing import Key

QUIET = 10.0                 # seconds a kind of rejection stays quiet after it is logged
KINDS = 1000                 # kinds remembered (a sender varying its names cannot fill memory)


class Trust:
    """A node's key and its log of rejected input."""

    def __init__(self, node: Node, key: Key):
        self.node, self.key = node, key
        self._last: dict[str, tuple[float, int]] = {}     # kind -> (logged at, dropped since)

    def reject(self, text: str) -> None:
        """Log `text` unless one of its kind (the same text but for numbers and quoted
        names) was logged in the last QUIET seconds; then count it."""
        kind = re.sub(r"'[^']*'|\d+", "#", text)[:120]
        if len(self._last) >= KINDS:
            self._last.clear()
        now = time.monotonic()
        logged, dropped = self._last.get(kind, (-QUIET, 0))
        if now - logged < QUIET:
            self._last[kind] = (logged, dropped + 1)
            return
        more = f" ({dropped} more like it since the last such line)" if dropped else ""
        self.node.get_logger().error(text + more)
        self._last[kind] = (now, 0)

    def signed(self, msg, what: str, request=None) -> bool:
        """True if `msg` (the answer to `request`, if given) carries our signature; else
        the rejection is logged."""
        if self.key.verify(msg, request):
            return True
        self.reject(f"dropped {what}: not signed with the deployment key")
        return False

    def sign(self, msg, request=None):
        return self.key.sign(msg, request)

    def publisher(self, kind, topic: str, qos) -> Callable:
        """A publish function that signs what it publishes."""
        publisher = self.node.create_publisher(kind, topic, qos)
        return lambda msg: publisher.publish(self.key.sign(msg))

    def subscription(self, kind, topic: str, callback: Callable, qos, node: Node | None = None, **options):
        """A subscription (of our node, or of `node`) that passes on only signed messages,
        and keeps serving when the callback raises ValueError (a message that fails its
        checks: logged, dropped). It takes the CDR bytes and decodes them here: a message
        that does not decode is then one rejection, where rmw's own decoding would leave
        rcutils' error state set and print a block for each next one."""
        def take(data: bytes):
            try:
                msg = deserialize_message(data, kind)
            except Exception as error:
                self.reject(f"dropped a message on {topic}: it does not decode ({error})")
                return
            if not self.signed(msg, f"a message on {topic}"):
                return
            try:
                callback(msg)
            except ValueError as error:
                self.reject(f"dropped a message on {topic}: {error}")
            except Exception as error:              # a check that does not know this message yet
                self.reject(f"dropped a message on {topic}: {type(error).__name__}: {error}")
        return (node or self.node).create_subscription(kind, topic, take, qos, raw=True, **options)
