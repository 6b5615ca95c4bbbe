"""Runs rebuilt from a bag, keeping of the samples only what the reader needs."""
import numpy as np
import pytest
from rclpy.serialization import serialize_message

from vsr_evolution.core.genotype import random_body
from vsr_evolution.core.run import RunConfig
from vsr_evolution.core.runlog import read_run, read_runs
from vsr_learner.job import LearningResult
from vsr_msgs.msg import Generation, GenerationStats
from vsr_msgs_py import topics
from vsr_msgs_py.bag import BagWriter
from vsr_msgs_py.convert import body_to_msg, extras_to_msg, result_to_msg, run_to_msg
from vsr_sim.body import to_text

POP, SAMPLES, D, RUN = 3, 4, 6, "run-a"
CONFIG = RunConfig(task="steps", strategy="best-many", pop=POP, gens=4, evals=SAMPLES, n0=2, seed=7)
RNG = np.random.default_rng(1)
BODIES = {g: [random_body(RNG) for _ in range(POP)] for g in range(3)}
RESULTS = {(g, i): LearningResult(g, i, RNG.random((SAMPLES, D)), RNG.normal(size=SAMPLES))
           for g in range(3) for i in range(POP)}


def write_bag(path, results=RESULTS, copies=(), hashes=None, extras=()):
    """A killed run: generations 0 and 1 complete, one robot of generation 2 learned;
    `copies` are results written again, as a resumed run republishes them. Without
    `extras` (RunConfigs whose RunExtras it holds) it is a bag of before RunExtras."""
    with BagWriter(path) as bag:
        kinds = ((topics.RUN, "Run"), (topics.GENERATION, "Generation"), (topics.RESULTS, "LearningResult"),
                 (topics.GENERATION_STATS, "GenerationStats")) + ((topics.RUN_EXTRAS, "RunExtras"),) * bool(extras)
        for topic, kind in kinds:
            bag.add_topic(topic, f"vsr_msgs/msg/{kind}", hash_string=(hashes or {}).get(topic))
        time = iter(range(1, 10**6))
        write = lambda topic, msg: bag.write(topic, serialize_message(msg), next(time))   # noqa: E731
        write(topics.RUN, run_to_msg(RUN, CONFIG))
        for config in extras:
            write(topics.RUN_EXTRAS, extras_to_msg(RUN, config))
        for g in range(3):
            write(topics.GENERATION, Generation(run=RUN, generation=g, bodies=[body_to_msg(b) for b in BODIES[g]],
                                                parents=[-1] * POP))
            for i in range(POP if g < 2 else 1):
                write(topics.RESULTS, result_to_msg(results[g, i], RUN, teachers=[i]))
            if g < 2:
                write(topics.GENERATION_STATS, GenerationStats(run=RUN, generation=g, best_q=1.0, best_robot=0))
        for key in copies:
            write(topics.RESULTS, result_to_msg(results[key], RUN, teachers=[key[1]]))
    return path


def same(a, b):
    return np.array_equal(a.X, b.X) and np.array_equal(a.q, b.q)


def brain_alone(kept, full):
    """`kept` holds the brain of `full` and its q, and no other sample."""
    return (np.array_equal(kept.brain, full.brain) and np.array_equal(kept.q, full.q)
            and kept.X.shape == full.X.shape and len(np.unique(kept.X, axis=0)) == 1)


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    return write_bag(tmp_path_factory.mktemp("runlog") / "bag")


def test_every_reader_sees_the_same_run(bag):
    for kept in ("none", "brains", "resume", "all"):
        log = read_run(bag, results=kept)
        assert log.config == CONFIG and log.last_complete() == 1 and not log.finished
        assert log.learned == set(RESULTS) - {(2, 1), (2, 2)}
        assert all(np.array_equal(a, b) for a, b in zip(log.bodies[2], BODIES[2]))


def test_what_each_reader_keeps_of_the_samples(bag):
    assert read_run(bag, results="none").results == {}
    everything = read_run(bag, results="all")
    assert all(same(everything.results[key], RESULTS[key]) for key in everything.learned)
    assert everything.teachers[1, 2] == [2]
    brains = read_run(bag, results="brains")
    assert all(brain_alone(brains.results[key], RESULTS[key]) for key in brains.learned)
    # A resumed run inherits from the last complete generation (1) and goes on in the next.
    resume = read_run(bag, results="resume")
    for key in resume.learned:
        assert (same if key[0] >= 1 else brain_alone)(resume.results[key], RESULTS[key]), key


def test_a_copy_counts_once_and_a_different_one_is_an_error(tmp_path):
    log = read_run(write_bag(tmp_path / "copies", copies=[(1, 0), (2, 0)]), results="resume")
    assert len(log.results) == 7 and same(log.results[2, 0], RESULTS[2, 0])
    other = dict(RESULTS)
    other[0, 0] = LearningResult(0, 0, RESULTS[0, 0].X, RESULTS[0, 0].q + 1)
    with BagWriter(tmp_path / "copies", append=True) as more:
        more.add_topic(topics.RESULTS, "vsr_msgs/msg/LearningResult")
        more.write(topics.RESULTS, serialize_message(result_to_msg(other[0, 0], RUN)), 10**7)
    for kept in ("brains", "resume", "all"):
        with pytest.raises(ValueError, match="two different results of robot 0 of generation 0"):
            read_runs(tmp_path / "copies", results=kept)
    with pytest.raises(ValueError, match="results must be one of none, brains, resume, all"):
        read_runs(tmp_path / "copies", results="some")


def test_a_bag_of_another_interface_version_is_named(tmp_path):
    bag = write_bag(tmp_path / "old", hashes={topics.RESULTS: "RIHS01_" + "0" * 64})
    with pytest.raises(ValueError, match="/vsr/results was recorded as a vsr_msgs/msg/LearningResult of another "
                                         "definition than the installed one"):
        read_runs(bag, results="none")


def test_the_best_robot_is_of_a_complete_generation(tmp_path):
    bag = write_bag(tmp_path / "bag")
    with BagWriter(bag, append=True) as more:          # figures of generation 2, whose robots are not all in
        more.add_topic(topics.GENERATION_STATS, "vsr_msgs/msg/GenerationStats")
        more.write(topics.GENERATION_STATS, serialize_message(
            GenerationStats(run=RUN, generation=2, best_q=9.0, best_robot=0)), 10**7)
    log = read_run(bag, results="brains")
    assert log.best == (0, 0)                         # q 1.0 in generations 0 and 1: the first
    assert log.robot(log.best[0], 0)[1].generation == 0   # vsr-replay robot --best can take it


def test_the_extra_settings_complete_the_run_and_a_bag_without_them_is_of_evolved_bodies(tmp_path, bag):
    assert read_run(bag, results="none").config == CONFIG            # recorded before RunExtras: the defaults
    fixed = RunConfig(**CONFIG.as_dict() | {"teacher_samples": 3, "bodies": " ".join(to_text(b) for b in BODIES[0])})
    assert read_run(write_bag(tmp_path / "fixed", extras=[fixed, fixed]), results="none").config == fixed
    other = RunConfig(**fixed.as_dict() | {"teacher_samples": 2})
    with pytest.raises(ValueError, match="two different extra settings of run run-a"):
        read_run(write_bag(tmp_path / "other", extras=[fixed, other]), results="none")
