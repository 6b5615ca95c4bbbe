"""vsr-assigner: the node that says which simulation workers serve which consumer of
episodes (each learner, and each manager that verifies results), so that a consumer's
clients, and the replies that cross the network, do not grow with the cluster.

It hears the workers' heartbeats and the consumers' (their demand: the most episodes
held or waiting since their last beat), shares the workers out every ASSIGN_PERIOD and
when a node joins (vsr_sim.serving.assignment), and publishes to each consumer whose
workers changed its vsr_msgs/WorkerAssignment on the consumer's ~/workers (latched,
signed). A worker that falls silent for HEARTBEAT_TIMEOUT, or starts again (a new boot),
is taken from its consumer or given with its new boot, so the consumer sends the episode
it held again. It says nothing for its first WARM_UP, while it hears who is there: a
restarted assigner does not strip the consumers of the workers it has not heard yet.
Assigners beat their time up: of those alive the longest running assigns (the lower boot
if they started in the same second), the others say nothing; one that comes to assign
tells every consumer again. One that hears another under its own name in its first
HEARTBEAT_TIMEOUT exits with 2. vsr-launch and vsr-campaign start one.
"""
import argparse
import time

from rclpy.node import Node

from vsr_msgs.msg import WorkerAssignment
from vsr_msgs_py import topics
from vsr_msgs_py.heartbeats import Servers, send_heartbeats
from vsr_msgs_py.names import unique_name
from vsr_msgs_py.spin import run
from vsr_msgs_py.text import plural
from vsr_msgs_py.trust import Trust
from vsr_sim.serving.assignment import assign, served_by

ASSIGN_PERIOD = 0.25         # seconds between assignments
RETELL_PERIOD = 5.0          # seconds after which every consumer is told again, changed or not: one that
                             # took the word of an assigner that since stepped down hears the right one
WARM_UP = 1.5 * topics.HEARTBEAT_PERIOD   # seconds of listening before the first word


class Assigner(Node):
    def __init__(self, options):
        super().__init__(options.name or unique_name("assigner"))
        self.trust = Trust(self, options.key)
        self.current: dict[str, str] = {}                # worker -> consumer
        self.told: dict[str, tuple] = {}                 # consumer -> the (workers, boots) it was sent
        self.version = 0
        self.tellers: dict = {}                          # consumer -> its ~/workers publisher
        self.started = self.retold = time.monotonic()
        self.worker_beats = Servers(self, self.trust, topics.WORKERS, on_new=self.reassign)
        self.consumer_beats = Servers(self, self.trust, topics.CONSUMERS, on_new=self.reassign)
        self.assigner_beats = Servers(self, self.trust, topics.ASSIGNERS)
        self.fqn = self.get_fully_qualified_name()
        self.boot = send_heartbeats(self, self.trust, topics.ASSIGNERS, self.fqn, self.uptime)
        self.create_timer(ASSIGN_PERIOD, self.reassign)

    def destroy_node(self) -> None:
        for beats in (self.worker_beats, self.consumer_beats, self.assigner_beats):
            beats.close()
        super().destroy_node()

    def uptime(self) -> int:
        """Whole seconds since this assigner started (its heartbeats' load)."""
        return int(time.monotonic() - self.started)

    def in_charge(self) -> bool:
        """True once warmed up, unless a longer-running assigner (or one of a lower boot
        that started in the same second) is alive."""
        if time.monotonic() - self.started < WARM_UP:
            return False
        mine = (-self.uptime(), self.boot, self.fqn)
        others = self.assigner_beats.alive() - {self.fqn}
        return not any((-self.assigner_beats.load(other), self.assigner_beats.boot(other), other) < mine
                       for other in others)

    def reassign(self) -> None:
        if self.uptime() < topics.HEARTBEAT_TIMEOUT and self.assigner_beats.boots_of(self.fqn) - {self.boot}:
            self.get_logger().error(f"another assigner runs as {self.fqn}: start this one with another --name")
            self.exit_code = 2
            self.context.try_shutdown()
            return
        workers, consumers = self.worker_beats.alive(), self.consumer_beats.alive()
        for worker in sorted(set(self.current) - workers):
            self.get_logger().warning(f"worker {worker} fell silent; taken from {self.current[worker]}")
        for worker in sorted(self.worker_beats.restarted() & set(self.current)):
            self.get_logger().warning(f"worker {worker} started again; {self.current[worker]} is told")
        if not self.in_charge():                             # another's word counts, or not yet ours
            for consumer in list(self.tellers):
                self.destroy_publisher(self.tellers.pop(consumer))
            self.told, self.current = {}, {}                 # coming to assign, it tells everyone again
            return
        demand = {consumer: self.consumer_beats.load(consumer) for consumer in consumers}
        self.current = assign(sorted(workers), demand, self.current)
        retell = time.monotonic() - self.retold >= RETELL_PERIOD
        if retell:
            self.retold = time.monotonic()
        for consumer, mine in sorted(served_by(self.current, consumers).items()):
            told = (mine, [self.worker_beats.boot(w) for w in mine])
            if retell or self.told.get(consumer) != told:
                self.tell(consumer, *told)
        for consumer in set(self.tellers) - consumers:
            self.destroy_publisher(self.tellers.pop(consumer))
            self.told.pop(consumer, None)

    def tell(self, consumer: str, workers: list[str], boots: list[int]) -> None:
        if consumer not in self.tellers:
            self.tellers[consumer] = self.create_publisher(WorkerAssignment, topics.assignment_topic(consumer),
                                                           topics.ASSIGNMENT_QOS)
        self.version += 1
        self.tellers[consumer].publish(self.trust.sign(WorkerAssignment(
            assigner_boot=self.boot, version=self.version, workers=workers, boots=boots)))
        if self.told.get(consumer) != (workers, boots):
            self.get_logger().info(f"{consumer} has {plural(len(workers), 'worker')}")
        self.told[consumer] = (workers, boots)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="vsr-assigner", description="Assigner: says which simulation workers serve which learner or "
                                         "verifying manager (on each one's ~/workers). ROS arguments follow "
                                         "--ros-args.")
    parser.add_argument("--name", help="node name (default: assigner_ and a random suffix)")
    return run(parser, Assigner, argv)
