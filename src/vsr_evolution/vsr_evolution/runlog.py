"""The runs a bag holds, rebuilt from its messages alone.

A bag of the system (vsr-recorder) holds, per run id: the run's settings (/vsr/run),
every generation's bodies (/vsr/generation), every learned robot with all its samples
(/vsr/results) and every finished generation's figures (/vsr/generation_stats). A
resumed run republishes what it had: a copy counts once, and a copy that differs from
the first is an error, since a run's messages are decided by its seed.
"""
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rclpy.serialization import deserialize_message

from vsr_evolution.run import GenerationStats, RunConfig
from vsr_learner.job import LearningResult
from vsr_msgs.msg import Generation, GenerationStats as StatsMsg, LearningResult as ResultMsg, Run
from vsr_msgs_py import topics
from vsr_msgs_py.bag import check, messages
from vsr_msgs_py.convert import body_from_msg, result_fields, run_fields

TYPES = {topics.RUN: Run, topics.GENERATION: Generation, topics.RESULTS: ResultMsg,
         topics.GENERATION_STATS: StatsMsg}


@dataclass
class RunLog:
    run: str
    config: RunConfig
    bodies: dict = field(default_factory=dict)       # generation -> list of 5 x 5 bodies
    results: dict = field(default_factory=dict)      # (generation, robot) -> LearningResult
    teachers: dict = field(default_factory=dict)     # (generation, robot) -> teacher indices
    stats: dict = field(default_factory=dict)        # generation -> GenerationStats

    def complete(self, generation: int) -> bool:
        """Every robot of the generation learned, and its figures recorded."""
        return generation in self.stats and all((generation, i) in self.results for i in range(self.config.pop))

    def last_complete(self) -> int:
        """The last generation before which all are complete; -1 if none is."""
        generation = -1
        while self.complete(generation + 1):
            generation += 1
        return generation

    @property
    def finished(self) -> bool:
        return self.last_complete() + 1 == self.config.gens

    def robot(self, generation: int, rank: int) -> tuple[np.ndarray, LearningResult]:
        """(body, result) of the robot of `rank` (0: the best) in a complete generation."""
        if not self.complete(generation):
            raise ValueError(f"generation {generation} of run {self.run} is not complete in the bag "
                             f"(complete: 0..{self.last_complete()})")
        ranked = sorted(range(self.config.pop), key=lambda i: (-self.results[generation, i].fitness, i))
        if not 0 <= rank < len(ranked):
            raise ValueError(f"rank {rank} is outside 0..{len(ranked) - 1}")
        robot = ranked[rank]
        return self.bodies[generation][robot], self.results[generation, robot]

    @property
    def best(self) -> tuple[int, int]:
        """(generation, robot) of the run's q* so far (the first generation reaching it)."""
        if not self.stats:
            raise ValueError(f"run {self.run} has no finished generation in the bag")
        best = max(self.stats.values(), key=lambda s: (s.best_q, -s.generation))
        return best.generation, best.best_robot


def _keep(table: dict, key, value, same, what: str) -> None:
    if key not in table:
        table[key] = value
    elif not same(table[key], value):
        raise ValueError(f"the bag holds two different {what}")


def _same_result(a: LearningResult, b: LearningResult) -> bool:
    return np.array_equal(a.X, b.X) and np.array_equal(a.q, b.q)


def read_runs(bag: Path, results: bool = True) -> dict[str, RunLog]:
    """Every run of a bag by run id (without their results: only what the rest says);
    ValueError if the bag is not readable or not a run's."""
    info = check(bag)
    if topics.RUN not in info.topics:
        raise ValueError(f"{bag}: no {topics.RUN} topic, so not a bag of a vsr run (topics: "
                         f"{', '.join(sorted(info.topics)) or 'none'})")
    runs: dict[str, RunLog] = {}
    for _, _, data, _ in messages(bag, topics=[topics.RUN]):       # the settings first, then the rest streamed
        msg = deserialize_message(data, Run)
        _keep(runs, msg.run, RunLog(msg.run, RunConfig(**run_fields(msg))), lambda a, b: a.config == b.config,
              f"settings of run {msg.run}")
    wanted = [topics.GENERATION, topics.GENERATION_STATS] + ([topics.RESULTS] if results else [])
    for topic, _, data, _ in messages(bag, topics=wanted):
        msg = deserialize_message(data, TYPES[topic])
        log = runs.get(msg.run)
        if log is None:
            raise ValueError(f"{bag}: messages of run {msg.run!r}, whose settings are not in the bag")
        if topic == topics.GENERATION:
            bodies = [body_from_msg(b) for b in msg.bodies]
            _keep(log.bodies, msg.generation, bodies, lambda a, b: all(map(np.array_equal, a, b)),
                  f"bodies of generation {msg.generation}")
        elif topic == topics.RESULTS:
            key = (msg.generation, msg.robot)
            _keep(log.results, key, LearningResult(**result_fields(msg)), _same_result,
                  f"results of robot {msg.robot} of generation {msg.generation}")
            log.teachers.setdefault(key, list(msg.teachers))
        else:
            stats = GenerationStats(msg.generation, msg.best_q, msg.median_q, msg.diversity, msg.episodes,
                                    msg.best_robot)
            _keep(log.stats, msg.generation, stats, lambda a, b: a == b, f"figures of generation {msg.generation}")
    for log in runs.values():
        missing = sorted(set(log.stats) - set(log.bodies))
        if missing:
            raise ValueError(f"{bag}: run {log.run} has figures but no bodies of generations {missing}")
    return runs


def read_run(bag: Path, run: str | None = None, results: bool = True) -> RunLog:
    """The one run of a bag (or the run `run` of a bag with several)."""
    runs = read_runs(bag, results)
    if run is not None:
        if run not in runs:
            raise ValueError(f"{bag} has no run {run!r}; it has {', '.join(runs)}")
        return runs[run]
    if len(runs) != 1:
        raise ValueError(f"{bag} holds {len(runs)} runs ({', '.join(runs) or 'none'}); name one with --run")
    return next(iter(runs.values()))
