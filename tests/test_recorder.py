"""The recorder of a resumed run, started with its manager: it leaves the bag alone until
the manager, having read it, publishes the run's Run, and then records what came before too;
a hosted recorder is destroyed only between callbacks."""
import time
from argparse import Namespace

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import serialize_message
from ros_helpers import key, signed
from std_msgs.msg import String

from vsr_evolution.core.run import RunConfig
from vsr_evolution.deploy.hosted import Host
from vsr_evolution.nodes.recorder import Recorder
from vsr_msgs.msg import Heartbeat, Run, RunStatus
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


def test_a_hosted_recorder_removed_while_it_records_closes_its_bag_between_messages(tmp_path, ros_domain):
    """Host.remove destroys a node between two of the executor's callbacks: a recorder
    taken away while heartbeats pour in never writes into the bag it has closed (the
    hosted nodes failed with 'write to closed file' when it was destroyed from the
    runner's thread)."""
    rclpy.init(domain_id=ros_domain)
    try:
        host = Host(rclpy.get_default_context(), key())
        node = rclpy.create_node("beating")
        beats = node.create_publisher(Heartbeat, topics.LEARNERS, topics.HEARTBEAT_QOS)
        for attempt in range(5):
            recorder = Recorder(Namespace(out=tmp_path / f"bag{attempt}", append=False, run=RUN,
                                          name=f"hosted_recorder_{attempt}", key=key()), on_end=lambda: None)
            host.add(recorder)
            deadline = time.monotonic() + 30
            while not beats.get_subscription_count() and time.monotonic() < deadline:
                time.sleep(0.01)
            for sequence in range(400):
                beats.publish(signed(Heartbeat(server="/a/learn", boot=1, sequence=sequence + 1)))
            host.remove(recorder)
            assert host.error is None, host.error
            assert bag.check(tmp_path / f"bag{attempt}").message_count > 0
        host.close()
    finally:
        rclpy.try_shutdown()
