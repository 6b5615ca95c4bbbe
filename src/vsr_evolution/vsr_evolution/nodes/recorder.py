"""vsr-recorder: records the system's traffic into a rosbag2 bag (metadata.yaml + MCAP).

It subscribes to the system's topics (topics.RECORDED: run, generations, results, with
every sample of every learned robot, generation figures, status, heartbeats) with the
types and QoS the system's publishers use, whatever others offer on those names, so
latched messages published before it started are recorded too. A result, generation or
run is flushed to disk as it comes (a killed run loses at most the job in flight); the
rest every few seconds. With
`--run RUN_ID` it records that run only (other runs on the domain are skipped; the
heartbeats of the shared nodes are kept) and closes the bag once the run's end is
recorded; with `--append` too, it opens the bag only once it hears that run's Run,
which its manager publishes after reading the bag, holding what comes before: started
with the manager, it misses nothing of a short resumed run, and the manager never finds
the bag being appended to. It records only what is signed with the deployment key and
fits the run's settings (the first Run of a run id; a generation of its size and bodies,
once; a result of its lengths), so a bag holds nothing an outsider sent and reads whole. The
bag opens with `ros2 bag`, rosbags and MCAP readers, and `vsr-bag`, `vsr-replay`,
`vsr-analyze` and `vsr-launch --resume` read it.
"""
import argparse
import time
from pathlib import Path
from typing import Callable

from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message

from vsr_learner.shape import RunShape
from vsr_msgs.msg import Run
from vsr_msgs_py import topics
from vsr_msgs_py.bag import BagWriter, qos_dict
from vsr_msgs_py.cdr import leading_fields
from vsr_msgs_py.convert import body_from_msg, result_fields, unstable_of
from vsr_msgs_py.interfaces import message_type
from vsr_msgs_py.logfile import FileLogger
from vsr_msgs_py.spin import run
from vsr_msgs_py.trust import Trust
from vsr_sim.body import validate

SILENCE = 30.0               # seconds after which a recorder that has heard nothing of its run says so
KEPT = 1000                  # messages of a topic that may wait for the recorder (a generation's results)
FLUSH_PERIOD = 5.0           # seconds between flushes of the rest (heartbeats, status): little to lose
FLUSH_AT_ONCE = {topics.RUN, topics.RUN_EXTRAS, topics.RUN_RULES, topics.GENERATION, topics.RESULTS, topics.UNSTABLE,
                 topics.GENERATION_STATS}
SHARED = {topics.LEARNERS, topics.WORKERS}       # topics of nodes that serve any run
# The uint32 fields after `run` that tell a run's end: a result's (and its unstable
# episodes') generation and robot, a status's generation, generations, jobs done and total,
# the figures' generation.
FOLLOWED = {topics.RUN: 0, topics.RUN_EXTRAS: 0, topics.RUN_RULES: 0, topics.RESULTS: 2, topics.UNSTABLE: 2,
            topics.STATUS: 4, topics.GENERATION_STATS: 1}
SETTINGS = {topics.RUN_EXTRAS: "extra settings", topics.RUN_RULES: "rules"}    # besides Run: fixed for a run


