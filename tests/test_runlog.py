"""Runs rebuilt from a bag, keeping of the samples only what the reader needs."""
from dataclasses import replace

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from test_tasks import FOLDING

from vsr_evolution.analysis.replay import replayed_robot
from vsr_evolution.core.genotype import random_body
from vsr_evolution.core.run import RunConfig
from vsr_evolution.core.runlog import read_run, read_runs
from vsr_learner.job import LearningResult
from vsr_msgs.msg import Generation, GenerationStats
from vsr_msgs_py import topics
from vsr_msgs_py.bag import BagWriter
from vsr_msgs_py.convert import body_to_msg, extras_to_msg, result_to_msg, rules_to_msg, run_to_msg, unstable_to_msg
from vsr_sim.body import to_text
from vsr_sim.episode import Arena
from vsr_sim.tasks import make_task

POP, SAMPLES, D, RUN = 3, 4, 6, "run-a"
CONFIG = RunConfig(task="steps", strategy="best-many", pop=POP, gens=4, evals=SAMPLES, n0=2, seed=7)
OLD = replace(CONFIG, on_instability="stop", similar_ties="index")     # a bag of before RunRules holds such a run
RNG = np.random.default_rng(1)
BODIES = {g: [random_body(RNG) for _ in range(POP)] for g in range(3)}
RESULTS = {(g, i): LearningResult(g, i, RNG.random((SAMPLES, D)), RNG.normal(size=SAMPLES))
           for g in range(3) for i in range(POP)}


def write_bag(path, results=RESULTS, copies=(), hashes=None, extras=(), rules=(), unstable=None):
    """A killed run: generations 0 and 1 complete, one robot of generation 2 learned;
    `copies` are results written again, as a resumed run republishes them. Without
    `extras` or `rules` (RunConfigs whose RunExtras or RunRules it holds) it is a bag of
    before each; `unstable` gives the unstable samples of every robot of generation 0."""
    with BagWriter(path) as bag:
        kinds = ((topics.RUN, "Run"), (topics.GENERATION, "Generation"), (topics.RESULTS, "LearningResult"),
                 (topics.GENERATION_STATS, "GenerationStats")) + ((topics.RUN_EXTRAS, "RunExtras"),) * bool(extras) \
            + ((topics.RUN_RULES, "RunRules"),) * bool(rules) \
            + ((topics.UNSTABLE, "UnstableEpisodes"),) * bool(unstable)
        for topic, kind in kinds:
            bag.add_topic(topic, f"vsr_msgs/msg/{kind}", hash_string=(hashes or {}).get(topic))
        time = iter(range(1, 10**6))
        write = lambda topic, msg: bag.write(topic, serialize_message(msg), next(time))   # noqa: E731
        write(topics.RUN, run_to_msg(RUN, CONFIG))
        for config in extras:
            write(topics.RUN_EXTRAS, extras_to_msg(RUN, config))
        for config in rules:
            write(topics.RUN_RULES, rules_to_msg(RUN, config))
        for i in range(POP) if unstable else ():
            write(topics.UNSTABLE, unstable_to_msg(replace(RESULTS[0, i], unstable=unstable), RUN))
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
        assert log.config == OLD and log.last_complete() == 1 and not log.finished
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
    assert read_run(bag, results="none").config == OLD               # recorded before RunExtras: the defaults
    fixed = RunConfig(**OLD.as_dict() | {"teacher_samples": 3, "bodies": " ".join(to_text(b) for b in BODIES[0])})
    assert read_run(write_bag(tmp_path / "fixed", extras=[fixed, fixed]), results="none").config == fixed
    other = RunConfig(**fixed.as_dict() | {"teacher_samples": 2})
    with pytest.raises(ValueError, match="two different extra settings of run run-a"):
        read_run(write_bag(tmp_path / "other", extras=[fixed, other]), results="none")


