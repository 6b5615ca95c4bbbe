"""vsr-recorder: records the system's traffic into a rosbag2 bag (metadata.yaml + MCAP).

It subscribes to every topic under /vsr as it appears (run, generations, results, with
every sample of every learned robot, generation figures, status, heartbeats), with the
reliability and durability its publishers offer, so latched messages published before
it started are recorded too. A result, generation or run is flushed to disk as it comes
(a killed run loses at most the job in flight); the rest every few seconds. With
`--until-done RUN_ID` it closes the bag and exits once that run's last generation is
recorded. The bag opens with `ros2 bag`, rosbags and MCAP readers, and `vsr-bag`,
`vsr-replay`, `vsr-analyze` and `vsr-launch --resume` read it.
"""
import argparse
import time
from pathlib import Path

from rclpy.node import Node
from rclpy.serialization import deserialize_message

from vsr_msgs.msg import GenerationStats, Run
from vsr_msgs_py import topics
from vsr_msgs_py.bag import BagWriter, adapted_qos, message_type, qos_dict
from vsr_msgs_py.spin import run

PREFIX = "/vsr/"
DISCOVERY_PERIOD = 0.5       # seconds between looks for new topics
FLUSH_PERIOD = 5.0           # seconds between flushes of the rest (heartbeats, status): little to lose
FLUSH_AT_ONCE = {topics.RUN, topics.GENERATION, topics.RESULTS, topics.GENERATION_STATS}


class Recorder(Node):
    def __init__(self, options):
        super().__init__(options.name)
        self.bag = BagWriter(options.out, append=options.append)
        self.until_done = options.until_done
        self.generations: dict[str, int] = {}       # run id -> its number of generations
        self.recorded: set[str] = set()
        self.dirty = False
        self.exit_code = 0
        self.create_timer(DISCOVERY_PERIOD, self.discover)
        self.create_timer(FLUSH_PERIOD, self.flush)
        self.get_logger().info(f"recording {PREFIX}* into {options.out}")

    def discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self.recorded or not name.startswith(PREFIX) or len(types) != 1:
                continue
            offered = [qos_dict(info.qos_profile) for info in self.get_publishers_info_by_topic(name)]
            if not offered:
                continue                            # no publisher yet: nothing to learn its QoS from
            self.bag.add_topic(name, types[0], offered)
            self.create_subscription(message_type(types[0]), name, lambda data, info, topic=name: self.on_message(topic, data, info),
                                     adapted_qos(offered), raw=True)
            self.recorded.add(name)

    def on_message(self, topic: str, data: bytes, info: dict) -> None:
        self.bag.write(topic, data, time.time_ns(), info["source_timestamp"])
        if topic in FLUSH_AT_ONCE:
            self.bag.flush()
        else:
            self.dirty = True
        if topic == topics.RUN:
            msg = deserialize_message(data, Run)
            self.generations[msg.run] = msg.gens
        elif topic == topics.GENERATION_STATS and self.until_done:
            msg = deserialize_message(data, GenerationStats)
            if msg.run == self.until_done and msg.generation + 1 == self.generations.get(msg.run):
                self.get_logger().info(f"run {msg.run} is recorded to its end")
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
    parser.add_argument("--until-done", metavar="RUN_ID", help="stop once this run's last generation is recorded")
    parser.add_argument("--name", default="recorder", help="node name (default recorder)")
    return run(parser, Recorder, argv)
