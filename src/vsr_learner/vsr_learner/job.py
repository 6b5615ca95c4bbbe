"""A learning job: one new body learns its brain by BO (the unit of work of a run).

Jobs and results are plain data, so the same job runs in this process, in a process
pool, or on a learner node, and gives the same result: its random stream is keyed by
(run seed, generation, robot), never by where it runs.
"""
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from vsr_learner.bo import BOSettings, Learning, learn
from vsr_sim.episode import Arena
from vsr_sim.seeding import stream
from vsr_sim.tasks import Task, catch_offset


@dataclass(frozen=True)
class LearningJob:
    generation: int
    robot: int
    body: np.ndarray
    task: Task
    initial: tuple = ()              # L_0: parameter vectors evaluated first
    teachers: tuple = ()             # indices of the robots L_0 came from (previous generation)
    use_bo: bool = True              # False for the No-BO baseline
    seed: int = 0                    # the run seed
    settings: BOSettings = field(default_factory=BOSettings)
    catch_per_episode: bool = False  # new Catch offsets for every episode, not per generation
    strategy: str = "individual"     # how L_0 was (or is to be) chosen
    parent: int | None = None        # index of the parent in the previous generation
    teacher_samples: int = 0         # social learning: teachers give from their first ones (0: all)
    similar_ties: str = "fitness"    # Similar-*: ties in dissimilarity to the fitter, or the lower index


@dataclass(frozen=True)
class LearningResult:
    generation: int
    robot: int
    X: np.ndarray                    # (n_final, d) every evaluated sample, in order
    q: np.ndarray                    # (n_final,) their qualities
    unstable: tuple | None = ()      # the samples whose episode reported instability (None: not known)

    @property
    def best_index(self) -> int:
        return int(np.argmax(self.q))

    @property
    def fitness(self) -> float:
        """The body's fitness: the q of its best sample."""
        return float(self.q[self.best_index])

    @property
    def brain(self) -> np.ndarray:
        """The learned brain: the best sample."""
        return self.X[self.best_index]


def run_job(job: LearningJob, on_episode: Callable[[], None] = lambda: None) -> LearningResult:
    """Learn one body's brain, every episode in this process; `on_episode` is called
    after each (for progress)."""
    arenas, unstable = _arenas(job), []

    def episode(x: np.ndarray) -> float:
        arena = arenas(len(unstable))
        q = arena.run(x)
        unstable.append(bool(arena.unstable))
        on_episode()
        return q
    samples = learn(episode, job_learning(job))
    return LearningResult(job.generation, job.robot, np.array(samples.X), np.array(samples.q),
                          tuple(np.flatnonzero(unstable).tolist()))


def job_learning(job: LearningJob, initial: tuple | None = None) -> Learning:
    """The job's BO run, from `initial` (default: job.initial)."""
    return Learning(job.task.parameter_count, list(job.initial if initial is None else initial),
                    job.settings, stream(job.seed, job.generation, job.robot, "bo"), job.use_bo)


def episode_task(job: LearningJob, index: int) -> Task:
    """The task of the job's episode `index`: the job's, or with Catch offsets per
    episode, offsets keyed by (seed, generation, robot, index)."""
    if not (job.catch_per_episode and job.task.name == "catch"):
        return job.task
    rng = stream(job.seed, job.generation, job.robot, index, "catch")
    return replace(job.task, catch_offset=catch_offset(rng))


def _arenas(job: LearningJob) -> Callable[[int], Arena]:
    """The arena of the job's episode `index`: one simulator reused for all of them, or a
    world per episode when Catch draws offsets per episode."""
    if episode_task(job, 0) is job.task:
        arena = Arena(job.body, job.task)
        return lambda index: arena
    return lambda index: Arena(job.body, episode_task(job, index))
