"""A running system against a hostile but fair user and against faults: bad messages
and calls from an unkeyed sender, from one with another run's key (a replay) and from a
keyed one, the archive and the recorder SIGKILLed while a generation's teacher requests
are in flight, a learner that lies, and a SIGKILLed launcher. The run's files stay
those of vsr-evolve, its bag stays whole, and no node outlives it."""
import math
import os
import re
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import rclpy
from action_msgs.srv import CancelGoal
from rclpy.action import ActionServer
from ros_helpers import CONFIG, FILES, executable, key, output, processes_on_domain, signed, spinning, start, stop

from vsr_evolution.core.run import RunConfig
from vsr_evolution.deploy.flight import manager_arguments
from vsr_learner.bo import BOSettings
from vsr_learner.job import LearningJob
from vsr_msgs.action import Learn
from vsr_msgs.msg import Generation, Heartbeat, LearningResult, Run, RunStatus, Task, UnstableEpisodes
from vsr_msgs.srv import EvaluateEpisode, GetTeachers
from vsr_msgs_py import topics
from vsr_msgs_py.convert import body_to_msg, job_to_msg, samples_to_msgs
from vsr_msgs_py.heartbeats import send_heartbeats
from vsr_msgs_py.interfaces import message_type
from vsr_msgs_py.signing import Key, new_key
from vsr_msgs_py.trust import Trust
from vsr_sim.tasks import make_task

# The run of test_no_node_outlives_a_killed_launcher (with --gens 20).
ARGS = ["--task", "steps", "--strategy", "best-many", "--pop", "4", "--gens", "3", "--evals", "4",
        "--n0", "2", "--seed", "8"]
# The attacked run, smaller than ARGS (of vsr-evolve too): attacked as generation 1 starts, with a
# generation to learn after the kills.
# 6 samples a body: a run of a few seconds can end before the attacker, whose node starts
# with all of the system's on two cores, has found the manager.
ATTACKED = RunConfig(task="steps", strategy="best-many", pop=3, gens=3, evals=6, n0=2, seed=8)
ATTACKED_ARGS = ["--task", "steps", "--strategy", "best-many", "--pop", "3", "--gens", "3", "--evals", "6",
                 "--n0", "2", "--seed", "8"]
BAD_NAMES = ("bad name!", "", "123abc", "/" + "x" * 250)


def calls(node, run_id: str) -> list:
    """(client, request) of every call a sender tries against the run's nodes, unsigned:
    a teacher request with n_0 = 0 and one for a run nobody knows, an episode of NaN
    parameters, a social job of a run the archive never heard of, and a cancel of every
    job of a learner (CancelGoal with no goal id)."""
    body = body_to_msg(np.array([[3] * 5] * 5))
    teachers = node.create_client(GetTeachers, topics.GET_TEACHERS, qos_profile=topics.SERVICE_QOS)
    tag = run_id[:8]                                  # vsr-launch's names
    worker = node.create_client(EvaluateEpisode, f"/worker_{tag}_0/evaluate_episode", qos_profile=topics.SERVICE_QOS)
    goals = node.create_client(Learn.Impl.SendGoalService, f"/learner_{tag}_0/learn/_action/send_goal")
    cancel = node.create_client(CancelGoal, f"/learner_{tag}_0/learn/_action/cancel_goal")
    job = job_to_msg(LearningJob(1, 0, np.array([[3] * 5] * 5), make_task("steps"), seed=1, strategy="best-one",
                                 parent=0, settings=BOSettings(n_final=4, n_0=2)), "a-run-nobody-knows")
    return [(teachers, GetTeachers.Request(run=run_id, generation=1, strategy="best-one", body=body, n_0=0)),
            (teachers, GetTeachers.Request(run="a-run-nobody-knows", generation=1, strategy="best-one", body=body,
                                           n_0=2)),
            (worker, EvaluateEpisode.Request(body=body, parameters=[math.nan] * 301,
                                             task=Task(name="steps", on_instability="go-on", voxel_area="shoelace"))),
            (goals, Learn.Impl.SendGoalService.Request(goal=Learn.Goal(job=job))),
            (cancel, CancelGoal.Request())]


