"""The runs a bag holds, rebuilt from its messages alone.

A bag of the system (vsr-recorder) holds, per run id: the run's settings (/vsr/run, and
/vsr/run_extras and /vsr/run_rules in bags recorded since each came: without them, the
rules before them, LEGACY_RULES), every generation's bodies (/vsr/generation), every
learned robot with all its samples (/vsr/results) and which of its episodes reported
instability (/vsr/unstable, since 2026-12-20), and every finished generation's figures
(/vsr/generation_stats). A
resumed run republishes what it had: a copy counts once, and a copy that differs from
the first in what the reader keeps of it is an error, since a run's messages are
decided by its seed.

The samples are most of a bag (a paper-size run: 10,000 robots of 50 samples of 321
parameters, 1.3 GB), so a reader keeps only what it needs of them: nothing ("none":
which robots were learned), every robot's brain ("brains"), the brains and all samples
from the last complete generation on, which a resumed run inherits from ("resume"), or
everything ("all").
"""
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from rclpy.serialization import deserialize_message

from vsr_evolution.core.profiles import LEGACY_RULES
from vsr_evolution.core.run import GenerationStats, RunConfig
from vsr_learner.job import LearningResult
from vsr_msgs.msg import (
    Generation,
    GenerationStats as StatsMsg,
    LearningResult as ResultMsg,
    Run,
    RunExtras,
    RunRules,
    UnstableEpisodes,
)
from vsr_msgs_py import topics
from vsr_msgs_py.bag import check, messages, type_hash
from vsr_msgs_py.cdr import leading_fields
from vsr_msgs_py.convert import body_from_msg, result_fields, run_fields, unstable_of

TYPES = {topics.RUN: Run, topics.RUN_EXTRAS: RunExtras, topics.RUN_RULES: RunRules, topics.GENERATION: Generation,
         topics.RESULTS: ResultMsg, topics.UNSTABLE: UnstableEpisodes, topics.GENERATION_STATS: StatsMsg}
KEPT = ("none", "brains", "resume", "all")       # what a reader keeps of the results
SETTINGS = {topics.RUN_EXTRAS: ("extra settings", RunExtras, {}),       # topic: (what, type, values without it)
            topics.RUN_RULES: ("rules", RunRules, LEGACY_RULES)}


@dataclass
class RunLog:
    run: str
    config: RunConfig
    bodies: dict = field(default_factory=dict)       # generation -> list of 5 x 5 bodies
    learned: set = field(default_factory=set)        # (generation, robot) of every result
    results: dict = field(default_factory=dict)      # (generation, robot) -> LearningResult, as kept
    teachers: dict = field(default_factory=dict)     # (generation, robot) -> teacher indices
    unstable: dict = field(default_factory=dict)     # (generation, robot) -> its unstable samples, where recorded
    flagged: bool = False                            # recorded with /vsr/run_rules, so with /vsr/unstable

    def unstable_in(self, generation: int) -> int | None:
        """The episodes of a complete generation that reported instability (None if the bag
        does not say for all its robots: recorded, or begun, before /vsr/unstable)."""
        flags = [self.unstable.get((generation, robot)) for robot in range(self.config.pop)]
        return None if None in flags else sum(map(len, flags))
    stats: dict = field(default_factory=dict)        # generation -> GenerationStats

    def complete(self, generation: int) -> bool:
        """Every robot of the generation learned, and its figures recorded."""
        return generation in self.stats and all((generation, i) in self.learned for i in range(self.config.pop))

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
        """(generation, robot) of the run's q* over its complete generations (the first
        generation reaching it)."""
        if self.last_complete() < 0:
            raise ValueError(f"run {self.run} has no complete generation in the bag")
        best = max((self.stats[g] for g in range(self.last_complete() + 1)), key=lambda s: (s.best_q, -s.generation))
        return best.generation, best.best_robot


def _keep(table: dict, key, value, same, what: str) -> None:
    if key not in table:
        table[key] = value
    elif not same(table[key], value):
        raise ValueError(f"the bag holds two different {what}")


def _same_result(a: LearningResult, b: LearningResult) -> bool:
    return np.array_equal(a.X, b.X) and np.array_equal(a.q, b.q)


def brain_only(result: LearningResult) -> LearningResult:
    """The result with its brain alone: X is that one row, broadcast (no copy) to the
    samples' shape, so q, fitness, brain and the number of episodes stay the bag's."""
    return replace(result, X=np.broadcast_to(result.brain.copy(), result.X.shape))


def _store(log: RunLog, msg: ResultMsg, brain: bool) -> None:
    key = (msg.generation, msg.robot)
    result = LearningResult(**result_fields(msg))
    _keep(log.results, key, brain_only(result) if brain else result, _same_result,
          f"results of robot {msg.robot} of generation {msg.generation}")
    log.teachers.setdefault(key, list(msg.teachers))


