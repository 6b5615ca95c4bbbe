"""The distributed system in real processes: the same seed gives the files of vsr-evolve,
with any number of learners and workers, and when a worker and a learner are killed."""
import signal
import subprocess
import time

import pytest
import rclpy
from ros_helpers import executable, output, start, stop

from vsr_evolution.launch_cli import manager_arguments
from vsr_evolution.run import RunConfig
from vsr_msgs.msg import RunStatus
from vsr_msgs_py import topics

CONFIG = RunConfig(task="steps", strategy="best-many", pop=4, gens=2, evals=4, n0=2, seed=8)
ARGS = ["--task", "steps", "--strategy", "best-many", "--pop", "4", "--gens", "2", "--evals", "4",
        "--n0", "2", "--seed", "8"]
FILES = ("generations.csv", "result.json")


@pytest.fixture
def reference(evolved):
    return [(evolved(ARGS) / f).read_bytes() for f in FILES]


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
def test_killed_worker_and_learner_lose_nothing(reference, tmp_path, ros_context, executor):
    node = rclpy.create_node("watcher", context=ros_context)
    executor.add_node(node)
    done = []
    node.create_subscription(RunStatus, topics.STATUS, lambda s: done.append(s.jobs_done), topics.STATUS_QOS)
    nodes = [start([executable("vsr-archive")])]
    workers = [start([executable("vsr-worker"), "--name", f"kill_worker_{i}"]) for i in range(2)]
    learners = [start([executable("vsr-learner"), "--name", f"kill_learner_{i}", "--slots", "2"]) for i in range(2)]
    manager = start(manager_arguments(CONFIG, tmp_path, "kill-test"))
    try:
        deadline = time.monotonic() + 300
        while not done or done[-1] < 1:
            executor.spin_once(timeout_sec=0.2)
            assert time.monotonic() < deadline and manager.poll() is None, "the run did not start"
        workers[0].send_signal(signal.SIGKILL)        # both hold work now: episodes and jobs in flight
        learners[0].send_signal(signal.SIGKILL)
        assert manager.wait(timeout=600) == 0, output(manager)
    finally:
        for process in nodes + workers + learners + [manager]:
            if process.poll() is None:
                stop(process)
    assert [(tmp_path / f).read_bytes() for f in FILES] == reference
    log = output(manager)
    assert "kill_learner_0/learn fell silent" in log, log