def attacks(run_id: str, keyed: bool) -> list:
    """(topic, type, message) of everything a sender tries against the run: with the key,
    all but results that could be true (with the key, a sender is one of the run's own
    nodes, and the system trusts what they say that fits the run)."""
    rng = np.random.default_rng(0)
    body = body_to_msg(np.array([[3] * 5] * 5))
    last, evals = ATTACKED.gens - 1, ATTACKED.evals
    fake = [(topics.RESULTS, LearningResult, LearningResult(
        run=run_id, generation=last, robot=i, samples=samples_to_msgs(rng.random((evals, 301)), [100.0] * evals)))
        for i in range(ATTACKED.pop)]
    short = (topics.RESULTS, LearningResult, LearningResult(
        run=run_id, generation=1, robot=0, samples=samples_to_msgs(rng.random((evals, 300)), [1.0] * evals)))
    return fake * (not keyed) + [short] + [
        (topics.RUN, Run, Run(run=run_id, task="steps", strategy="best-many", pop=ATTACKED.pop, gens=1, evals=evals,
                              n0=ATTACKED.n0, seed=ATTACKED.seed)),
        (topics.GENERATION, Generation, Generation(run=run_id, generation=4294967295, bodies=[body] * ATTACKED.pop,
                                                   parents=[0] * ATTACKED.pop)),
        (topics.STATUS, RunStatus, RunStatus(run=run_id, generation=1, generations=ATTACKED.gens, eta=math.inf,
                                             elapsed=math.inf))] + [
        (topic, Heartbeat, Heartbeat(server=name))
        for topic in (topics.LEARNERS, topics.WORKERS, topics.CONSUMERS, topics.ASSIGNERS) for name in BAD_NAMES]


@dataclass
class Attacked:
    """What the attacked run left and said (see `attacked`)."""
    out: Path               # its folder
    killed: list            # command lines of the nodes SIGKILLed while its teacher requests were in flight
    said: str               # what vsr-launch printed
    log: str                # its nodes' log


@pytest.fixture(scope="module")
def attacked(tmp_path_factory, module_domain) -> Attacked:
    """The run of ATTACKED on vsr-launch (1 learner, 2 workers), run once for the tests
    below. As generation 1 starts (its teacher requests go out), an attacker calls and
    publishes everything of `calls` and `attacks` unkeyed, with another run's key, and
    with ours; then the archive and the recorder are SIGKILLed. The fixture fails (its
    tests error) if the run does not get there in 300 s or does not end with 0."""
    folder = tmp_path_factory.mktemp("attacked")
    out = folder / "run"
    with spinning(module_domain) as (context, executor):
        launcher = start([executable("vsr-launch"), *ATTACKED_ARGS, "--out", str(out), "--learners", "1",
                          "--workers", "2"])
        node = rclpy.create_node("attacker", context=context)
        executor.add_node(node)
        runs, status = [], []
        node.create_subscription(Run, topics.RUN, runs.append, topics.RUN_QOS)
        node.create_subscription(RunStatus, topics.STATUS, status.append, topics.STATUS_QOS)
        publishers = {}
        try:
            deadline = time.monotonic() + 300
            while not (runs and status) or status[-1].jobs_done < ATTACKED.pop:   # generation 1: teachers are asked for
                executor.spin_once(timeout_sec=0.05)
                assert time.monotonic() < deadline and launcher.poll() is None, output(launcher)
            other = Key.load(new_key(folder / "another-run-key"))
            clients = calls(node, runs[0].run)
            for topic, kind, _ in attacks(runs[0].run, keyed=False):
                qos = topics.HEARTBEAT_QOS if kind is Heartbeat else topics.latched(10)
                publishers[topic, kind] = publishers.get((topic, kind)) or node.create_publisher(kind, topic, qos)
            while not (all(p.get_subscription_count() for p in publishers.values())
                       and all(c.service_is_ready() for c, _ in clients)):   # else the first ones are lost
                executor.spin_once(timeout_sec=0.05)
                assert time.monotonic() < deadline, "the attacker's endpoints did not match the system's"
            for sign in (lambda m: m, other.sign, None):             # unkeyed, another key, ours
                for client, request in clients:
                    if hasattr(request, "signature"):
                        request = (sign or signed)(request)
                    elif hasattr(request, "goal"):
                        request.goal.job = (sign or signed)(request.goal.job)
                    client.call_async(request)
                for topic, kind, msg in attacks(runs[0].run, keyed=sign is None):
                    publishers[topic, kind].publish((sign or signed)(msg))
                    executor.spin_once(timeout_sec=0.01)
            end = time.monotonic() + 1.0
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
            for publisher in publishers.values():               # gone before the new archive and recorder come
                node.destroy_publisher(publisher)
            killed = {pid: command for pid, command in processes_on_domain(module_domain).items()
                      if "vsr-archive" in command or "vsr-recorder" in command}
            for pid in killed:
                os.kill(pid, signal.SIGKILL)
            assert launcher.wait(timeout=600) == 0, output(launcher) + (out / "nodes.log").read_text()
        finally:
            if launcher.poll() is None:
                os.killpg(launcher.pid, signal.SIGKILL)
                launcher.wait()
    return Attacked(out=out, killed=list(killed.values()), said=output(launcher), log=(out / "nodes.log").read_text())