def test_the_rules_complete_the_run_and_a_bag_without_them_keeps_the_rules_before_them(tmp_path, bag):
    assert (OLD.profile, OLD.on_instability, OLD.similar_ties) == ("paper", "stop", "index")
    assert read_run(bag, results="none").config == OLD
    for config in (CONFIG, replace(CONFIG, profile="authors"), OLD):
        assert read_run(write_bag(tmp_path / config.profile / config.on_instability, rules=[config]),
                        results="none").config == config
    with pytest.raises(ValueError, match="two different rules of run run-a"):
        read_run(write_bag(tmp_path / "other", rules=[CONFIG, OLD]), results="none")


def test_the_unstable_episodes_go_with_their_results_where_the_bag_has_them(tmp_path, bag):
    assert all(r.unstable is None for r in read_run(bag).results.values())      # recorded before: not known
    log = read_run(write_bag(tmp_path / "flagged", unstable=(1, 3)), results="resume")
    assert {key: r.unstable for key, r in log.results.items() if key[0] == 0} == {(0, i): (1, 3) for i in range(POP)}
    assert log.results[1, 0].unstable is None
    # Recorded with its rules, so with /vsr/unstable: a result whose flags are missing (the
    # recorder killed between the two) is taken as not learned, and is learned again.
    log = read_run(write_bag(tmp_path / "killed", rules=[CONFIG], unstable=(2,)), results="resume")
    assert log.learned == {(0, i) for i in range(POP)} and log.last_complete() == 0
    assert all(r.unstable == (2,) for r in log.results.values())
    assert log.unstable_in(0) == POP and read_run(bag, results="none").unstable_in(0) is None


def one_robot_bag(path, config, q, rules: bool):
    """A finished one-robot run of FOLDING whose brain got `q`; with `rules`, its RunRules
    and its unstable episode, as bags record them since."""
    with BagWriter(path) as bag:
        for topic, kind in ((topics.RUN, "Run"), (topics.GENERATION, "Generation"), (topics.RESULTS, "LearningResult"),
                            (topics.GENERATION_STATS, "GenerationStats")) \
                + ((topics.RUN_RULES, "RunRules"), (topics.UNSTABLE, "UnstableEpisodes")) * rules:
            bag.add_topic(topic, f"vsr_msgs/msg/{kind}")
        time = iter(range(1, 100))
        write = lambda topic, msg: bag.write(topic, serialize_message(msg), next(time))   # noqa: E731
        write(topics.RUN, run_to_msg(RUN, config))
        if rules:
            write(topics.RUN_RULES, rules_to_msg(RUN, config))
        write(topics.GENERATION, Generation(run=RUN, generation=0, bodies=[body_to_msg(FOLDING)], parents=[-1]))
        result = LearningResult(0, 0, THETA[None], np.array([q]), unstable=(0,))
        write(topics.RESULTS, result_to_msg(result, RUN))
        if rules:
            write(topics.UNSTABLE, unstable_to_msg(result, RUN))
        write(topics.GENERATION_STATS, GenerationStats(run=RUN, generation=0, best_q=q, best_robot=0))
    return path


THETA = np.random.default_rng(7).random(301)        # FOLDING's unstable brain (tests/test_tasks.py)


def test_a_bag_recorded_before_the_rules_replays_to_its_q(tmp_path):
    config = RunConfig(task="simple", strategy="individual", pop=1, gens=1, evals=1, n0=1)
    stopped = Arena(FOLDING, make_task("simple", on_instability="stop")).run(THETA)
    went_on = Arena(FOLDING, make_task("simple")).run(THETA)
    assert stopped != went_on
    old = replayed_robot(one_robot_bag(tmp_path / "old", config, stopped, rules=False), None, 0, 0, False, None)
    assert old.q == old.recorded_q == stopped
    new = replayed_robot(one_robot_bag(tmp_path / "new", config, went_on, rules=True), None, 0, 0, False, None)
    assert new.q == new.recorded_q == went_on
