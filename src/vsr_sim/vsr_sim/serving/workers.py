"""The client of the simulation workers (worker_node): episodes are sent to the workers
the assigner (assigner_node) gives this node on its ~/workers, one at a time to each, so
faster workers get more. A worker gets episodes once it has answered a ping (a request
without parameters) over this node's new client: a worker that has not yet discovered
the client's reader drops its answer (rmw_fastrtps waits 100 ms for it), and a lost
episode would wait EPISODE_TIMEOUT, a lost ping PING_TIMEOUT. The node says its demand
(the most episodes it held or had waiting since its last heartbeat, so a job's pause
between episodes does not move its worker) on /vsr/heartbeats/consumers, at once when it
has halved or doubled, and hears no worker itself: its clients are those of its own
workers. A worker given to another finishes the episode it holds for this node first. An
episode held by a worker fallen silent or started again, or that it has not answered in
EPISODE_TIMEOUT (a reply can be lost), is sent again; the first answer counts. Requests
go signed with the deployment key; an answer not signed counts as none (the episode is
sent again).
"""
import os
import threading
import time
from collections import deque
from typing import NamedTuple

from rclpy.node import Node
from rclpy.task import Future

from vsr_msgs.msg import WorkerAssignment
from vsr_msgs.srv import EvaluateEpisode
from vsr_msgs_py import topics
from vsr_msgs_py.convert import ping_request
from vsr_msgs_py.heartbeats import send_heartbeats
from vsr_msgs_py.names import server_name
from vsr_msgs_py.trust import Trust

REFRESH_PERIOD = 0.25        # seconds between looks for workers that became ready
PING_TIMEOUT = 1.0           # seconds after which a ping not answered is sent again
# Seconds a worker may hold an episode unanswered (one takes 0.1-1 s here); the test sets it short.
EPISODE_TIMEOUT = float(os.environ.get("VSR_TEST_EPISODE_TIMEOUT", "60"))
# Seconds a worker given to another may go on with an episode for this node before it is
# sent again (a worker that fell silent is taken too, after HEARTBEAT_TIMEOUT).
FINISH_TIMEOUT = 5.0
NO_WORKERS_WARNING = 30.0    # seconds episodes may wait with no worker assigned before it is said, and between


class Sent(NamedTuple):
    """The episode a worker holds: (signed request, the caller's future), when it went, its call."""
    item: tuple
    when: float
    call: Future