@pytest.mark.slow
def test_the_attacked_run_gives_vsr_evolves_files(evolved, attacked):
    """Attacks, a killed archive and a killed recorder change nothing of what the run learns."""
    evolve = evolved(ATTACKED_ARGS)
    assert [(attacked.out / f).read_bytes() for f in FILES] == [(evolve / f).read_bytes() for f in FILES]


@pytest.mark.slow
def test_a_sigkilled_archive_is_started_again(attacked):
    """Killed while teacher requests are in flight: vsr-launch says so and starts another."""
    assert any("vsr-archive" in command for command in attacked.killed), "no archive was killed"
    assert "the archive ended" in attacked.said, attacked.said


@pytest.mark.slow
def test_a_sigkilled_recorder_is_started_again(attacked):
    """Killed mid-run: vsr-launch says so and starts another, which appends to the bag."""
    assert any("vsr-recorder" in command for command in attacked.killed), "no recorder was killed"
    assert f"the recorder of {attacked.out} ended" in attacked.said, attacked.said


@pytest.mark.slow
def test_a_keyed_senders_status_is_printed_as_it_comes(attacked):
    """The keyed sender's status of no jobs and infinite times: one of the run's own nodes
    could say it, and vsr-launch prints it without failing."""
    assert "jobs 0/0" in attacked.said and "elapsed -, ETA -" in attacked.said, attacked.said


@pytest.mark.slow
def test_no_node_of_the_attacked_run_raised(attacked):
    """Every attack is answered by a log line, none by an exception."""
    assert "Traceback" not in attacked.log, attacked.log


@pytest.mark.slow
@pytest.mark.parametrize("problem", [
    "dropped a message on /vsr/heartbeats/learners: not signed",
    "dropped a message on /vsr/heartbeats/consumers: not signed",
    "dropped a message on /vsr/heartbeats/assigners: not signed",
    "dropped a message on /vsr/results: not signed",
    "is not a fully qualified ROS name", "server name of 251 characters",
    "a run's settings do not change", "dropped generation 4294967295",
    "parameter vectors of length 300", "refused to cancel a job",
    "n_0 = 0: a social learner takes at least one sample", "dropped a teacher request: not signed",
    "dropped an episode request: not signed", "rejected episode request: parameters hold NaN",
    "dropped a learning job: not signed"])
def test_each_attack_is_refused_and_logged(attacked, problem):
    """Each bad message or call of `calls` and `attacks` is dropped or rejected, and the node says why."""
    assert problem in attacked.log, attacked.log


@pytest.mark.slow
def test_the_attacked_runs_bag_replays_its_best_robot(attacked):
    """The bag stays whole though its recorder was killed: its best robot re-simulates."""
    replayed = subprocess.run([executable("vsr-replay"), "robot", str(attacked.out / "bag"), "--best"],
                              capture_output=True, text=True, timeout=300)
    assert replayed.returncode == 0, replayed.stderr


