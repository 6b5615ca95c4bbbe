"""The learner node in its own process, with a real worker: a job is learned exactly
as the core learns it; a bad job is aborted with a message and the node keeps serving;
a learner busy with long BO steps is still heard; an episode a worker never answers goes
to another."""
import signal
import threading
import time

import numpy as np
import pytest
import rclpy
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from ros_helpers import executable, key, output, signed, start, stop_all
from test_tasks import FOLDING

from vsr_learner.bo import BOSettings
from vsr_learner.job import LearningJob, run_job
from vsr_msgs.action import Learn
from vsr_msgs.msg import Heartbeat
from vsr_msgs.srv import EvaluateEpisode
from vsr_msgs_py import topics
from vsr_msgs_py.convert import is_ping, job_to_msg, result_fields
from vsr_msgs_py.heartbeats import Servers, send_heartbeats
from vsr_msgs_py.trust import Trust
from vsr_sim import body as vbody
from vsr_sim.tasks import make_task

BODY = vbody.parse("00000/33333/30003/30003/40004")
THETA = np.random.default_rng(1).random(301)
JOB = LearningJob(0, 3, BODY, make_task("steps"), initial=(THETA,), seed=5,
                  settings=BOSettings(n_final=3, n_0=1), strategy="individual")


def learn(executor, client, msg, learner):
    """The learner's answer to the job; a failure says what the learner printed."""
    sent = client.send_goal_async(Learn.Goal(job=signed(msg)))
    executor.spin_until_future_complete(sent, timeout_sec=60)
    handle = sent.result()
    assert handle is not None and handle.accepted, "the goal was not accepted in 60 s:\n" + output(learner)
    result = handle.get_result_async()
    executor.spin_until_future_complete(result, timeout_sec=300)
    assert result.done(), "no result in 300 s:\n" + output(learner)
    return result.result().result


def test_learner_node(ros_context, executor):
    processes = [start([executable("vsr-worker"), "--name", "learner_test_worker"]),
                 start([executable("vsr-learner"), "--name", "learner_test", "--patience", "3"]),
                 start([executable("vsr-assigner")])]
    try:
        node = rclpy.create_node("learn_client", context=ros_context)
        executor.add_node(node)
        client = ActionClient(node, Learn, "/learner_test/learn")
        assert client.wait_for_server(timeout_sec=60)
        bad = []
        for change, problem in [
            (lambda m: setattr(m, "strategy", "best-two"), "unknown strategy"),
            (lambda m: setattr(m.task, "name", "swim"), "unknown task"),
            (lambda m: m.body.voxels.fill(0), "empty"),
            (lambda m: setattr(m, "theta", [float("nan")] * 301), "NaN"),
            (lambda m: setattr(m, "theta", [0.5] * 300), "length 301"),
            (lambda m: setattr(m, "n_0", 9), "n_0 <= n_final"),
        ]:
            msg = job_to_msg(JOB, "learner-test")
            change(msg)
            bad.append((msg, problem))
        for msg, problem in bad:
            answer = learn(executor, client, msg, processes[1])
            assert not answer.result.samples and problem in answer.message, answer.message
        answer = learn(executor, client, job_to_msg(JOB, "learner-test"), processes[1])     # still serving
        assert answer.result.run == "learner-test" and key().verify(answer.result)
        got = result_fields(answer.result)
        expected = run_job(JOB)
        assert np.array_equal(got["X"], expected.X) and np.array_equal(got["q"], expected.q)
        assert np.array_equal(got["X"][0], THETA)
        # Its unstable episodes come signed with it: FOLDING's first one reports instability.
        folding = LearningJob(0, 4, FOLDING, make_task("simple"), initial=(np.random.default_rng(7).random(301),),
                              seed=5, settings=BOSettings(n_final=2, n_0=1), strategy="individual")
        answer = learn(executor, client, job_to_msg(folding, "learner-test"), processes[1])
        flags = answer.unstable
        assert key().verify(flags) and (flags.run, flags.generation, flags.robot) == ("learner-test", 0, 4)
        assert tuple(flags.samples) == run_job(folding).unstable and 0 in flags.samples

        # An unsigned or tampered job is rejected; a cancel is refused (anyone could send one).
        unsigned = job_to_msg(JOB, "learner-test")
        tampered = signed(job_to_msg(JOB, "learner-test"))
        tampered.seed = 6
        for msg in (unsigned, tampered):
            sent = client.send_goal_async(Learn.Goal(job=msg))
            executor.spin_until_future_complete(sent, timeout_sec=60)
            assert not sent.result().accepted
        sent = client.send_goal_async(Learn.Goal(job=signed(job_to_msg(JOB, "learner-test"))))
        executor.spin_until_future_complete(sent, timeout_sec=60)
        handle = sent.result()
        cancel = handle.cancel_goal_async()
        executor.spin_until_future_complete(cancel, timeout_sec=60)
        assert not cancel.result().goals_canceling
        result = handle.get_result_async()
        executor.spin_until_future_complete(result, timeout_sec=300)
        assert result.done() and result.result().status == GoalStatus.STATUS_SUCCEEDED

        # A social job whose teachers never come (there is no archive here) frees its slot.
        social = job_to_msg(LearningJob(1, 0, BODY, make_task("steps"), seed=5, settings=BOSettings(n_final=3, n_0=1),
                                        strategy="best-one", parent=0), "unknown-run")
        answer = learn(executor, client, social, processes[1])
        assert not answer.result.samples and "no teachers after 3 s; no archive answered" in answer.message
    finally:
        stop_all(processes)
    assert "refused to cancel a job" in output(processes[1])
    assert "dropped a learning job: not signed" in output(processes[1])


