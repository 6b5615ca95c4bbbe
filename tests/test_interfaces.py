"""vsr_msgs across real processes: a Body message, and the worker's EvaluateEpisode service."""
import math
import sys
import textwrap

import numpy as np
import pytest
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_helpers import call, executable, key, output, signed, start, stop
from test_tasks import FOLDING

from vsr_evolution.core.run import RunConfig
from vsr_learner.job import LearningResult
from vsr_msgs.msg import Body, Heartbeat, Task
from vsr_msgs.srv import EvaluateEpisode
from vsr_msgs_py import topics
from vsr_msgs_py.cdr import leading_fields
from vsr_msgs_py.convert import (
    body_from_msg,
    body_to_msg,
    parameters_from_msg,
    result_fields,
    result_to_msg,
    run_fields,
    run_to_msg,
    samples_from_msgs,
    task_fields,
    task_to_msg,
)
from vsr_sim import body as vbody
from vsr_sim.episode import run_episode
from vsr_sim.seeding import stream
from vsr_sim.tasks import Task as CoreTask, make_task

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
WALKER = "00000/33333/30003/30003/40004"

# It stops on SIGTERM as the nodes do (vsr_msgs_py.spin): with rclpy's own handlers, one
# stop of many left it spinning for 30 s.
PUBLISHER = textwrap.dedent(f"""
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from vsr_msgs.msg import Body, Heartbeat, Task
    from vsr_msgs_py.convert import body_to_msg
    from vsr_msgs_py.spin import signals_shut_down, until_shutdown
    from vsr_sim.body import parse
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("body_publisher")
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_publisher(Body, "test_body", qos).publish(
        body_to_msg(parse("{WALKER}")))
    with signals_shut_down(watchdog=True), until_shutdown(rclpy.get_default_context()):
        rclpy.spin(node)
""")


def test_body_message_crosses_processes(ros_context, executor):
    publisher = start([sys.executable, "-c", PUBLISHER])
    try:
        node = rclpy.create_node("body_listener", context=ros_context)
        executor.add_node(node)
        received = rclpy.task.Future()
        node.create_subscription(Body, "test_body", received.set_result, LATCHED)
        executor.spin_until_future_complete(received, timeout_sec=60)
        assert received.done(), "no Body message from the other process"
        assert vbody.to_text(body_from_msg(received.result())) == WALKER
    finally:
        stop(publisher)


def request(body, task, parameters):
    req = EvaluateEpisode.Request()
    req.body, req.task, req.parameters = body, task, parameters
    return signed(req)


def test_worker_evaluates_real_episodes_and_survives_bad_requests(ros_context, executor):
    worker = start([executable("vsr-worker"), "--name", "test_worker"])
    try:
        node = rclpy.create_node("episode_client", context=ros_context)
        executor.add_node(node)
        client = node.create_client(EvaluateEpisode, "/test_worker/evaluate_episode")
        assert client.wait_for_service(timeout_sec=60), "worker service not found"
        body = vbody.parse(WALKER)
        x = np.random.default_rng(0).random(321)
        catch = make_task("catch", rng=stream(0, "task"))
        good = request(body_to_msg(body), task_to_msg(catch), x.tolist())
        expected = run_episode(body, x, catch)
        loads = []
        node.create_subscription(Heartbeat, topics.WORKERS, lambda beat: loads.append(beat.load), topics.HEARTBEAT_QOS)
        answer = call(executor, client, good)
        assert answer.success and answer.message == "" and answer.q == expected and key().verify(answer, good)
        assert not answer.unstable
        folding = make_task("simple")                       # tests/test_tasks.py: unstable at step 181
        theta = np.random.default_rng(7).random(folding.parameter_count)
        answer = call(executor, client, request(body_to_msg(FOLDING), task_to_msg(folding), theta.tolist()))
        assert answer.success and answer.unstable and answer.q == run_episode(FOLDING, theta, folding)
        for _ in range(20):               # beats come once a second, and an episode lasts about one
            if 1 in loads:
                break
            call(executor, client, good)
        assert 1 in loads                 # heard during an episode

        tampered = request(body_to_msg(body), task_to_msg(catch), x.tolist())
        tampered.parameters[0] = 0.5
        unsigned = EvaluateEpisode.Request(body=body_to_msg(body), task=task_to_msg(catch), parameters=x.tolist())
        halting = task_to_msg(catch)
        halting.on_instability = "halt"
        bad_body = body_to_msg(body)
        bad_body.voxels[5:10] = 0                          # cuts the body in two
        for req, problem in [
            (request(bad_body, task_to_msg(catch), x.tolist()), "not 4-connected"),
            (request(body_to_msg(body), Task(name="swim"), x.tolist()), "unknown task"),
            (request(body_to_msg(body), Task(name="catch", catch_offset_x=9), x.tolist()), "catch offset"),
            (request(body_to_msg(body), halting, x.tolist()), "on_instability must be one of go-on, stop, got 'halt'"),
            (request(body_to_msg(body), task_to_msg(catch), x[:300].tolist()), "length 321"),
            (request(body_to_msg(body), task_to_msg(catch), [math.nan] * 321), "NaN"),
            (tampered, "not signed"),
            (unsigned, "not signed"),
        ]:
            answer = call(executor, client, req)
            assert not answer.success and problem in answer.message and math.isnan(answer.q)
        assert call(executor, client, good).q == expected          # still serving
    finally:
        assert stop(worker) == 0, output(worker)


