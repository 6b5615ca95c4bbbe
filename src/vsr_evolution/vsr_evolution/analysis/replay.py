"""One recorded robot again, from its run's bag alone: its body and learned brain rebuilt,
its best episode run again in Evolution Gym (and drawn), its q checked bit for bit."""
from dataclasses import dataclass
from pathlib import Path

from vsr_evolution.core.runlog import read_run
from vsr_learner.job import LearningJob, episode_task
from vsr_sim.episode import Arena


@dataclass(frozen=True)
class Replayed:
    run: str
    generation: int
    rank: int
    robot: int
    task: str
    recorded_q: float
    q: float
    drawn: dict | None                # vsr_sim.render's account of the drawing, if one was asked for


def replayed_robot(bag: Path, run: str | None, generation: int | None, rank: int, best: bool,
                   render: Path | None) -> Replayed:
    """The robot of `generation` and `rank` (or with `best`, the one of q*) replayed; ValueError
    if neither is said or the bag has no such robot."""
    log = read_run(bag, run, results="brains")
    if best:                                   # the robot of q*: the best of its generation
        generation, rank = log.best[0], 0
    elif generation is None:
        raise ValueError("say which robot: --generation G [--rank K], or --best")
    body, result = log.robot(generation, rank)
    config = log.config
    job = LearningJob(generation, result.robot, body, config.make_task(generation), seed=config.seed,
                      catch_per_episode=config.catch_per_episode)
    task = episode_task(job, result.best_index)
    trace = [] if render else None
    q = Arena(body, task).run(result.brain, trace)
    drawn = None
    if render:
        from vsr_sim.render import render as draw
        drawn = draw(body, task, trace, render)
    return Replayed(log.run, generation, rank, result.robot, task.name, result.fitness, q, drawn)
