"""The evolution loop (SPEC.md, Evolution) with a stand-in for learning, and determinism
of the real thing: the same seed gives the same run in any order and any process."""
import multiprocessing
from dataclasses import replace

import numpy as np
import pytest

from vsr_evolution.core.genotype import mutate, mutate_voxels
from vsr_evolution.core.run import RunConfig, evolve
from vsr_learner.job import LearningResult, run_job
from vsr_learner.strategies import Teacher, choose
from vsr_sim import body as vbody
from vsr_sim.seeding import stream


class FakeLearning:
    """Unit-test stand-in for BO: evaluates L_0 and random samples on q = sum(x) - voxels."""

    def __init__(self):
        self.generations = []

    def __call__(self, jobs):
        self.generations.append(jobs)
        results = []
        for job in jobs:
            rng = np.random.default_rng([job.generation, job.robot])
            X = list(job.initial) + [rng.random(job.task.parameter_count)
                                     for _ in range(job.settings.n_final - len(job.initial))]
            q = [float(np.sum(x)) - np.count_nonzero(job.body) for x in X]
            results.append(LearningResult(job.generation, job.robot, np.array(X), np.array(q)))
        return results[::-1]          # any order: the loop sorts them


def test_generation_zero_is_random_and_later_generations_inherit():
    config = RunConfig(task="simple", strategy="best-many", pop=10, gens=3, evals=12, seed=7)
    learning = FakeLearning()
    run = evolve(config, learning)
    first, second = learning.generations[0], learning.generations[1]
    assert [j.robot for j in first] == list(range(10))
    assert all(j.initial == () and j.use_bo for j in first)
    assert all(vbody.problem(j.body) is None and 10 <= np.count_nonzero(j.body) <= 20 for j in first)
    results = sorted(learning(first), key=lambda r: r.robot)
    teachers = [Teacher(r.robot, j.body, r.X, r.q) for j, r in zip(first, results)]
    for job in second:
        chosen, samples = choose("best-many", teachers, job.body, None, stream(7, 1, job.robot, "teachers"))
        assert job.teachers == tuple(chosen)
        assert np.array_equal(np.array(job.initial), np.array(samples))
    assert [g.episodes for g in run.generations] == [120, 240, 360]
    assert run.q_star == max(g.best_q for g in run.generations)


def test_offspring_are_tournament_winners_mutated():
    config = RunConfig(task="simple", strategy="parent", pop=12, gens=2, evals=10, seed=3)
    learning = FakeLearning()
    evolve(config, learning)
    parents = {j.robot: j for j in learning.generations[0]}
    fitness = {r.robot: r.fitness for r in learning(learning.generations[0])}
    ranked = sorted(fitness, key=lambda i: -fitness[i])
    for child in learning.generations[1]:
        parent = child.teachers[0]
        assert 1 <= np.count_nonzero(child.body != parents[parent].body) <= 3
        # A winner of 4 distinct contestants is never among the 3 worst.
        assert parent not in ranked[-3:]


def test_the_authors_profile_row_by_row():
    """Generation 0 from one random sample, tournaments with replacement, the voxel-changing
    mutation and the edges' voxel area; the paper profile keeps n0, distinct contestants,
    the cell-changing mutation and the shoelace area."""
    paper = RunConfig(task="simple", strategy="parent", pop=32, gens=2, evals=10, n0=4, tournament=32, seed=3)
    runs = {}
    for config in (paper, replace(paper, profile="authors")):
        learning = FakeLearning()
        evolve(config, learning)
        runs[config.profile] = learning.generations
    for profile, (first, area) in {"paper": (4, "shoelace"), "authors": (1, "edges")}.items():
        zero, one = runs[profile]
        assert {j.settings.n_0 for j in zero} == {first} and {j.settings.n_0 for j in one} == {4}
        assert {j.task.voxel_area for j in zero + one} == {area}
    fitness = {profile: {r.robot: r.fitness for r in FakeLearning()(runs[profile][0])} for profile in runs}
    parents = {profile: [child.teachers[0] for child in runs[profile][1]] for profile in runs}
    assert set(parents["paper"]) == {max(fitness["paper"], key=fitness["paper"].get)}   # all 32 contest
    assert len(set(parents["authors"])) > 1                                            # 32 draws, some twice
    for profile, mutation in (("paper", mutate), ("authors", mutate_voxels)):
        for child in runs[profile][1]:           # the same draws as _offspring's, then the profile's mutation
            rng = stream(3, 1, child.robot, "offspring")
            rng.choice(32, size=32, replace=profile == "authors")
            assert np.array_equal(child.body, mutation(runs[profile][0][child.teachers[0]].body, rng))
    with pytest.raises(ValueError, match="unknown profile 'gecco'; choose one of paper, authors"):
        replace(paper, profile="gecco")


