"""The distributed system in real processes: the same seed gives the files of vsr-evolve,
with any number of learners and workers, and when a worker and a learner are killed; a
full learner is not pestered with offers."""
import dataclasses
import signal
import subprocess
import time

import numpy as np
import pytest
import rclpy
from rclpy.action import ActionServer, GoalResponse
from rclpy.task import Future
from ros_helpers import ARGS, CONFIG, FILES, executable, key, output, signed, start, stop

from vsr_evolution.deploy.flight import manager_arguments
from vsr_msgs.action import Learn
from vsr_msgs.msg import LearningResult, RunStatus, UnstableEpisodes
from vsr_msgs_py import topics
from vsr_msgs_py.convert import samples_to_msgs
from vsr_msgs_py.heartbeats import send_heartbeats
from vsr_msgs_py.trust import Trust


@pytest.mark.slow
@pytest.mark.parametrize("learners,workers", [(1, 1), (3, 2)])
def test_launch_gives_the_reference_files(reference, tmp_path, learners, workers):
    result = subprocess.run([executable("vsr-launch"), *ARGS, "--out", str(tmp_path),
                             "--learners", str(learners), "--workers", str(workers)],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr + (tmp_path / "nodes.log").read_text()
    assert "generation 2/2" in result.stdout and "ETA" in result.stdout
    assert [(tmp_path / f).read_bytes() for f in FILES] == reference


@pytest.mark.slow
def test_killed_worker_and_learner_lose_nothing(evolved, tmp_path, ros_context, executor):
    """Twice as many samples as CONFIG's: a run of a few seconds can end before the nodes
    starting at once (on two cores) have all found each other."""
    config, args = dataclasses.replace(CONFIG, evals=8), [*ARGS, "--evals", "8"]
    reference = [(evolved(args) / f).read_bytes() for f in FILES]
    node = rclpy.create_node("watcher", context=ros_context)
    executor.add_node(node)
    done = []
    node.create_subscription(RunStatus, topics.STATUS, lambda s: done.append(s.jobs_done), topics.STATUS_QOS)
    nodes = [start([executable("vsr-archive")]), start([executable("vsr-assigner")])]
    workers = [start([executable("vsr-worker"), "--name", f"kill_worker_{i}"]) for i in range(2)]
    learners = [start([executable("vsr-learner"), "--name", f"kill_learner_{i}", "--slots", "2"]) for i in range(2)]
    manager = start(manager_arguments(config, tmp_path, "kill-test"))
    try:
        deadline = time.monotonic() + 300
        while not done or done[-1] < 1:
            executor.spin_once(timeout_sec=0.2)
            assert time.monotonic() < deadline and manager.poll() is None, "the run did not start"
        workers[0].send_signal(signal.SIGKILL)        # both hold work now: episodes and jobs in flight
        learners[0].send_signal(signal.SIGKILL)
        workers[1].send_signal(signal.SIGKILL)        # and started again at once, under its name
        workers.append(start([executable("vsr-worker"), "--name", "kill_worker_1"]))
        learners.append(start([executable("vsr-learner"), "--name", "kill_learner_2", "--slots", "2"]))  # joins
        assert manager.wait(timeout=600) == 0, output(manager)
    finally:
        for process in nodes + workers + learners + [manager]:
            if process.poll() is None:
                stop(process)
    assert [(tmp_path / f).read_bytes() for f in FILES] == reference
    log = output(manager)
    assert "kill_learner_0/learn fell silent" in log, log
    log = output(nodes[1])
    assert "worker /kill_worker_1/evaluate_episode started again" in log, log
    assert "/kill_learner_2 has" in log and "worker /kill_worker_0/evaluate_episode fell silent" in log, log


@pytest.mark.slow
def test_a_full_learner_gets_no_offer_until_one_of_its_jobs_ends(tmp_path, ros_context, executor):
    """A learner of one slot whose jobs take a second (here, in the test, with made-up
    results): the manager offers it one job at a time, and after a rejection none until
    its job ends, so it rejects at most one offer per job, not one per manager tick."""
    node = rclpy.create_node("one_slot", context=ros_context)
    executor.add_node(node)
    rng = np.random.default_rng(5)
    accepted, rejected, busy = [], [], []

    def on_goal(goal):
        (rejected if busy else accepted).append((goal.job.generation, goal.job.robot))
        if busy:
            return GoalResponse.REJECT
        busy.append(goal.job.robot)
        return GoalResponse.ACCEPT

    async def learn(goal_handle):
        waited = Future()
        timer = node.create_timer(1.0, lambda: waited.done() or waited.set_result(None))
        await waited
        node.destroy_timer(timer)
        job = goal_handle.request.job
        busy.clear()                                  # before the manager hears of the result
        goal_handle.succeed()
        return Learn.Result(result=signed(LearningResult(
            run=job.run, generation=job.generation, robot=job.robot,
            samples=samples_to_msgs(rng.random((job.n_final, 301)), rng.random(job.n_final)))),
            unstable=signed(UnstableEpisodes(run=job.run, generation=job.generation, robot=job.robot)))

    ActionServer(node, Learn, "/one_slot/learn", execute_callback=learn, goal_callback=on_goal,
                 **topics.ACTION_QOS)
    send_heartbeats(node, Trust(node, key()), topics.LEARNERS, "/one_slot/learn", lambda: len(busy))
    manager = start(manager_arguments(CONFIG, tmp_path, "one-slot-test", verify=0.0))   # no worker checks
    try:
        deadline = time.monotonic() + 120
        while manager.poll() is None:
            executor.spin_once(timeout_sec=0.05)
            assert time.monotonic() < deadline, (accepted, rejected, output(manager))
    finally:
        if manager.poll() is None:
            stop(manager)
    assert manager.returncode == 0, output(manager)
    assert len(accepted) == CONFIG.pop * CONFIG.gens
    assert len(rejected) <= CONFIG.pop * CONFIG.gens, rejected