def read_runs(bag: Path, results: str = "all") -> dict[str, RunLog]:
    """Every run of a bag by run id, with what `results` (one of KEPT) says of its
    results; ValueError if the bag is not readable or not a run's."""
    if results not in KEPT:
        raise ValueError(f"results must be one of {', '.join(KEPT)}, got {results!r}")
    info = check(bag)
    if topics.RUN not in info.topics:
        raise ValueError(f"{bag}: no {topics.RUN} topic, so not a bag of a vsr run (topics: "
                         f"{', '.join(sorted(info.topics)) or 'none'})")
    for topic in TYPES.keys() & info.topics.keys():   # decoded with the installed types: the same ones?
        kind, recorded = info.topics[topic][0], info.hashes[topic]
        if recorded and (installed := type_hash(kind)) and recorded != installed:
            raise ValueError(f"{bag}: {topic} was recorded as a {kind} of another definition than the installed "
                             f"one (type hash {recorded}, installed {installed}); rosbags' AnyReader decodes it "
                             f"from the bag's own schemas, or install the vsr_msgs it was recorded with")
    runs: dict[str, RunLog] = {}
    for _, _, data, _ in messages(bag, topics=[topics.RUN]):       # the settings first, then the rest streamed
        msg = deserialize_message(data, Run)
        _keep(runs, msg.run, RunLog(msg.run, RunConfig(**run_fields(msg))), lambda a, b: a.config == b.config,
              f"settings of run {msg.run}")
    given: dict = {topic: {} for topic in SETTINGS}          # the settings Run lacks, where recorded
    for topic, (what, kind, without) in SETTINGS.items():
        for _, _, data, _ in messages(bag, topics=[topic]):
            msg = deserialize_message(data, kind)
            if msg.run not in runs:
                raise ValueError(f"{bag}: {what} of run {msg.run!r} on {topic}, but not on {topics.RUN}")
            _keep(given[topic], msg.run, run_fields(msg), lambda a, b: a == b, f"{what} of run {msg.run}")
        for run_id, log in runs.items():
            log.config = replace(log.config, **given[topic].get(run_id, without))
            log.flagged |= topic == topics.RUN_RULES and run_id in given[topic]   # with /vsr/unstable too
    for topic, _, data, _ in messages(bag, topics=[topics.GENERATION, topics.GENERATION_STATS, topics.RESULTS,
                                                   topics.UNSTABLE]):
        run_id, *numbers = leading_fields(data, 2 if topic == topics.RESULTS else 0)
        log = runs.get(run_id)
        if log is None:
            raise ValueError(f"{bag}: messages of run {run_id!r}, whose settings are not in the bag")
        if topic == topics.RESULTS:
            log.learned.add(tuple(numbers))
            if results in ("brains", "all"):
                _store(log, deserialize_message(data, ResultMsg), brain=results == "brains")
            continue
        msg = deserialize_message(data, TYPES[topic])
        if topic == topics.UNSTABLE:
            _keep(log.unstable, (msg.generation, msg.robot), unstable_of(msg, log.config.evals), lambda a, b: a == b,
                  f"unstable episodes of robot {msg.robot} of generation {msg.generation}")
        elif topic == topics.GENERATION:
            bodies = [body_from_msg(b) for b in msg.bodies]
            _keep(log.bodies, msg.generation, bodies, lambda a, b: all(map(np.array_equal, a, b)),
                  f"bodies of generation {msg.generation}")
        else:
            stats = GenerationStats(**run_fields(msg))
            _keep(log.stats, msg.generation, stats, lambda a, b: a == b, f"figures of generation {msg.generation}")
    for log in runs.values():
        missing = sorted(set(log.stats) - set(log.bodies))
        if missing:
            raise ValueError(f"{bag}: run {log.run} has figures but no bodies of generations {missing}")
        if log.flagged:     # a result of the last complete generation or later without its flags (the
            last = log.last_complete()          # recorder killed between the two) counts as not learned;
            for key in [k for k in log.learned - log.unstable.keys() if k[0] >= last]:
                log.learned.discard(key)        # earlier ones are of a run begun before /vsr/unstable
                log.results.pop(key, None)
    if results == "resume":                      # now that the last complete generations are known
        last = {run_id: log.last_complete() for run_id, log in runs.items()}
        for _, _, data, _ in messages(bag, topics=[topics.RESULTS]):
            run_id, generation, robot = leading_fields(data, 2)
            if (generation, robot) in runs[run_id].learned:
                _store(runs[run_id], deserialize_message(data, ResultMsg), brain=generation < last[run_id])
    for log in runs.values():
        for key, result in log.results.items():
            log.results[key] = replace(result, unstable=log.unstable.get(key))
    return runs


def read_run(bag: Path, run: str | None = None, results: str = "all") -> RunLog:
    """The one run of a bag (or the run `run` of a bag with several)."""
    runs = read_runs(bag, results)
    if run is not None:
        if run not in runs:
            raise ValueError(f"{bag} has no run {run!r}; it has {', '.join(runs)}")
        return runs[run]
    if len(runs) != 1:
        raise ValueError(f"{bag} holds {len(runs)} runs ({', '.join(runs) or 'none'}); name one with --run")
    return next(iter(runs.values()))