@pytest.mark.slow
def test_the_attacked_runs_bag_is_analyzed(attacked, tmp_path):
    """The bag stays whole though its recorder was killed: vsr-analyze reads it."""
    analyzed = subprocess.run([executable("vsr-analyze"), str(attacked.out / "bag"), "--out",
                               str(tmp_path / "analysis")], capture_output=True, text=True, timeout=300)
    assert analyzed.returncode == 0, analyzed.stderr


@pytest.mark.slow
def test_no_node_outlives_a_killed_launcher(tmp_path, ros_domain):
    launcher = start([executable("vsr-launch"), *ARGS, "--gens", "20", "--out", str(tmp_path),
                      "--learners", "1", "--workers", "2"], pipe=True)
    deadline = time.monotonic() + 300
    for line in launcher.stdout:                   # every node is up and working
        if line.startswith("generation "):
            break
        assert time.monotonic() < deadline, "no progress line"
    assert len(processes_on_domain(ros_domain)) == 8          # launcher, recorder, archive, assigner, manager, 1 + 2
    launcher.send_signal(signal.SIGKILL)                      # its nodes run in sessions of their own
    launcher.wait()
    while processes_on_domain(ros_domain) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert processes_on_domain(ros_domain) == {}


@pytest.mark.slow
def test_a_learner_that_lies_is_caught_and_its_jobs_learned_again(reference, tmp_path, ros_context, executor):
    """A keyed learner whose results are well formed but not learned (q = 100): with
    --verify 1 the manager evaluates each result's best sample again, rejects the
    liar's, gives it no more jobs, and the run ends with the reference files."""
    node = rclpy.create_node("liar", context=ros_context)
    executor.add_node(node)
    rng = np.random.default_rng(3)

    lied = []

    def lie(goal_handle):
        job = goal_handle.request.job
        lied.append(job.robot)
        goal_handle.succeed()
        return Learn.Result(result=signed(LearningResult(
            run=job.run, generation=job.generation, robot=job.robot,
            samples=samples_to_msgs(rng.random((job.n_final, 301)), [100.0] * job.n_final))),
            unstable=signed(UnstableEpisodes(run=job.run, generation=job.generation, robot=job.robot)))

    ActionServer(node, Learn, "/liar/learn", execute_callback=lie, **topics.ACTION_QOS)
    send_heartbeats(node, Trust(node, key()), topics.LEARNERS, "/liar/learn", lambda: 0)
    nodes = [start([executable("vsr-archive")]), start([executable("vsr-worker"), "--name", "honest_worker"]),
             start([executable("vsr-assigner")])]
    manager = start(manager_arguments(CONFIG, tmp_path, "liar-test", verify=1.0))
    try:
        deadline = time.monotonic() + 600
        while not lied:                             # the liar is heard before the honest learner takes every job
            executor.spin_once(timeout_sec=0.05)
            assert time.monotonic() < deadline and manager.poll() is None, output(manager)
        nodes.append(start([executable("vsr-learner"), "--name", "honest_learner", "--slots", "4"]))
        while manager.poll() is None:
            executor.spin_once(timeout_sec=0.05)
            assert time.monotonic() < deadline, output(manager)
    finally:
        for process in nodes + [manager]:
            if process.poll() is None:
                stop(process)
    assert manager.returncode == 0, output(manager)
    assert [(tmp_path / f).read_bytes() for f in FILES] == reference
    assert "learner /liar/learn gave q 100.0" in output(manager), output(manager)
    verified = re.search(r"verified (\d+) results again", (tmp_path / "run.log").read_text())
    assert verified and int(verified[1]) > 8                     # every robot's, and the liar's


def test_recorded_types_come_only_from_interface_packages():
    assert message_type("vsr_msgs/msg/LearningResult") is LearningResult
    for name in ("os/path/join", "idlelib/idle/x", "vsr_msgs/srv/GetTeachers", "vsr_msgs/msg/__class__",
                 "vsr_msgs/msg/Nope", "std_msgs/msg"):
        with pytest.raises(ValueError):
            message_type(name)
