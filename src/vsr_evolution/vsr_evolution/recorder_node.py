"""vsr-recorder: records the system's traffic into a rosbag2 bag (metadata.yaml + MCAP).

It subscribes to every topic under /vsr as it appears (run, generations, results, with
every sample of every learned robot, generation figures, status, heartbeats), with the
reliability and durability its publishers offer, so latched messages published before
it started are recorded too. A result, generation or run is flushed to disk as it comes
(a killed run loses at most the job in flight); the rest every few seconds. With
`--run RUN_ID` it records that run only (other runs on the domain are skipped; the
heartbeats of the shared nodes are kept) and closes the bag once the run's end is
recorded. The bag opens with `ros2 bag`, rosbags and MCAP readers, and `vsr-bag`,
`vsr-replay`, `vsr-analyze` and `vsr-launch --resume` read it.
"""
import argparse
import time
from pathlib import Path

from rclpy.node import Node
from rclpy.serialization import deserialize_message

from vsr_msgs.msg import Run
from vsr_msgs_py import topics
from vsr_msgs_py.bag import BagWriter, adapted_qos, message_type, qos_dict
from vsr_msgs_py.convert import leading_fields
from vsr_msgs_py.spin import run

PREFIX = "/vsr/"
DISCOVERY_PERIOD = 0.5       # seconds between looks for new topics
FLUSH_PERIOD = 5.0           # seconds between flushes of the rest (heartbeats, status): little to lose
FLUSH_AT_ONCE = {topics.RUN, topics.GENERATION, topics.RESULTS, topics.GENERATION_STATS}
SHARED = {topics.LEARNERS, topics.WORKERS}       # topics of nodes that serve any run
# The uint32 fields after `run` that tell a run's end: a result's generation and robot, a
# status's generation, generations, jobs done and total, the figures' generation.
FOLLOWED = {topics.RUN: 0, topics.RESULTS: 2, topics.STATUS: 4, topics.GENERATION_STATS: 1}


class Recorder(Node):
    def __init__(self, options):
        super().__init__(options.name)
        self.only = options.run
        self.bag = BagWriter(options.out, append=options.append,
                             custom_data={"run": options.run} if options.run else None)
        self.config = None                          # the recorded run's Run message, once heard
        self.robots: dict[int, set] = {}            # generation -> robots whose results are recorded
        self.figures: set[int] = set()              # generations whose figures are recorded
        self.finished = False                       # its status of all jobs done recorded
        self.seen: set[str] = set()                 # topics subscribed to, or refused
        self.dirty = False
        self.create_timer(DISCOVERY_PERIOD, self.discover)
        self.create_timer(FLUSH_PERIOD, self.flush)
        self.get_logger().info(f"recording {PREFIX}* into {options.out}"
                               + (f" (run {options.run})" if options.run else ""))

    def discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self.seen or not name.startswith(PREFIX) or len(types) != 1:
                continue
            offered = [qos_dict(info.qos_profile) for info in self.get_publishers_info_by_topic(name)]
            if not offered:
                continue                            # no publisher yet: nothing to learn its QoS from
            self.seen.add(name)
            try:
                kind = message_type(types[0])
                self.bag.add_topic(name, types[0], offered)
            except ValueError as error:             # not installed here, not a .msg type, another type than in the bag
                self.get_logger().warning(f"not recording {name}: {error}")
                continue
            self.create_subscription(kind, name, lambda data, info, topic=name: self.on_message(topic, data, info),
                                     adapted_qos(offered), raw=True)

    def on_message(self, topic: str, data: bytes, info: dict) -> None:
        fields = None if not self.only or topic in SHARED else leading_fields(data, FOLLOWED.get(topic, 0))
        if fields and fields[0] != self.only:
            return
        self.bag.write(topic, data, time.time_ns(), info["source_timestamp"])
        if topic in FLUSH_AT_ONCE:
            self.bag.flush()
        self.dirty = topic not in FLUSH_AT_ONCE
        if fields and topic in FOLLOWED:
            self.follow(topic, data, fields[1:])

    def follow(self, topic: str, data: bytes, numbers: tuple) -> None:
        """Close once the run's end is recorded: its last generation's figures, every robot
        of it and the status of all jobs done (each topic comes in its own order)."""
        if topic == topics.RUN:
            self.config = deserialize_message(data, Run)
        elif topic == topics.RESULTS:
            generation, robot = numbers
            self.robots.setdefault(generation, set()).add(robot)
        elif topic == topics.STATUS:
            *_, done, total = numbers
            self.finished |= done == total
        else:
            self.figures.add(numbers[0])
        last = self.config.gens - 1 if self.config else None
        if self.finished and last in self.figures and len(self.robots.get(last, ())) == self.config.pop:
            self.get_logger().info(f"run {self.only} is recorded to its end")
            self.context.try_shutdown()

    def flush(self) -> None:
        if self.dirty:
            self.bag.flush()
            self.dirty = False

    def destroy_node(self) -> None:
        self.bag.close()
        size = sum(f.stat().st_size for f in self.bag.directory.iterdir())
        # printed: the context (and with it /rosout) may be shut down by now
        print(f"[{self.get_name()}]: closed the bag: {self.bag.message_count} messages, {size / 1e6:.1f} MB, "
              f"{time.process_time():.2f} s of CPU", flush=True)
        super().destroy_node()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="vsr-recorder", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True, help="the bag folder (new, unless --append)")
    parser.add_argument("--append", action="store_true",
                        help="add a file to an existing bag (a resumed run goes on in its bag)")
    parser.add_argument("--run", metavar="RUN_ID", help="record this run only, and stop once its end is recorded")
    parser.add_argument("--name", default="recorder", help="node name (default recorder)")
    return run(parser, Recorder, argv)