class Workers:
    """The simulation workers the assigner gives this node, each with at most one episode
    from us."""

    def __init__(self, node: Node, trust: Trust, group):
        self.node, self.trust, self.group = node, trust, group
        self.assigned: dict[str, int] = {}       # service name -> boot, as the assigner said last
        self.last_version = (None, 0)            # (assigner_boot, version) of the assigner's last word
        self.waited_since = time.monotonic()     # for the warning that no assignment has come
        self.started_again: set[str] = set()     # workers given with a new boot, not yet dropped
        self.clients: dict = {}            # service name -> client
        self.answered: set[str] = set()    # those that answered a ping
        self.pinged: dict = {}             # service name -> (call, when, request) of its unanswered ping
        self.holding: dict = {}            # service name -> the Sent episode it holds, or None
        self.leaving: dict = {}            # service name -> when it was given to another, while it
                                           # finishes the episode it holds for this node
        self.queue: deque = deque()
        self.turn = 0
        self.told = self.peak = 0          # the demand last told, the highest since
        self.wake = threading.Event()      # tells the demand at once
        node.create_timer(REFRESH_PERIOD, self.refresh, callback_group=group)
        name = node.get_fully_qualified_name()
        trust.subscription(WorkerAssignment, topics.assignment_topic(name), self.on_assignment,
                           topics.ASSIGNMENT_QOS, callback_group=group)
        send_heartbeats(node, trust, topics.CONSUMERS, name, self.demand, self.wake)

    def evaluate(self, request) -> Future:
        """A future of the episode's (q, unstable)."""
        future = Future()
        self.queue.append((self.trust.sign(request), future))
        self.dispatch()
        self.note_demand()
        return future

    def wanted(self) -> int:
        """The episodes held or waiting (from a copy: the heartbeat thread reads it while
        the executor may change the table)."""
        return len(self.queue) + sum(held is not None for held in self.holding.copy().values())

    def demand(self) -> int:
        """The demand to tell, read by the heartbeat thread: the most episodes held or
        waiting since it last read."""
        now = self.wanted()
        self.told, self.peak = max(self.peak, now), now
        return self.told

    def note_demand(self) -> None:
        """Wake the heartbeat if the demand has doubled or halved since it was told."""
        now = self.wanted()
        self.peak = max(self.peak, now)
        if now > 0 and now >= 2 * self.told:
            self.wake.set()
        elif self.told > 0 and now <= self.told // 2:
            self.peak = now                  # the fall is told, not the peak before it
            self.wake.set()

    def on_assignment(self, msg: WorkerAssignment) -> None:
        """The assigner's word: the newest of an assigner replaces what it said before (the
        same one again, delivered twice after a link came back, changes nothing)."""
        if msg.assigner_boot == self.last_version[0] and msg.version == self.last_version[1]:
            return
        if msg.assigner_boot == self.last_version[0] and msg.version < self.last_version[1]:
            raise ValueError(f"an assignment of version {msg.version}, older than the one taken")
        if len(msg.workers) != len(msg.boots):
            raise ValueError(f"{len(msg.workers)} workers with {len(msg.boots)} boots")
        assigned = {server_name(name): boot for name, boot in zip(msg.workers, msg.boots)}
        self.started_again |= {name for name, boot in assigned.items() if self.assigned.get(name, boot) != boot}
        self.last_version, self.assigned = (msg.assigner_boot, msg.version), assigned
        self.refresh()

    def refresh(self) -> None:
        names, restarted, self.started_again = set(self.assigned), self.started_again, set()
        if self.queue and not names and time.monotonic() - self.waited_since >= NO_WORKERS_WARNING:
            self.waited_since = time.monotonic()
            self.node.get_logger().warning(f"{len(self.queue)} episodes wait and no worker is assigned to this node: "
                                           f"is a vsr-assigner running on this domain, with this key?")
        now = time.monotonic()
        for name in set(self.leaving) & (names - restarted):     # given back while it finished
            del self.leaving[name]
        for name in set(self.clients) - (names - restarted):    # not ours, or new: its episode goes to another
            held = self.holding[name]
            if name not in names and held is not None and not held.item[1].done() \
                    and now - self.leaving.setdefault(name, now) < FINISH_TIMEOUT:
                continue                                         # it finishes the episode first
            self.holding.pop(name)
            self.leaving.pop(name, None)
            if held is not None and not held.item[1].done():
                self.queue.appendleft(held.item)
            self.node.destroy_client(self.clients.pop(name))
            self.answered.discard(name)
            self.pinged.pop(name, None)
            goes = "; its episode goes to another" if held is not None and not held.item[1].done() else ""
            self.node.get_logger().info(f"worker {name} {'started again' if name in names else 'left'}{goes}")
        for name, held in self.holding.items():
            if held is not None and now - held.when >= EPISODE_TIMEOUT:
                self.holding[name] = None
                self.clients[name].remove_pending_request(held.call)     # a late answer is dropped
                if not held.item[1].done():
                    self.queue.appendleft(held.item)
                self.node.get_logger().warning(f"worker {name} did not answer an episode in {EPISODE_TIMEOUT:g} s; "
                                               f"it is sent again")
        for name in names - set(self.clients):
            self.clients[name] = self.node.create_client(EvaluateEpisode, name, qos_profile=topics.SERVICE_QOS,
                                                         callback_group=self.group)
            self.holding[name] = None
            self.node.get_logger().info(f"worker {name} joined")
        for name, client in self.clients.items():
            call, when, _ = self.pinged.get(name, (None, -PING_TIMEOUT, None))
            if name in self.answered or now - when < PING_TIMEOUT:
                continue
            if call is not None:
                client.remove_pending_request(call)
            if client.service_is_ready():                                    # a graph query: costly
                ping = self.trust.sign(ping_request())
                call = client.call_async(ping)
                self.pinged[name] = (call, now, ping)
                call.add_done_callback(lambda call, n=name: self.on_ping(n, call))
        self.dispatch()

    def on_ping(self, name: str, call) -> None:
        """Any answer to the ping, signed, shows that the worker's answers reach us."""
        sent, _, ping = self.pinged.get(name, (None, 0, None))
        if sent is not call:
            return
        del self.pinged[name]
        response = call.result()
        if response is not None and self.trust.signed(response, f"an answer of worker {name}", ping):
            self.answered.add(name)
            self.dispatch()

    def dispatch(self) -> None:
        """Round robin over the free workers from the one after the last served, so that
        each worker gets episodes in turn."""
        names = [name for name in self.clients if name in self.answered and name not in self.leaving]
        start = self.turn
        for k in range(len(names)):
            if not self.queue:
                return
            name = names[(start + k) % len(names)]
            if self.holding[name] is None:
                item = self.queue.popleft()
                self.turn = start + k + 1
                call = self.clients[name].call_async(item[0])
                self.holding[name] = Sent(item, time.monotonic(), call)
                call.add_done_callback(lambda call, n=name, i=item: self.done(n, i, call))

    def done(self, name: str, item, call) -> None:
        held = self.holding.get(name)
        if held is not None and held.item is item:
            self.holding[name] = None
        request, future = item
        response = call.result()
        if response is not None and not self.trust.signed(response, f"an answer of worker {name}", request):
            response = None
        if not future.done():
            if response is None:
                self.queue.appendleft(item)
            elif not response.success:
                future.set_exception(ValueError(f"worker {name} rejected an episode: {response.message}"))
            else:
                future.set_result((response.q, response.unstable))
        self.dispatch()
        self.note_demand()