def test_individual_learning_starts_from_an_inherited_theta():
    config = RunConfig(task="steps", strategy="individual", pop=6, gens=2, evals=5, n0=1, seed=1)
    learning = FakeLearning()
    evolve(config, learning)
    first, second = learning.generations
    for job in first + second:
        (theta,) = job.initial
        assert theta.shape == (301,) and theta.min() >= 0 and theta.max() <= 1
        assert job.teachers == ()
    thetas = np.array([j.initial[0] for j in first])
    for job in second:
        distances = np.abs(thetas - job.initial[0]).mean(axis=1)
        assert distances.min() < 0.1 < np.median(distances)   # close to one parent's theta only


def test_no_bo_turns_bo_off():
    learning = FakeLearning()
    evolve(RunConfig(strategy="no-bo", pop=3, gens=2, evals=4, n0=2), learning)
    assert all(not job.use_bo and job.initial == () for jobs in learning.generations for job in jobs)


def test_missing_results_are_an_error():
    with pytest.raises(ValueError, match="expected"):
        evolve(RunConfig(pop=3, gens=1, evals=4, n0=2), lambda jobs: FakeLearning()(jobs)[1:])


BODIES = "00000/33333/30003/30003/40004 00000/00000/33333/33333/33333"


def test_fixed_bodies_learn_by_il_then_each_from_its_own_first_samples():
    """bo-effectiveness' IL and SL: generation 0 of the SL run is the IL run; in
    generation 1 each body takes the best n0 of its first teacher_samples samples."""
    il = RunConfig(task="simple", strategy="individual", pop=2, gens=1, evals=6, n0=2, seed=4, bodies=BODIES)
    sl = RunConfig(task="simple", strategy="parent", pop=2, gens=2, evals=6, n0=2, seed=4, bodies=BODIES,
                   teacher_samples=3)
    il_learning, sl_learning = FakeLearning(), FakeLearning()
    evolve(il, il_learning)
    run = evolve(sl, sl_learning)
    first, second = sl_learning.generations
    assert [vbody.to_text(j.body) for j in first] == [vbody.to_text(j.body) for j in second] == BODIES.split()
    assert [vbody.to_text(run.best_body)] == [b for b in BODIES.split() if b == vbody.to_text(run.best_body)]
    for alone, taught in zip(il_learning.generations[0], first):
        assert (taught.strategy, taught.generation, taught.robot, taught.settings) == \
            ("individual", alone.generation, alone.robot, alone.settings)
        assert np.array_equal(alone.initial[0], taught.initial[0]) and taught.initial[0].shape == (301,)
    results = sorted(sl_learning(first), key=lambda r: r.robot)
    for job, result in zip(second, results):
        assert (job.strategy, job.parent, job.teachers, job.teacher_samples) == ("parent", job.robot, (job.robot,), 3)
        assert np.array_equal(np.array(job.initial), result.X[np.argsort(-result.q[:3], kind="stable")[:2]])
    assert not all(np.array_equal(np.array(job.initial), result.X[np.argsort(-result.q, kind="stable")[:2]])
                   for job, result in zip(second, results))       # the later samples were not offered
    assert [g.episodes for g in run.generations] == [12, 24]


def test_fixed_bodies_without_bo_are_random_samples():
    learning = FakeLearning()
    evolve(RunConfig(strategy="no-bo", pop=2, gens=1, evals=4, n0=2, bodies=BODIES), learning)
    (jobs,) = learning.generations
    assert [(j.use_bo, j.initial, vbody.to_text(j.body)) for j in jobs] == [(False, (), b) for b in BODIES.split()]