class Recorder(Node):
    """The recorder of the traffic, or of one run. As a process (vsr-recorder) it shuts its
    context down once its run is recorded to its end; hosted in a process of many runs
    (vsr-campaign) its log lines go to `log_file` too and `on_end` is called instead."""

    def __init__(self, options, log_file=None, on_end: Callable[[], None] | None = None):
        self.file_logger = None
        super().__init__(options.name)
        self.file_logger = FileLogger(super().get_logger(), log_file) if log_file else None
        self.on_end = on_end or self.context.try_shutdown
        self.only = options.run
        self.trust = Trust(self, options.key)
        self.kinds: dict[str, type] = {}            # topic -> its message class
        self.settings: dict[str, tuple] = {}        # run id -> (its first Run, its RunShape)
        self.generations: dict[tuple, list] = {}    # (run id, generation) -> its bodies, as first recorded
        self.out, self.append = options.out, options.append
        self.bag = None if options.append and options.run else self.opened()
        self.held: list = []                        # (topic, data, info, fields) that came before the bag opened
        self.config = None                          # the recorded run's Run message, once heard
        self.extras: dict[tuple, object] = {}       # (topic of SETTINGS, run id) -> its first message
        self.has_settings: set[str] = set()         # the topics of SETTINGS recorded for the recorded run
        self.robots: dict[int, set] = {}            # generation -> robots whose results are recorded
        self.flagged: dict[int, set] = {}           # generation -> robots whose unstable episodes are recorded
        self.figures: set[int] = set()              # generations whose figures are recorded
        self.finished = False                       # its status of all jobs done recorded
        self.ended = False                          # the run is recorded to its end: nothing more goes in
        self.dirty = False
        self.added: set[str] = set()                # topics added to the bag
        for name, (type_name, qos) in topics.RECORDED.items():
            self.kinds[name] = message_type(type_name)
            kept = QoSProfile(depth=KEPT, reliability=qos.reliability, durability=qos.durability)
            self.create_subscription(self.kinds[name], name,
                                     lambda data, info, topic=name: self.on_message(topic, data, info), kept, raw=True)
        self.create_timer(FLUSH_PERIOD, self.flush)
        self.silence = self.create_timer(SILENCE, self.nothing_yet) if options.run else None
        self.get_logger().info(f"recording {', '.join(topics.RECORDED)} into {options.out}"
                               + (f" (run {options.run})" if options.run else ""))

    def on_message(self, topic: str, data: bytes, info: dict) -> None:
        if self.ended:
            return
        try:
            fields = None if not self.only or topic in SHARED else leading_fields(data, FOLLOWED.get(topic, 0))
            if fields and fields[0] != self.only:
                return      # another run's (a campaign's recorders hear every run in flight): not even decoded
            msg = deserialize_message(data, self.kinds[topic])
            signed = self.trust.key.verify(msg)
        except Exception as error:                  # bytes that are no such message
            self.trust.reject(f"not recorded: a message on {topic} that does not decode ({error})")
            return
        if not signed:
            self.trust.reject(f"not recorded: a message on {topic} not signed with the key")
            return
        try:
            self.check(topic, msg)
        except ValueError as error:
            self.trust.reject(f"not recorded: a message on {topic}: {error}")
            return
        if self.bag is None:
            self.held.append((topic, data, info, fields))
            if topic != topics.RUN:
                return
            self.bag = self.opened()             # the manager has read the bag: the run goes on in it
            for held in self.held:
                self.write(*held)
            self.held = []
        else:
            self.write(topic, data, info, fields)

    def opened(self) -> BagWriter:
        return BagWriter(self.out, append=self.append, custom_data={"run": self.only} if self.only else None)

    def write(self, topic: str, data: bytes, info: dict, fields) -> None:
        if topic not in self.added:                 # in the bag from its first message, with the QoS it came by
            type_name, qos = topics.RECORDED[topic]
            self.bag.add_topic(topic, type_name, [qos_dict(qos)])
            self.added.add(topic)
        self.bag.write(topic, data, time.time_ns(), info["source_timestamp"])
        if topic in FLUSH_AT_ONCE:
            self.bag.flush()
        self.dirty = topic not in FLUSH_AT_ONCE
        if fields and topic in FOLLOWED:
            self.follow(topic, data, fields[1:])

    def check(self, topic: str, msg) -> None:
        """ValueError if a run's message contradicts its settings or what is recorded of it."""
        if topic == topics.RUN:
            known = self.settings.get(msg.run)
            if known and known[0] != msg:
                raise ValueError(f"run {msg.run!r} has other settings already: a run's settings do not change")
            self.settings[msg.run] = known or (msg, RunShape.of(msg))
            return
        if topic in SETTINGS:
            if self.extras.setdefault((topic, msg.run), msg) != msg:
                raise ValueError(f"run {msg.run!r} has other {SETTINGS[topic]} already: a run's settings do not change")
            return
        shape = self.settings.get(getattr(msg, "run", None), (None, None))[1]
        if shape is None:
            return                                  # settings not heard yet: nothing to check against
        if topic == topics.GENERATION:
            shape.check_generation(msg.generation, len(msg.bodies))
            for body in msg.bodies:
                validate(body_from_msg(body))
            known = self.generations.setdefault((msg.run, msg.generation), list(msg.bodies))
            if known != list(msg.bodies):
                raise ValueError(f"generation {msg.generation} has other bodies already")
        elif topic == topics.RESULTS:
            shape.check_result(msg.generation, msg.robot)
            result_fields(msg, shape.evals, shape.dimension)
        elif topic == topics.UNSTABLE:
            shape.check_result(msg.generation, msg.robot)
            unstable_of(msg, shape.evals)

    def follow(self, topic: str, data: bytes, numbers: tuple) -> None:
        """Close once the run's end is recorded: its last generation's figures, every robot
        of it and its unstable episodes, the status of all jobs done and its other settings
        (each topic comes in its own order)."""
        if topic == topics.RUN:
            self.config = deserialize_message(data, Run)
        elif topic in SETTINGS:
            self.has_settings.add(topic)
        elif topic in (topics.RESULTS, topics.UNSTABLE):
            generation, robot = numbers
            (self.robots if topic == topics.RESULTS else self.flagged).setdefault(generation, set()).add(robot)
        elif topic == topics.STATUS:
            *_, done, total = numbers
            self.finished |= done == total
        else:
            self.figures.add(numbers[0])
        last = self.config.gens - 1 if self.config else None
        if self.finished and self.has_settings == SETTINGS.keys() and last in self.figures \
                and len(self.robots.get(last, ())) == len(self.flagged.get(last, ())) == self.config.pop:
            self.ended = True
            self.get_logger().info(f"run {self.only} is recorded to its end")
            self.on_end()

    def nothing_yet(self) -> None:
        self.destroy_timer(self.silence)
        if self.config is None:
            self.get_logger().error(
                f"nothing of run {self.only} recorded in {SILENCE:.0f} s: its manager is not heard. Is it on this "
                f"ROS_DOMAIN_ID, with the same key, and (without multicast) the same ROS_DISCOVERY_SERVER?")

    def flush(self) -> None:
        if self.dirty and self.bag is not None:
            self.bag.flush()
            self.dirty = False

    def get_logger(self):
        return self.file_logger or super().get_logger()

    def destroy_node(self) -> None:
        if self.bag is None:
            said = f"did not open the bag: run {self.only} was not heard ({len(self.held)} messages dropped)"
        else:
            self.bag.close()
            size = sum(f.stat().st_size for f in self.bag.directory.iterdir())
            said = f"closed the bag: {self.bag.message_count} messages, {size / 1e6:.1f} MB"
        if self.file_logger:              # hosted: the process's CPU is not the recorder's
            self.file_logger.info(said)
        else:                             # printed: the context (and with it /rosout) may be shut down by now
            print(f"[{self.get_name()}]: {said}, {time.process_time():.2f} s of CPU", flush=True)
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
