"""The evolution loop (SPEC.md, Evolution), written against an `evaluate(jobs)` callback.

The loop makes each generation's learning jobs (bodies, and the samples their strategy
inherits), hands them to `evaluate`, and breeds the next generation from the results.
Whoever evaluates (this process, a process pool, the distributed system) must return one
result per job; the results do not depend on who computed them, so neither does the run.
"""
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from vsr_evolution.core.genotype import diversity, mutate_theta, random_body
from vsr_evolution.core.profiles import Profile, profile
from vsr_learner.archive import Archive
from vsr_learner.bo import BOSettings
from vsr_learner.job import LearningJob, LearningResult
from vsr_learner.strategies import SIMILAR_TIES, SOCIAL, Teacher, check_strategy
from vsr_sim.body import parse as parse_body, to_text
from vsr_sim.seeding import stream
from vsr_sim.tasks import ON_INSTABILITY, make_task


@dataclass(frozen=True)
class RunConfig:
    """Everything that decides a run; the defaults are the paper's."""
    task: str = "simple"
    strategy: str = "best-many"
    pop: int = 200
    gens: int = 50
    evals: int = 50              # n_final: evaluated samples per body
    n0: int = 8                  # inherited samples (or random ones in generation 0)
    seed: int = 0
    tournament: int = 4
    il_sigma: float = 0.1        # mutation of the individual learner's theta
    distance_inputs_always: bool = False   # the 321-parameter brain on every task
    catch_per_episode: bool = False        # Catch offsets per episode instead of per generation
    # Fixed bodies (vsr_sim.body text, space-separated): robot i is always body i and no
    # GA runs; a social strategy then learns by IL in generation 0, and from generation 1
    # on from the previous one, each body its own parent (vsr-campaign's later stages).
    bodies: str = ""
    teacher_samples: int = 0               # teachers give from their first ones only (0: all)
    # The rules where the paper is silent or differs from its authors' code (docs/method.md;
    # a bag without vsr_msgs/RunRules holds a run of paper, stop and index).
    profile: str = "paper"                 # core/profiles.py: paper or authors
    on_instability: str = "go-on"          # an episode goes on past an unstable step, or stops there
    similar_ties: str = "fitness"          # Similar-*: ties in dissimilarity to the fitter, or the lower index

    def __post_init__(self):
        errors = self.errors()
        if errors:
            raise ValueError("\n".join(errors))
        if self.bodies:           # one text per body set: the same bodies, the same config
            object.__setattr__(self, "bodies", " ".join(to_text(b) for b in self.fixed_bodies()))

    def errors(self) -> list[str]:
        """Every setting that is wrong, each with what it must be (all of them, so a user
        mends a command line once); a setting that depends on a wrong one is not judged."""
        errors, wrong = [], set()
        for check, value in ((check_strategy, self.strategy), (profile, self.profile),
                             (lambda task: make_task(task, self.distance_inputs_always, offset=(0, 0)), self.task)):
            try:
                check(value)
            except ValueError as error:
                errors.append(str(error))
                wrong.add(check)
        if self.on_instability not in ON_INSTABILITY:
            errors.append(f"on_instability must be one of {', '.join(ON_INSTABILITY)}, got {self.on_instability!r}")
        if self.similar_ties not in SIMILAR_TIES:
            errors.append(f"similar_ties must be one of {', '.join(SIMILAR_TIES)}, got {self.similar_ties!r}")
        for name in ("pop", "gens", "evals", "n0", "tournament", "seed", "teacher_samples"):
            value, least = getattr(self, name), 0 if name in ("seed", "teacher_samples") else 1
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                wrong.add(name)
                if name != "teacher_samples":
                    errors.append(f"{name} must be a {'positive' if least else 'non-negative'} integer, "
                                  f"got {value!r}")
        if not self.il_sigma >= 0:
            errors.append(f"il_sigma must be >= 0, got {self.il_sigma!r}")
        if not wrong & {"n0", "evals"}:
            if self.n0 > self.evals:
                errors.append(f"n0 must be at most evals, the samples of a body: got n0 {self.n0}, "
                              f"evals {self.evals}")
            if not (self.teacher_samples == 0 or self.n0 <= self.teacher_samples <= self.evals) \
                    or "teacher_samples" in wrong:
                errors.append(f"teacher_samples must be 0 (all) or in n0..evals = {self.n0}..{self.evals}, "
                              f"got {self.teacher_samples!r}")
        if self.bodies:
            try:
                bodies = self.fixed_bodies()
            except ValueError as error:
                errors.append(str(error))
            else:
                errors += self._fixed_errors(len(bodies)) if not wrong & {"pop", "gens", check_strategy} else []
        return errors

    def _fixed_errors(self, bodies: int) -> list[str]:
        errors = [] if self.pop == bodies else [f"pop must be the number of fixed bodies, {bodies}; got {self.pop}"]
        if self.strategy in SOCIAL and self.gens < 2:
            errors.append(f"fixed bodies with {self.strategy} need gens >= 2 (generation 0 learns by IL, "
                          f"the next ones from it); got {self.gens}")
        if self.strategy not in SOCIAL and self.gens != 1:
            errors.append(f"fixed bodies with {self.strategy} learn once: gens must be 1, got {self.gens}")
        return errors

    def fixed_bodies(self) -> list[np.ndarray]:
        """The fixed bodies; [] when the GA evolves them. ValueError naming a bad one."""
        return [parse_body(text) for text in self.bodies.split()]

    def strategy_of(self, generation: int) -> str:
        """The strategy of a generation's jobs: a fixed-body social run's first learns by IL."""
        fixed_il = bool(self.bodies) and generation == 0 and self.strategy in SOCIAL
        return "individual" if fixed_il else self.strategy

    def rules(self) -> Profile:
        """The run's method profile; ValueError for an unknown one."""
        return profile(self.profile)

    def bo_settings(self, generation: int) -> BOSettings:
        """BO's budget for a generation's jobs: n0 random samples before BO in generation 0
        (the authors' profile: 1), and n0 inherited ones after it."""
        first = self.rules().first_random if generation == 0 else None
        return BOSettings(n_final=self.evals, n_0=min(self.n0, first) if first else self.n0)

    def make_task(self, generation: int = 0):
        """The task of one generation (Catch draws its package offsets per generation)."""
        return make_task(self.task, self.distance_inputs_always, stream(self.seed, generation, "task"),
                         on_instability=self.on_instability, voxel_area=self.rules().voxel_area)

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Member:
    """A genotype of the population: a body, and for individual learning its theta."""
    body: np.ndarray
    theta: np.ndarray | None = None
    parent: int | None = None        # index in the previous generation