def test_conversions_check_what_a_message_can_hold():
    msg = Body()
    msg.voxels[0] = 7
    with pytest.raises(ValueError, match="symbol 7"):
        body_from_msg(msg)
    with pytest.raises(ValueError, match="5 x 5"):
        body_to_msg(np.zeros((4, 4), int))
    with pytest.raises(ValueError, match="NaN or infinite"):
        parameters_from_msg([0.5, math.inf])
    with pytest.raises(ValueError, match=r"box \[0, 1\]"):
        parameters_from_msg([0.5, -0.1])


def test_task_and_result_round_trip():
    task = make_task("catch", rng=np.random.default_rng(3))
    assert CoreTask(**task_fields(task_to_msg(task))) == task
    X, q = np.random.default_rng(4).random((5, 321)), np.arange(5.0)
    result = LearningResult(2, 7, X, q)
    msg = result_to_msg(result, "run-a", teachers=[1, 4])
    assert list(msg.teachers) == [1, 4] and msg.run == "run-a"
    back = LearningResult(**result_fields(msg))
    assert (back.generation, back.robot) == (2, 7)
    assert np.array_equal(back.X, X) and np.array_equal(back.q, q)


def test_run_round_trip():
    config = RunConfig(task="catch", strategy="random-many", pop=7, gens=3, evals=9, n0=3, seed=2**40,
                       il_sigma=0.25, distance_inputs_always=True, catch_per_episode=True)
    msg = run_to_msg("run-a", config)
    assert msg.run == "run-a" and RunConfig(**run_fields(msg)) == config


def test_bad_samples_are_named():
    msg = result_to_msg(LearningResult(0, 0, np.full((2, 3), 0.5), np.zeros(2)), "run-a")
    msg.samples[1].parameters = [0.5, 0.5]
    with pytest.raises(ValueError, match="different lengths"):
        samples_from_msgs(msg.samples)
    msg.samples[1].parameters = [0.5, 0.5, 0.5]
    msg.samples[1].q = math.nan
    with pytest.raises(ValueError, match="q values"):
        samples_from_msgs(msg.samples)
    msg.samples = []
    with pytest.raises(ValueError, match="has no samples"):
        result_fields(msg)


@pytest.mark.parametrize("run_id", ["", "a", "ab", "abc", "abcd", "0123456789abcdef0123456789abcdef"])
def test_leading_fields_are_read_without_decoding(run_id):
    from rclpy.serialization import serialize_message

    from vsr_msgs.msg import GenerationStats, LearningResult, RunStatus, Sample

    result = LearningResult(run=run_id, generation=7, robot=199, teachers=[3, 4],
                            samples=[Sample(parameters=[0.5] * 301, q=1.0)])
    assert leading_fields(serialize_message(result), 2) == (run_id, 7, 199)
    status = RunStatus(run=run_id, generation=2, generations=50, jobs_done=4001, jobs_total=10000, best_q=3.0)
    assert leading_fields(serialize_message(status), 4) == (run_id, 2, 50, 4001, 10000)
    assert leading_fields(serialize_message(GenerationStats(run=run_id, generation=49, best_q=1.5)), 1) == (run_id, 49)
    with pytest.raises(ValueError, match="not a serialized message that starts with a run id"):
        leading_fields(b"\x00\x01\x00\x00\xff\xff\x00\x00", 2)


def test_run_is_the_first_field_of_every_run_message():
    # leading_fields reads it there, in the recorder and the bag readers
    from vsr_msgs.msg import Generation, GenerationStats, LearningJob, LearningResult, Run, RunStatus
    for kind in (Run, Generation, GenerationStats, LearningJob, LearningResult, RunStatus):
        assert next(iter(kind.get_fields_and_field_types())) == "run", kind.__name__