@pytest.mark.parametrize("kwargs,message", [
    ({"bodies": BODIES, "pop": 3}, "pop must be the number of fixed bodies, 2; got 3"),
    ({"bodies": BODIES, "pop": 2, "gens": 1}, "fixed bodies with best-many need gens >= 2"),
    ({"bodies": BODIES, "pop": 2, "strategy": "individual", "gens": 2}, "learn once: gens must be 1, got 2"),
    ({"bodies": "00000/33333", "pop": 1, "gens": 1, "strategy": "no-bo"}, "must be 5 rows of 5 digits"),
    ({"teacher_samples": 1, "n0": 2, "evals": 4}, r"teacher_samples must be 0 \(all\) or in n0..evals = 2..4"),
    ({"task": "swim"}, "unknown task"),
    ({"strategy": "best"}, "unknown strategy"),
    ({"n0": 9, "evals": 8}, "n0 must be at most evals, the samples of a body: got n0 9, evals 8"),
    ({"pop": 0}, "pop must be a positive integer"),
    ({"seed": -1}, "seed must be a non-negative integer"),
])
def test_bad_config_is_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RunConfig(**kwargs)


def test_every_bad_setting_is_named_at_once():
    with pytest.raises(ValueError) as raised:
        RunConfig(task="swim", strategy="best", evals=2, tournament=0, bodies="00000/33333", pop=3)
    assert [line.split(" ")[:2] for line in str(raised.value).splitlines()] == [
        ["unknown", "strategy"], ["unknown", "task"], ["tournament", "must"], ["n0", "must"], ["body", "'00000/33333'"]]


SMALL = RunConfig(task="catch", strategy="similar-many", pop=3, gens=2, evals=3, n0=2, seed=11)


def outcome(run):
    return ([(g.best_q, g.median_q, g.diversity, g.episodes) for g in run.generations],
            run.best.X.tobytes(), run.best.q.tobytes(), run.best_body.tobytes())


def evolved_in_reverse():
    """SMALL's outcome with each generation's jobs learned last to first."""
    return outcome(evolve(SMALL, lambda jobs: [run_job(j) for j in jobs[::-1]]))


@pytest.mark.slow
def test_real_run_is_identical_in_reversed_order_and_in_a_process_pool():
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        reversed_order = pool.apply_async(evolved_in_reverse)         # in another process, side by side
        reference = outcome(evolve(SMALL, lambda jobs: [run_job(j) for j in jobs]))
        reversed_order = reversed_order.get(timeout=900)
        pooled = outcome(evolve(SMALL, lambda jobs: pool.map(run_job, jobs)))
    assert reference == reversed_order == pooled


def test_catch_offsets_are_shared_by_a_generation_and_redrawn_for_the_next():
    learning = FakeLearning()
    evolve(RunConfig(task="catch", pop=4, gens=6, evals=3, n0=2, seed=5), learning)
    per_generation = []
    for jobs in learning.generations:
        assert len({job.task.catch_offset for job in jobs}) == 1
        per_generation.append(jobs[0].task.catch_offset)
    assert len(set(per_generation)) > 1


@pytest.mark.slow
def test_catch_offsets_per_episode_follow_the_episode_index():
    from vsr_learner.bo import BOSettings
    from vsr_learner.job import LearningJob
    from vsr_sim.tasks import make_task
    body = vbody.parse("00000/33333/30003/30003/40004")
    x = np.random.default_rng(0).random(321)
    job = LearningJob(0, 0, body, make_task("catch", rng=np.random.default_rng(1)),
                      initial=(x, x), seed=9, settings=BOSettings(n_final=2, n_0=2), catch_per_episode=True)
    first, second = run_job(job).q
    fixed = run_job(LearningJob(0, 0, body, job.task, initial=(x, x), seed=9, settings=job.settings)).q
    assert fixed[0] == fixed[1]                 # one world: the same brain scores the same
    assert first != second                      # a world per episode: the package moved
    assert list(run_job(job).q) == [first, second]
