"""The assigner node in its own process, with real workers and a consumer in the test:
a worker is given to the consumer; one started again under its name comes with its new
boot; a killed one is taken away within HEARTBEAT_TIMEOUT, not before; one whose
executor is blocked stays; of two assigners the one running longer assigns; one started
under the name of another exits with 2."""
import signal
import time

import pytest
import rclpy
from ros_helpers import executable, key, output, start, stop

from vsr_msgs.msg import Heartbeat, WorkerAssignment
from vsr_msgs_py import topics
from vsr_msgs_py.heartbeats import send_heartbeats
from vsr_msgs_py.trust import Trust
from vsr_sim.serving.assigner_node import RETELL_PERIOD

REAL = "/assigned_worker/evaluate_episode"
BLOCKED = "/blocked_worker/evaluate_episode"


class Consumer:
    """A node of the test that says it wants episodes and keeps what the assigners tell it."""

    def __init__(self, context, executor):
        self.node = rclpy.create_node("assigned_consumer", context=context)
        executor.add_node(self.node)
        self.executor, self.told = executor, []
        trust = Trust(self.node, key())
        trust.subscription(WorkerAssignment, topics.assignment_topic("/assigned_consumer"), self.told.append,
                           topics.ASSIGNMENT_QOS)
        send_heartbeats(self.node, trust, topics.CONSUMERS, "/assigned_consumer", lambda: 4)

    def workers(self) -> dict:
        return dict(zip(self.told[-1].workers, self.told[-1].boots)) if self.told else {}

    def wait(self, until, timeout: float) -> float:
        """Seconds until `until(workers)` holds (the test fails after `timeout`)."""
        started = time.monotonic()
        while not until(self.workers()):
            self.executor.spin_once(timeout_sec=0.1)
            assert time.monotonic() - started < timeout, f"told {self.workers()} after {timeout} s"
        return time.monotonic() - started


@pytest.mark.slow
def test_the_assigner_follows_the_workers(ros_context, executor):
    assigner = start([executable("vsr-assigner"), "--name", "first_assigner"])
    worker = start([executable("vsr-worker"), "--name", "assigned_worker"])
    # A worker whose executor never runs: only its heartbeat thread works.
    blocked = rclpy.create_node("blocked_worker", context=ros_context)
    send_heartbeats(blocked, Trust(blocked, key()), topics.WORKERS, BLOCKED, lambda: 1)
    consumer = Consumer(ros_context, executor)
    second = None
    try:
        consumer.wait(lambda workers: REAL in workers and BLOCKED in workers, 60)
        boot = consumer.workers()[REAL]
        worker.send_signal(signal.SIGKILL)                       # and started again at once, under its name
        worker.wait()
        worker = start([executable("vsr-worker"), "--name", "assigned_worker"])
        consumer.wait(lambda workers: workers.get(REAL, boot) != boot, 30)
        worker.send_signal(signal.SIGKILL)
        worker.wait()
        taken = consumer.wait(lambda workers: REAL not in workers, topics.HEARTBEAT_TIMEOUT + 10)
        assert taken > topics.HEARTBEAT_TIMEOUT - 2                # not before its silence is long enough
        assert BLOCKED in consumer.workers()                     # its executor has not run since it began
        # A second assigner on the domain: the first, running longer, goes on assigning; a
        # word of the second before it heard the first is told over within RETELL_PERIOD.
        assigners, uptimes = {}, {}

        def heard(beat):
            assigners[beat.server], uptimes[beat.server] = beat.boot, beat.load
        consumer.node.create_subscription(Heartbeat, topics.ASSIGNERS, heard, topics.HEARTBEAT_QOS)
        second = start([executable("vsr-assigner"), "--name", "second_assigner"])
        deadline = time.monotonic() + 60
        while len(assigners) < 2:
            executor.spin_once(timeout_sec=0.1)
            assert time.monotonic() < deadline, assigners
        deadline = time.monotonic() + RETELL_PERIOD + 3 * topics.HEARTBEAT_PERIOD
        while time.monotonic() < deadline:                       # they have heard each other too
            executor.spin_once(timeout_sec=0.1)
        spoken = len(consumer.told)
        worker = start([executable("vsr-worker"), "--name", "assigned_worker"])
        consumer.wait(lambda workers: REAL in workers, 30)
        deadline = time.monotonic() + 3
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert {msg.assigner_boot for msg in consumer.told[spoken:]} == {assigners["/first_assigner"]}
        assert consumer.told[-1].assigner_boot == assigners["/first_assigner"] and REAL in consumer.workers()
        while uptimes["/second_assigner"] < topics.HEARTBEAT_TIMEOUT:      # past the time it would exit itself
            executor.spin_once(timeout_sec=0.1)
        twin = start([executable("vsr-assigner"), "--name", "second_assigner"])
        assert twin.wait(timeout=60) == 2, output(twin)
        assert "another assigner runs as /second_assigner: start this one with another --name" in output(twin)
        assert second.poll() is None
    finally:
        for process in (assigner, worker, second):
            if process is not None and process.poll() is None:
                stop(process)
    log = output(assigner)
    assert f"worker {REAL} started again" in log and f"worker {REAL} fell silent" in log, log