@pytest.mark.slow
def test_a_busy_learner_is_heard_and_a_stopped_one_is_not(ros_context, executor):
    """Asks of the BO of 15 s each (a test-only delay) leave the heartbeats alone; SIGSTOP silences them."""
    processes = [start([executable("vsr-worker"), "--name", "busy_test_worker"]),
                 start([executable("vsr-learner"), "--name", "busy_learner"], env={"VSR_TEST_STEP_DELAY": "15"}),
                 start([executable("vsr-assigner")])]
    try:
        node = rclpy.create_node("busy_watch", context=ros_context)
        executor.add_node(node)
        servers = Servers(node, Trust(node, key()), topics.LEARNERS)
        heard = []
        node.create_subscription(Heartbeat, topics.LEARNERS, lambda beat: heard.append(time.monotonic()),
                                 topics.HEARTBEAT_QOS)
        client = ActionClient(node, Learn, "/busy_learner/learn")
        assert client.wait_for_server(timeout_sec=60)
        job = LearningJob(0, 3, BODY, make_task("steps"), initial=(THETA,), seed=5,
                          settings=BOSettings(n_final=2, n_0=1), strategy="individual")
        started = time.monotonic()
        answer = learn(executor, client, job_to_msg(job, "busy-test"), processes[1])
        during = [t for t in heard if t >= started] + [time.monotonic()]
        assert time.monotonic() - started >= 30                      # two asks of 15 s: theta, a suggestion
        assert np.array_equal(result_fields(answer.result)["q"], run_job(job).q)
        assert max(np.diff(during)) < topics.HEARTBEAT_PERIOD * 3, np.diff(during)
        assert "/busy_learner/learn" in servers.alive()
        processes[1].send_signal(signal.SIGSTOP)
        deadline = time.monotonic() + topics.HEARTBEAT_TIMEOUT + 5
        while "/busy_learner/learn" in servers.alive() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert "/busy_learner/learn" not in servers.alive()
        processes[1].send_signal(signal.SIGCONT)
    finally:
        stop_all(processes)


@pytest.mark.filterwarnings("ignore:failed to send response")     # the stuck worker's answer, once released
def test_an_episode_a_worker_never_answers_goes_to_another(ros_context, executor):
    """A worker that is heard and answers pings but never an episode (a lost reply looks
    the same) holds an episode for VSR_TEST_EPISODE_TIMEOUT (2 s here) only: then a worker that does answer
    has it, and the job is learned as the core learns it."""
    asked, release = threading.Event(), threading.Event()
    stuck = rclpy.create_node("stuck_worker", context=ros_context)
    trust = Trust(stuck, key())

    def on_evaluate(request, response):
        if not is_ping(request):                              # an episode; a ping is answered
            asked.set()
            release.wait(120)
        return trust.sign(response, request)
    stuck.create_service(EvaluateEpisode, "~/evaluate_episode", on_evaluate, qos_profile=topics.SERVICE_QOS)
    send_heartbeats(stuck, trust, topics.WORKERS, "/stuck_worker/evaluate_episode", lambda: 1)
    spinner = SingleThreadedExecutor(context=ros_context)
    spinner.add_node(stuck)
    threading.Thread(target=spinner.spin, daemon=True).start()
    processes = [start([executable("vsr-learner"), "--name", "timeout_learner"],
                       env={"VSR_TEST_EPISODE_TIMEOUT": "2"}), start([executable("vsr-assigner")])]
    try:
        node = rclpy.create_node("timeout_client", context=ros_context)
        executor.add_node(node)
        client = ActionClient(node, Learn, "/timeout_learner/learn")
        assert client.wait_for_server(timeout_sec=60)
        sent = client.send_goal_async(Learn.Goal(job=signed(job_to_msg(JOB, "timeout-test"))))
        executor.spin_until_future_complete(sent, timeout_sec=60)
        assert sent.result() is not None and sent.result().accepted
        result = sent.result().get_result_async()
        deadline = time.monotonic() + 60
        while not asked.is_set() and time.monotonic() < deadline:     # the only worker has the first episode
            executor.spin_once(timeout_sec=0.1)
        assert asked.is_set(), output(processes[0])
        processes.append(start([executable("vsr-worker"), "--name", "timeout_test_worker"]))
        executor.spin_until_future_complete(result, timeout_sec=120)
        assert result.done(), output(processes[0])
        got = result_fields(result.result().result.result)
        expected = run_job(JOB)
        assert np.array_equal(got["X"], expected.X) and np.array_equal(got["q"], expected.q)
        assert "worker /stuck_worker/evaluate_episode did not answer an episode in 2 s; it is sent again" in \
            output(processes[0])
    finally:
        release.set()
        stop_all(processes)
        spinner.shutdown()
