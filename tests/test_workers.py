"""The client of the workers (vsr_sim.serving.workers) in the test process, with a worker of the
test that answers when told: it follows what the assigner says (the newest word; one
delivered twice changes nothing; an older one is refused); a worker given to another
finishes the episode it holds, gets no other, and after FINISH_TIMEOUT its episode is
sent again; the demand it tells is the most since its last beat, told at once when it
halves or doubles."""
import threading
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from ros_helpers import key

from vsr_msgs.msg import WorkerAssignment
from vsr_msgs.srv import EvaluateEpisode
from vsr_msgs_py import topics
from vsr_msgs_py.convert import is_ping
from vsr_msgs_py.trust import Trust
from vsr_sim.serving import workers as vworkers

WORKER = "/held_worker/evaluate_episode"


class HeldWorker:
    """A worker node in a thread of its own that answers pings at once and each episode
    (q = its number) only once released."""

    def __init__(self, context):
        self.node = rclpy.create_node("held_worker", context=context)
        self.trust = Trust(self.node, key())
        self.asked, self.released = [], threading.Semaphore(0)
        self.node.create_service(EvaluateEpisode, "~/evaluate_episode", self.on_evaluate,
                                 qos_profile=topics.SERVICE_QOS)
        self.spinner = SingleThreadedExecutor(context=context)
        self.spinner.add_node(self.node)
        threading.Thread(target=self.spinner.spin, daemon=True).start()

    def on_evaluate(self, request, response):
        if is_ping(request):
            response.success = True
            return self.trust.sign(response, request)
        self.asked.append(request)
        if not self.released.acquire(timeout=60):
            return response
        response.q, response.success = float(len(self.asked)), True
        return self.trust.sign(response, request)


def told(version, names, boot=1):
    return WorkerAssignment(assigner_boot=boot, version=version, workers=names, boots=[7] * len(names))


def spin_until(executor, condition, timeout=30.0):
    deadline = time.monotonic() + timeout
    while not condition():
        executor.spin_once(timeout_sec=0.05)
        assert time.monotonic() < deadline, "not within the time"


@pytest.mark.filterwarnings("ignore:failed to send response")     # the answer to the let-go client
def test_workers_follow_the_assigner_and_a_worker_given_away_finishes_first(ros_context, executor, monkeypatch):
    monkeypatch.setattr(vworkers, "FINISH_TIMEOUT", 1.0)
    monkeypatch.setattr(vworkers, "send_heartbeats", lambda *args: 0)   # the test reads the demand itself
    worker = HeldWorker(ros_context)
    node = rclpy.create_node("workers_consumer", context=ros_context)
    executor.add_node(node)
    workers = vworkers.Workers(node, Trust(node, key()), None)
    request = EvaluateEpisode.Request(parameters=np.zeros(3))
    try:
        with pytest.raises(ValueError, match="2 workers with 1 boots"):
            workers.on_assignment(WorkerAssignment(assigner_boot=1, version=1, workers=[WORKER, WORKER], boots=[7]))
        workers.on_assignment(told(2, [WORKER]))
        episodes = [workers.evaluate(request) for _ in range(3)]
        assert workers.wake.is_set() and workers.demand() == 3            # from none: told at once
        spin_until(executor, lambda: len(worker.asked) == 1)
        workers.on_assignment(told(3, []))                                # given to another while it holds one
        workers.on_assignment(told(3, []))                                # the same word again: nothing changes
        with pytest.raises(ValueError, match="older than the one taken"):
            workers.on_assignment(told(2, [WORKER]))
        worker.released.release()
        spin_until(executor, lambda: episodes[0].done())
        assert episodes[0].result() == (1.0, False)
        spin_until(executor, lambda: WORKER not in workers.clients)        # let go once its episode is answered
        assert len(worker.asked) == 1 and workers.wanted() == 2            # and it was given no other
        workers.wake.clear()
        workers.on_assignment(told(1, [WORKER], boot=2))                   # another assigner: its word counts
        spin_until(executor, lambda: len(worker.asked) == 2)
        workers.on_assignment(told(2, [], boot=2))                         # given away, and it never answers:
        spin_until(executor, lambda: WORKER not in workers.clients)        # after FINISH_TIMEOUT, sent again
        assert workers.wanted() == 2 and not any(episode.done() for episode in episodes[1:])
        assert workers.demand() == 3 and workers.demand() == 2             # the most since the last read
        workers.on_assignment(told(3, [WORKER], boot=2))
        for _ in range(3):
            worker.released.release()
        spin_until(executor, lambda: all(episode.done() for episode in episodes))
        assert workers.wanted() == 0 and workers.wake.is_set()            # halved since it was told: told at once
        assert workers.demand() == 0
    finally:
        for _ in range(3):
            worker.released.release()
        worker.spinner.shutdown()
