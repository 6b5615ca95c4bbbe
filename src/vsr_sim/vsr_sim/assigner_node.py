"""vsr-assigner: the node that says which simulation workers serve which consumer of
episodes (each learner, and each manager that verifies results), so that a consumer's
clients, and the replies that cross the network, do not grow with the cluster.

It hears the workers' heartbeats and the consumers' (their demand: episodes held or
waiting), shares the workers out every ASSIGN_PERIOD and when a node joins
(vsr_sim.assignment), and publishes to each consumer whose workers changed its
vsr_msgs/WorkerAssignment on the consumer's ~/workers (latched, signed). A worker that
falls silent for HEARTBEAT_TIMEOUT, or starts again (a new boot), is taken from its
consumer or given with its new boot, so the consumer sends the episode it held again.
Assigners beat too: of those alive the one of the lowest boot assigns, the others say
nothing (vsr-launch and vsr-campaign start one; a second one is harmless, and takes over
when the first falls silent).
"""
import argparse

from rclpy.node import Node

from vsr_msgs.msg import WorkerAssignment
from vsr_msgs_py import topics
from vsr_msgs_py.heartbeats import Servers, send_heartbeats
from vsr_msgs_py.names import unique_name
from vsr_msgs_py.spin import run
from vsr_msgs_py.text import plural
from vsr_msgs_py.trust import Trust
from vsr_sim.assignment import Demand, assign, workers_of

ASSIGN_PERIOD = 0.5          # seconds between assignments


class Assigner(Node):
    def __init__(self, options):
        super().__init__(options.name or unique_name("assigner"))
        self.trust = Trust(self, options.key)
        self.demand = Demand()
        self.current: dict[str, str] = {}                # worker -> consumer
        self.told: dict[str, tuple] = {}                 # consumer -> the (workers, boots) it was sent
        self.version = 0
        self.tellers: dict = {}                          # consumer -> its ~/workers publisher
        self.workers = Servers(self, self.trust, topics.WORKERS, on_new=self.share)
        self.consumers = Servers(self, self.trust, topics.CONSUMERS, on_new=self.share)
        self.assigners = Servers(self, self.trust, topics.ASSIGNERS)
        self.fqn = self.get_fully_qualified_name()
        self.boot = send_heartbeats(self, self.trust, topics.ASSIGNERS, self.fqn, lambda: len(self.current))
        self.create_timer(ASSIGN_PERIOD, self.share)

    def destroy_node(self) -> None:
        for servers in (self.workers, self.consumers, self.assigners):
            servers.close()
        super().destroy_node()

    def assigning(self) -> bool:
        """True unless an assigner of a lower boot is alive."""
        others = self.assigners.alive() - {self.fqn}
        return not any((self.assigners.boot(other), other) < (self.boot, self.fqn) for other in others)

    def share(self) -> None:
        workers, consumers = self.workers.alive(), self.consumers.alive()
        for worker in sorted(set(self.current) - workers):
            self.get_logger().warning(f"worker {worker} fell silent; taken from {self.current[worker]}")
        for worker in sorted(self.workers.restarted() & set(self.current)):
            self.get_logger().warning(f"worker {worker} started again; {self.current[worker]} is told")
        for consumer in consumers:
            self.demand.hear(consumer, self.consumers.load(consumer))
        if not self.assigning():                              # another's word counts: say nothing
            for consumer in list(self.tellers):
                self.destroy_publisher(self.tellers.pop(consumer))
            self.current, self.told = {}, {}
            return
        self.current = assign(sorted(workers), self.demand.of(consumers), self.current)
        for consumer, mine in sorted(workers_of(self.current, consumers).items()):
            told = (mine, [self.workers.boot(w) for w in mine])
            if self.told.get(consumer) != told:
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
        self.told[consumer] = (workers, boots)
        self.get_logger().info(f"{consumer} has {plural(len(workers), 'worker')}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="vsr-assigner", description="Assigner: says which simulation workers serve which learner or "
                                         "verifying manager (on each one's ~/workers). ROS arguments follow "
                                         "--ros-args.")
    parser.add_argument("--name", help="node name (default: assigner_ and a random suffix)")
    return run(parser, Assigner, argv)
