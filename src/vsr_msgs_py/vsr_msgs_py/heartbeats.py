"""Who serves: heartbeats sent by learners, workers, consumers of episodes and assigners,
and the table their readers keep.

Discovery through heartbeats rather than the ROS graph: the graph keeps the endpoints
of a SIGKILLed process for a long time, a silent heartbeat shows it at once.
"""
import itertools
import math
import secrets
import threading
import time
from typing import Callable

from rclpy.exceptions import InvalidHandle
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from vsr_msgs.msg import Heartbeat
from vsr_msgs_py import topics
from vsr_msgs_py.names import server_name
from vsr_msgs_py.spin import until_shutdown
from vsr_msgs_py.trust import Trust

FAST = 5                     # heartbeats per period in a node's first period
EARLY_GAP = topics.HEARTBEAT_PERIOD / FAST   # seconds at least between two heartbeats


def send_heartbeats(node: Node, trust: Trust, topic: str, server: str, load: Callable[[], int],
                    wake: threading.Event | None = None) -> int:
    """Publish `server` and its load on `topic` every HEARTBEAT_PERIOD, and FAST times as
    often in the first period (a node that just started is heard while discovery settles,
    so work reaches it at once), from a thread of their own: a node is heard whatever its
    executor is doing (beats from timers on the executor that ran a learner's BO steps
    came 10 s apart). Setting `wake` sends the next beat at once, though never sooner
    than EARLY_GAP after the last: a load that changed is told without waiting. The beats
    end with the node or its context. Returns their boot."""
    publish = trust.publisher(Heartbeat, topic, topics.HEARTBEAT_QOS)
    boot, sequence = secrets.randbits(64), itertools.count(1)
    ended, wake = threading.Event(), wake or threading.Event()
    for event in (ended, wake):
        node.context.on_shutdown(event.set)     # a method: rclpy calls what a plain function returns too

    def beat() -> None:
        started, last = time.monotonic(), 0
        with until_shutdown(node.context):
            while not ended.is_set():
                wake.clear()                        # before the load is read: a change after it wakes the next
                try:
                    last = load()
                except Exception as error:          # beat on with the last load: a silent node loses its work
                    node.get_logger().error(f"heartbeat load failed ({error!r}); sending {last}")
                try:
                    publish(Heartbeat(server=server, load=last, boot=boot, sequence=next(sequence)))
                except InvalidHandle:               # the node is destroyed
                    return
                sent = time.monotonic()
                early = sent - started < topics.HEARTBEAT_PERIOD
                wake.wait(topics.HEARTBEAT_PERIOD / FAST if early else topics.HEARTBEAT_PERIOD)
                ended.wait(EARLY_GAP - (time.monotonic() - sent))
    threading.Thread(target=beat, name="heartbeats", daemon=False).start()     # see Servers
    return boot


class Servers:
    """The servers heard on a heartbeat topic (signed, with a valid name), with the time
    each was last heard; `on_new` is called (on the reader's executor) when one is heard
    that was not alive, so work reaches it at once, or that started again: a new boot
    under the same name, which `restarted` names, since what it held died with its old
    process even if it was never silent for HEARTBEAT_TIMEOUT.

    The beats are read by a node and an executor of their own, in a thread: a reader
    whose executor serves many clients, or gets little CPU, takes its messages one per
    wait cycle, timers first, and fell behind 32 workers' beats (bench/scale.py), so it
    took live ones for gone."""

    def __init__(self, node: Node, trust: Trust, topic: str, on_new: Callable[[], None] = lambda: None):
        self.last_heard: dict[str, float] = {}
        self.counts: dict[str, tuple[int, int]] = {}      # server -> (boot, sequence) of its newest heartbeat
        self.loads: dict[str, int] = {}                   # server -> the load of its newest heartbeat
        self.boots: dict[str, set[int]] = {}              # server -> every boot heard of it
        self.rebooted: set[str] = set()                   # servers heard to start again, not yet told
        self.lock = threading.Lock()
        self.new = node.create_guard_condition(on_new)
        listener = Node(f"{node.get_name()}_{topic.rsplit('/', 1)[-1]}", context=node.context,   # .._workers
                        use_global_arguments=False, enable_rosout=False, start_parameter_services=False,
                        parameter_overrides=[Parameter("start_type_description_service", value=False)])
        trust.subscription(Heartbeat, topic, self._heard, topics.HEARTBEAT_QOS, node=listener)
        self.listener, self.executor = listener, SingleThreadedExecutor(context=node.context)
        self.executor.add_node(listener)
        # Not a daemon: it ends with the context, and the interpreter's exit waits for it. A
        # daemon thread woken in rclpy's C++ during the exit is killed there, which aborts
        # the process ("terminate called without an active exception", seen as exit -6).
        self.thread = threading.Thread(target=self._listen, args=(self.executor, node.context), name="heartbeats",
                                       daemon=False)
        self.thread.start()

    def close(self) -> None:
        """Stop listening: a node that ends while its context goes on (a hosted manager)
        leaves no listener behind."""
        self.executor.shutdown()
        self.thread.join()
        self.listener.destroy_node()

    @staticmethod
    def _listen(executor: SingleThreadedExecutor, context) -> None:
        with until_shutdown(context):           # the context ends: so does the listener
            executor.spin()

    def _heard(self, msg: Heartbeat) -> None:
        now = time.monotonic()
        server = server_name(msg.server)
        with self.lock:
            boot, sequence = self.counts.get(server, (None, 0))
            if (msg.boot == boot and msg.sequence <= sequence
                    or msg.boot != boot and msg.boot in self.boots.get(server, ())):
                raise ValueError(f"a heartbeat of {server} heard before (a replay)")
            self.counts[server] = (msg.boot, msg.sequence)
            self.loads[server] = msg.load
            self.boots.setdefault(server, set()).add(msg.boot)
            new = now - self.last_heard.get(server, -math.inf) >= topics.HEARTBEAT_TIMEOUT
            if boot is not None and msg.boot != boot:
                self.rebooted.add(server)
                new = True
            self.last_heard[server] = now
        if new:
            self.new.trigger()

    def alive(self) -> set[str]:
        now = time.monotonic()
        with self.lock:
            return {name for name, heard in self.last_heard.items() if now - heard < topics.HEARTBEAT_TIMEOUT}

    def boot(self, server: str) -> int:
        """The boot of the server's newest heartbeat."""
        with self.lock:
            return self.counts[server][0]

    def load(self, server: str) -> int:
        """The load of the server's newest heartbeat."""
        with self.lock:
            return self.loads[server]

    def boots_of(self, server: str) -> set[int]:
        """Every boot heard of the server."""
        with self.lock:
            return set(self.boots.get(server, ()))

    def restarted(self) -> set[str]:
        """The servers that started again since the last call, without falling silent."""
        with self.lock:
            told, self.rebooted = self.rebooted, set()
            return told
