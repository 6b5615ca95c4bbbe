"""The recorder of a resumed run, started with its manager: it leaves the bag alone until
the manager, having read it, publishes the run's Run, and then records what came before too."""
import time
from argparse import Namespace

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import serialize_message
from ros_helpers import key, signed
from std_msgs.msg import String

from vsr_evolution.core.run import RunConfig
from vsr_evolution.nodes.recorder import Recorder
from vsr_msgs.msg import Run, RunStatus
from vsr_msgs_py import bag, topics
from vsr_msgs_py.convert import run_to_msg

RUN = "resumed-run"


def spin_until(executor, condition, seconds: float = 30) -> bool:
    deadline = time.monotonic() + seconds
    while not condition() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    return condition()


def test_an_appending_recorder_opens_the_bag_once_its_run_is_heard(tmp_path, ros_domain):
    rclpy.init(domain_id=ros_domain)            # the recorder's context: the process's, as when hosted
    try:
        appended(tmp_path / "bag", SingleThreadedExecutor())
    finally:
        rclpy.try_shutdown()


def appended(folder, executor) -> None:
    with bag.BagWriter(folder, custom_data={"run": RUN}) as writer:       # the killed session's bag
        writer.add_topic("/chatter", "std_msgs/msg/String")
        writer.write("/chatter", serialize_message(String(data="x")), 7)
    recorder = Recorder(Namespace(out=folder, append=True, run=RUN, name="resumed_recorder", key=key()),
                        on_end=lambda: None)
    executor.add_node(recorder)
    node = rclpy.create_node("resumed_manager")
    executor.add_node(node)
    status = node.create_publisher(RunStatus, topics.STATUS, topics.STATUS_QOS)
    runs = node.create_publisher(Run, topics.RUN, topics.RUN_QOS)
    assert spin_until(executor, lambda: status.get_subscription_count() and runs.get_subscription_count())
    status.publish(signed(RunStatus(run=RUN, generation=1, generations=3, jobs_done=4, jobs_total=9)))
    assert spin_until(executor, lambda: recorder.held)
    assert sorted(path.name for path in folder.iterdir()) == ["bag_0.mcap", "metadata.yaml"]   # not touched
    runs.publish(signed(run_to_msg(RUN, RunConfig(pop=3, gens=3))))
    assert spin_until(executor, lambda: recorder.bag is not None and not recorder.held)
    executor.remove_node(recorder)
    recorder.destroy_node()
    recorded = [topic for topic, *_ in bag.messages(folder)]
    assert recorded == ["/chatter", topics.STATUS, topics.RUN] or \
        recorded == ["/chatter", topics.RUN, topics.STATUS]
    assert (folder / "bag_1.mcap").exists()