@dataclass(frozen=True)
class GenerationStats:
    generation: int
    best_q: float
    median_q: float
    diversity: float
    episodes: int                    # episodes of the run so far
    best_robot: int                  # index of the best robot (the first, if tied)
    # The generation's episodes that reported instability; None when a result's flags are
    # not known (a bag recorded before vsr_msgs/UnstableEpisodes). Not among the figures a
    # bag's GenerationStats must repeat.
    unstable: int | None = field(default=None, compare=False)


@dataclass
class RunResult:
    config: RunConfig
    generations: list = field(default_factory=list)   # GenerationStats per generation
    best: LearningResult | None = None                 # the robot that reached q*
    best_body: np.ndarray | None = None

    @property
    def q_star(self) -> float:
        return self.best.fitness

    @property
    def unstable(self) -> int | None:
        """The run's episodes that reported instability (None if not known for all)."""
        counts = [g.unstable for g in self.generations]
        return None if None in counts else sum(counts)


Evaluate = Callable[[list[LearningJob]], list[LearningResult]]


def evolve(config: RunConfig, evaluate: Evaluate,
           report: Callable[[GenerationStats], None] = lambda stats: None) -> RunResult:
    """Run the whole evolution; `report` is told of every finished generation."""
    d = config.make_task().parameter_count
    fixed = config.fixed_bodies()
    population = [_fixed(config, i, b, d) for i, b in enumerate(fixed)] if fixed else \
        [_newborn(config, i, d) for i in range(config.pop)]
    run = RunResult(config)
    episodes = 0
    archive = Archive()
    for generation in range(config.gens):
        archive.open_generation(generation, config.pop)
        jobs = [_job(config, generation, i, member, archive) for i, member in enumerate(population)]
        results = _in_order(evaluate(jobs), jobs)
        episodes += sum(len(r.q) for r in results)
        fitness = np.array([r.fitness for r in results])
        champion = int(np.argmax(fitness))
        unstable = None if any(r.unstable is None for r in results) else sum(len(r.unstable) for r in results)
        stats = GenerationStats(generation, float(fitness.max()), float(np.median(fitness)),
                                diversity([m.body for m in population]), episodes, champion, unstable)
        run.generations.append(stats)
        if run.best is None or fitness[champion] > run.best.fitness:
            run.best, run.best_body = results[champion], population[champion].body
        report(stats)
        for member, result in zip(population, results):
            archive.add(generation, Teacher(result.robot, member.body, result.X, result.q))
        archive.drop_before(generation)
        if generation + 1 < config.gens:
            population = [Member(m.body, None, i) for i, m in enumerate(population)] if fixed else \
                [_offspring(config, generation + 1, i, population, fitness) for i in range(config.pop)]
    return run


