"""The sample-archive node in its own process: it stores what the topics carry and
answers teacher requests exactly as the core does; bad input never stops it."""
import itertools
import math
import time

import numpy as np
import pytest
import rclpy
from ros_helpers import call, executable, key, output, signed, start, stop

from vsr_evolution.core.genotype import random_body
from vsr_learner.archive import Archive
from vsr_learner.job import LearningResult
from vsr_learner.strategies import SIMILAR_TIES, SOCIAL, Teacher
from vsr_msgs.msg import Generation, LearningResult as ResultMsg, Run
from vsr_msgs.srv import ArchiveStatus, GetTeachers
from vsr_msgs_py import topics
from vsr_msgs_py.convert import body_to_msg, result_to_msg

SIZE, SEED, RUN = 6, 4, "run-a"
RNG = np.random.default_rng(0)
BODIES = [random_body(RNG) for _ in range(SIZE - 1)]
BODIES.append(BODIES[0])              # robots 0 and 5 tie for Similar-*: the fitter (5), or the lower index
RESULTS = [LearningResult(0, i, RNG.random((10, 301)), RNG.normal(5.0 * (i == SIZE - 1), size=10)) for i in range(SIZE)]


def teachers_request(strategy, generation=1, robot=2, body=None, parent=3, run=RUN, n_0=8, similar_ties="fitness"):
    req = GetTeachers.Request(run=run, similar_ties=similar_ties)
    req.seed, req.generation, req.robot, req.strategy = SEED, generation, robot, strategy
    req.body, req.parent, req.n_0 = body or body_to_msg(BODIES[0]), parent, n_0
    return signed(req)


RUN_A = Run(run=RUN, task="steps", strategy="best-one", pop=SIZE, gens=3, evals=10, n0=8, seed=SEED)
RUN_B = Run(run="run-b", task="steps", strategy="best-one", pop=SIZE, gens=1, evals=10, n0=8, seed=SEED)


class Signing:
    """A publisher that signs with the nodes' key."""

    def __init__(self, publisher):
        self.publisher = publisher

    def publish(self, msg):
        self.publisher.publish(signed(msg))


def status(executor, client):
    answer = call(executor, client, ArchiveStatus.Request())
    return {(r, g): (s, n) for r, g, s, n in zip(answer.run, answer.generation, answer.stored, answer.size)}


def wait_for(executor, client, expected, timeout=30):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if status(executor, client) == expected:
            return
        executor.spin_once(timeout_sec=0.1)
    pytest.fail(f"archive holds {status(executor, client)}, expected {expected}")