def _newborn(config: RunConfig, robot: int, d: int) -> Member:
    rng = stream(config.seed, 0, robot, "birth")
    body = random_body(rng, config.rules().random_body_from_actuator)
    return Member(body, rng.random(d) if config.strategy == "individual" else None)


def _fixed(config: RunConfig, robot: int, body: np.ndarray, d: int) -> Member:
    """A fixed body; one that learns by IL starts from a theta drawn from its own stream."""
    learns_by_il = config.strategy_of(0) == "individual"
    return Member(body, stream(config.seed, 0, robot, "theta").random(d) if learns_by_il else None)


def _offspring(config: RunConfig, generation: int, robot: int, population: list[Member],
               fitness: np.ndarray) -> Member:
    """Tournament of `config.tournament` distinct robots (ties to the lower index), or
    under the authors' profile of as many draws with replacement (ties to the first
    drawn), then mutation."""
    rules = config.rules()
    rng = stream(config.seed, generation, robot, "offspring")
    if rules.tournament_with_replacement:
        contestants = rng.choice(len(population), size=config.tournament, replace=True)
    else:
        contestants = np.sort(rng.choice(len(population), size=min(config.tournament, len(population)),
                                         replace=False))
    parent = int(contestants[np.argmax(fitness[contestants])])
    theta = population[parent].theta
    if theta is not None:
        theta = mutate_theta(theta, config.il_sigma, rng)
    return Member(rules.mutate(population[parent].body, rng), theta, parent)


def _job(config: RunConfig, generation: int, robot: int, member: Member,
         archive: Archive) -> LearningJob:
    initial, chosen = (), ()
    strategy = config.strategy_of(generation)
    if strategy == "individual":
        initial = (member.theta,)
    elif strategy in SOCIAL and generation > 0:
        chosen, samples = archive.initial_samples(config.seed, strategy, generation, robot, member.body,
                                                  member.parent, config.n0, config.teacher_samples,
                                                  config.similar_ties)
        initial = tuple(samples)
    return LearningJob(generation, robot, member.body, config.make_task(generation), initial,
                       tuple(chosen), strategy != "no-bo", config.seed, config.bo_settings(generation),
                       config.catch_per_episode, strategy, member.parent, config.teacher_samples,
                       config.similar_ties)


def _in_order(results: list[LearningResult], jobs: list[LearningJob]) -> list[LearningResult]:
    """The results sorted like the jobs; ValueError if one is missing or extra."""
    by_robot = {(r.generation, r.robot): r for r in results}
    expected = [(j.generation, j.robot) for j in jobs]
    if len(results) != len(jobs) or set(by_robot) != set(expected):
        raise ValueError(f"evaluate returned results for {sorted(by_robot)}, expected {expected}")
    return [by_robot[key] for key in expected]