def test_archive_node(ros_context, executor):
    archive = start([executable("vsr-archive")])
    try:
        node = rclpy.create_node("archive_client", context=ros_context)
        executor.add_node(node)
        generations = Signing(node.create_publisher(Generation, topics.GENERATION, topics.GENERATION_QOS))
        results = Signing(node.create_publisher(ResultMsg, topics.RESULTS, topics.RESULTS_QOS))
        # Three Runs from one publisher: with the system's depth of 1 (one Run per manager), a
        # Run the archive had not yet acknowledged was replaced by the next, under load.
        run_pub = Signing(node.create_publisher(Run, topics.RUN, topics.latched(10)))
        get_teachers = node.create_client(GetTeachers, topics.GET_TEACHERS)
        get_status = node.create_client(ArchiveStatus, topics.ARCHIVE_STATUS)
        assert get_teachers.wait_for_service(timeout_sec=60) and get_status.wait_for_service(timeout_sec=60)

        for result in RESULTS[:2]:                       # results may come before their generation
            results.publish(result_to_msg(result, RUN))
        bad = result_to_msg(RESULTS[2], RUN)
        bad.samples[0].q = math.nan                      # dropped with a logged error
        results.publish(bad)
        for publisher in (run_pub, generations, results):  # CDR that does not decode: one line each
            for garbage in (b"\x00\x01\x00\x00" + b"\xff" * 64, b"\x00\x01\x00\x00\x07"):
                publisher.publisher.publish(garbage)
        generations.publish(Generation(run=RUN, generation=0, bodies=[body_to_msg(b) for b in BODIES],
                                       parents=[-1] * SIZE))
        wait_for(executor, get_status, {(RUN, 0): (2, SIZE)})
        incomplete = call(executor, get_teachers, teachers_request("best-one"))
        assert not incomplete.success and incomplete.retry and "not complete" in incomplete.message
        run_pub.publish(RUN_A)
        # Neither an unsigned result nor one of another length is taken (nor changes the teachers).
        results.publisher.publish(result_to_msg(LearningResult(0, 2, 1 - RESULTS[2].X, RESULTS[2].q + 100), RUN))
        results.publish(result_to_msg(LearningResult(0, 3, RESULTS[3].X[:, :300], RESULTS[3].q), RUN))
        # A Run of other settings for a run whose settings are known changes nothing.
        run_pub.publish(Run(run=RUN, task="steps", strategy="best-one", pop=SIZE, gens=1, evals=10, n0=8))
        for result in RESULTS[2:] + RESULTS[:1]:         # robot 0 twice: stored once
            results.publish(result_to_msg(result, RUN))
        # Another run on the same domain, of one generation: forgotten once it is learned.
        generations.publish(Generation(run="run-b", generation=0, bodies=[body_to_msg(b) for b in BODIES[::-1]],
                                       parents=[-1] * SIZE))
        for result in RESULTS:
            results.publish(result_to_msg(LearningResult(0, result.robot, 1 - result.X, -result.q), "run-b"))
        run_pub.publish(RUN_B)                             # its settings last: the topics keep no order
        wait_for(executor, get_status, {(RUN, 0): (SIZE, SIZE)})

        reference = Archive()
        reference.open_generation(0, SIZE)
        for body, result in zip(BODIES, RESULTS):
            reference.add(0, Teacher(result.robot, body, result.X, result.q))
        for strategy, ties in itertools.product(SOCIAL, SIMILAR_TIES):
            request = teachers_request(strategy, similar_ties=ties)
            answer = call(executor, get_teachers, request)
            assert answer.success and key().verify(answer, request), answer.message
            teachers, samples = reference.initial_samples(SEED, strategy, 1, 2, BODIES[0], 3, 8, similar_ties=ties)
            assert list(answer.teachers) == teachers
            assert np.array_equal([s.parameters for s in answer.samples], np.array(samples))
            assert all(math.isnan(s.q) for s in answer.samples)
            if strategy == "similar-one":
                assert teachers == [5 if ties == "fitness" else 0]

        broken = body_to_msg(np.zeros((5, 5), int))
        for req, problem, retry in [
                (teachers_request("individual"), "takes no teachers", False),
                (teachers_request("best-one", generation=5), "generation 4 does not exist yet", True),
                (teachers_request("best-one", generation=0), "generation 0 has no teachers", False),
                (teachers_request("best-one", run="run-c"), "nothing is known of run 'run-c'", True),
                (teachers_request("best-one", run="run-b"), "run 'run-b' has ended", False),
                (teachers_request("parent", parent=17), "parent 17", False),
                (teachers_request("similar-one", body=broken), "empty", False),
                (teachers_request("best-one", n_0=0), "n_0 = 0", False),
                (teachers_request("similar-one", similar_ties="nearest"),
                 "similar_ties must be one of fitness, index, got 'nearest'", False),
                (GetTeachers.Request(run=RUN, generation=1, strategy="best-one", n_0=8), "not signed", False)]:
            answer = call(executor, get_teachers, req)
            assert not answer.success and problem in answer.message and answer.retry == retry, answer.message
        assert call(executor, get_teachers, teachers_request("best-many")).success     # still serving

        # A generation that skips one (or is beyond the run's last) is dropped.
        generations.publish(Generation(run=RUN, generation=4294967295, bodies=[body_to_msg(b) for b in BODIES],
                                       parents=[0] * SIZE))
        time.sleep(1.0)                                  # taken before the next two replace it (depth 2)
        # Only the generations new robots can inherit from are kept: the newest two.
        for generation in (1, 2):
            generations.publish(Generation(run=RUN, generation=generation, bodies=[body_to_msg(b) for b in BODIES],
                                           parents=[0] * SIZE))
        wait_for(executor, get_status, {(RUN, 1): (0, SIZE), (RUN, 2): (0, SIZE)})
        dropped = call(executor, get_teachers, teachers_request("best-one", generation=1))
        assert not dropped.success and not dropped.retry and "generation 0 does not exist (any more)" in dropped.message
        # An ended run that goes on (resumed, a robot to learn again) is kept again.
        generations.publish(Generation(run="run-b", generation=0, bodies=[body_to_msg(b) for b in BODIES[::-1]],
                                       parents=[-1] * SIZE))
        wait_for(executor, get_status, {(RUN, 1): (0, SIZE), (RUN, 2): (0, SIZE), ("run-b", 0): (0, SIZE)})
    finally:
        assert stop(archive) == 0
    log = output(archive)
    assert "dropped result of robot 2 of generation 0" in log
    assert "dropped a message on /vsr/results: not signed with the deployment key" in log
    assert "parameter vectors of length 300; the run's brains have 301" in log
    assert "a run's settings do not change" in log
    assert "dropped generation 4294967295 of run 'run-a'" in log, log
    assert "run run-b is learned to its end: forgotten" in log
    assert "dropped a message on /vsr/results: it does not decode" in log
    assert "error state is being overwritten" not in log                 # rcutils' blocks, unprefixed

