"""A campaign: the paper's experiments as one set of runs (SPEC.md, Experiments of the
paper), read from a YAML file whose every key is checked before anything starts.

Pure: the file's settings, the presets shipped with the package, the runs they make and
the folder of each. vsr-campaign runs them on one pool of nodes.

    tasks: [simple, carry]            # any of vsr_sim.tasks.TASKS
    strategies: [no-bo, best-many]    # any of the 9 approaches
    seeds: 5                          # seeds 0..4, or a list of seeds
    budget: {pop: 20, gens: 10, evals: 20, n0: 4}   # any RunConfig field but task, strategy, seed
    stages: [evolution, potential, bo-effectiveness]
    potential: {evals: 500}           # with the stage: its BO budget
    bo-effectiveness: {evals: 500, bodies: best}    # or a list of bodies ('00000/33333/...')
    in_flight: 3                      # runs at once on the pool

Runs are ordered by stage, then seed, task and strategy, so a stopped campaign has the
whole comparison of its first seeds. The later stages learn on fixed bodies (RunConfig's
`bodies`), the best of evolution runs, each once those runs are finished (SPEC.md,
experiments 3, 4):
- potential: each evolution run's best body re-learns its brain by IL from a random
  start, on its own task and on every other static task, with the stage's budget; one
  run per target task and seed learns all the bodies bound for it (robot i: the best of
  sources[i]), so that the stage is as wide as the evolution's;
- bo-effectiveness: each strategy's best body of a task (over the seeds), or the bodies
  given, learns by No-BO, and by IL (generation 0) then SL (generation 1, each body
  taking the best n0 of the first `evals` samples of its own IL: the budget's evals).
"""
import dataclasses
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import yaml

from vsr_evolution.core.profiles import LEGACY_RULES
from vsr_evolution.core.run import RunConfig
from vsr_evolution.core.settings import DEFAULTS, ros_yaml, typed
from vsr_learner.strategies import STRATEGIES
from vsr_sim.body import parse as parse_body, to_text
from vsr_sim.tasks import STATIC, TASKS

FILE = "campaign.yaml"        # the resolved settings, in the campaign's folder
PRESETS = ("paper", "small", "smoke")
STAGES = ("evolution", "potential", "bo-effectiveness")
LATER = STAGES[1:]            # on the evolution stage's bodies: each has a key of its settings
KEYS = ("tasks", "strategies", "seeds", "budget", "stages", "in_flight")
PER_RUN = ("task", "strategy", "seed", "bodies", "teacher_samples")     # RunConfig fields a campaign sets
BUDGET = tuple(f.name for f in dataclasses.fields(RunConfig) if f.name not in PER_RUN)
BEST = "best"                 # bo-effectiveness' bodies: each strategy's best of the evolution stage
BO_APPROACHES = ("no-bo", "il-sl")      # the folders of bo-effectiveness: No-BO; IL, then SL from it


@dataclass(frozen=True)
class Campaign:
    tasks: tuple[str, ...]
    strategies: tuple[str, ...]
    seeds: tuple[int, ...]
    budget: dict
    stages: tuple[str, ...]
    in_flight: int
    later: dict = dataclasses.field(default_factory=dict)   # a later stage -> its settings

    def runs(self) -> list["PlannedRun"]:
        """Every run of the campaign, in the order they start; a later stage's runs have
        no bodies yet (`sources` says whose best bodies they take: PlannedRun.resolved)."""
        evolution = [PlannedRun("evolution", self._config(task, strategy, seed))
                     for seed in self.seeds for task in self.tasks for strategy in self.strategies]
        evolved = {(r.config.task, r.config.strategy, r.config.seed): r.folder for r in evolution}
        runs = evolution if "evolution" in self.stages else []
        if "potential" in self.stages:
            for seed in self.seeds:
                for target in dict.fromkeys(t for source in self.tasks for t in targets(source)):
                    sources = tuple((evolved[source, strategy, seed],) for source in self.tasks
                                    if target in targets(source) for strategy in self.strategies)
                    config = self._config(target, "individual", seed, len(sources), 1, self.later["potential"])
                    runs.append(PlannedRun("potential", config, sources=sources))
        if "bo-effectiveness" in self.stages:
            settings = self.later["bo-effectiveness"]
            for seed in self.seeds:
                for task in self.tasks:
                    given = settings["bodies"] if settings["bodies"] != BEST else ()
                    sources = () if given else tuple(tuple(evolved[task, strategy, s] for s in self.seeds)
                                                     for strategy in self.strategies)
                    pop = len(given or sources)
                    for approach, strategy, gens, teacher_samples in zip(BO_APPROACHES, ("no-bo", "parent"), (1, 2),
                                                                         (0, self.budget["evals"])):
                        config = self._config(task, strategy, seed, pop, gens, settings, " ".join(given),
                                              teacher_samples)
                        runs.append(PlannedRun("bo-effectiveness", config, approach, sources))
        return runs

    def _config(self, task, strategy, seed, pop=None, gens=None, stage=None, bodies="", teacher_samples=0):
        budget = self.budget | ({"pop": pop, "gens": gens, "evals": stage["evals"]} if stage else {})
        return RunConfig(task=task, strategy=strategy, seed=seed, bodies=bodies, teacher_samples=teacher_samples,
                         **budget)

    @classmethod
    def load(cls, path: Path) -> "Campaign":
        """The campaign of a YAML file; ValueError naming the file and what is wrong."""
        try:
            text = Path(path).read_text()
        except OSError as error:
            raise ValueError(f"cannot read the campaign file {path}: {error.strerror}") from None
        try:
            values = ros_yaml(text)
        except yaml.YAMLError as error:
            raise ValueError(f"{path} is not YAML: {error}") from None
        return parse(values, str(path))

    @classmethod
    def saved(cls, folder: Path) -> "Campaign":
        """The campaign of a folder's FILE. Its budget lists every setting, so one without
        the rules was written before they were settings: it keeps the rules of its time."""
        campaign = cls.load(Path(folder) / FILE)
        written = ros_yaml((Path(folder) / FILE).read_text())["budget"]
        if "on_instability" not in written:
            campaign = dataclasses.replace(campaign, budget=campaign.budget | LEGACY_RULES)
        return campaign

    @classmethod
    def named(cls, what: str) -> "Campaign":
        """The campaign a command line names: a preset's name, else a file."""
        if what in PRESETS and not Path(what).exists():
            return preset(what)
        if not Path(what).exists():
            raise ValueError(f"{what!r} is neither a campaign file nor a preset ({', '.join(PRESETS)})")
        return cls.load(Path(what))

    def save(self, folder: Path) -> Path:
        """Write the settings into the campaign's folder (FILE); its path."""
        path = Path(folder) / FILE
        path.write_text(yaml.safe_dump(self.as_dict(), sort_keys=False))
        return path

    def diff(self, other: "Campaign") -> str:
        """The first setting in which the two campaigns differ ('' if none)."""
        for key, value in self.as_dict().items():
            if other.as_dict()[key] != value:
                return f"{key}: {value!r} against {other.as_dict()[key]!r}"
        return ""

    def as_dict(self) -> dict:
        """The settings as the campaign's folder keeps them (every default written out)."""
        return {"tasks": list(self.tasks), "strategies": list(self.strategies), "seeds": list(self.seeds),
                "budget": dict(self.budget), "stages": list(self.stages), "in_flight": self.in_flight} \
            | {stage: dict(self.later[stage]) for stage in LATER if stage in self.later}


def targets(source: str) -> list[str]:
    """The tasks a body evolved on `source` re-learns on: its own, then the other static ones."""
    return [source] + [task for task in STATIC if task != source]


@dataclass(frozen=True)
class PlannedRun:
    stage: str
    config: RunConfig
    approach: str = ""               # the folder's strategy (bo-effectiveness); default config.strategy
    sources: tuple = ()              # per fixed body (robot): the evolution runs (folders) whose best it is

    @property
    def folder(self) -> Path:
        """Its folder in the campaign's: <stage>/<task>/<strategy>/seed<k>."""
        return Path(self.stage, self.config.task, self.approach or self.config.strategy, f"seed{self.config.seed}")

    @property
    def jobs(self) -> int:
        return self.config.pop * self.config.gens

    def resolved(self, best) -> "PlannedRun":
        """The run with its bodies: `best(folder)` gives (q*, body text) of a finished
        evolution run; each fixed body is the best of its sources (the first of equals)."""
        if not self.sources:
            return self
        bodies = [max((best(folder) for folder in group), key=lambda found: found[0])[1] for group in self.sources]
        return dataclasses.replace(self, config=dataclasses.replace(self.config, bodies=" ".join(bodies)))


def parse(values, source: str) -> Campaign:
    """The campaign of a YAML mapping; ValueError naming `source` and what is wrong."""
    def bad(text: str) -> ValueError:
        return ValueError(f"{source}: {text}")
    if not isinstance(values, dict):
        raise bad(f"a campaign is a mapping of {', '.join(KEYS)}; got {type(values).__name__}")
    unknown = sorted(set(values) - set(KEYS) - set(LATER), key=str)
    if unknown:
        raise bad(f"unknown key {unknown[0]!r}; a campaign's keys are {', '.join(KEYS + LATER)}")
    missing = [key for key in KEYS if key not in values]
    if missing:
        raise bad(f"missing key {missing[0]!r}")

    def names(key: str, known: tuple, one: str) -> tuple:
        given = values[key]
        if not isinstance(given, list) or not given:
            raise bad(f"{key} must be a non-empty list of {', '.join(known)}; got {given!r}")
        for name in given:
            if name not in known:
                raise bad(f"unknown {one} {name!r} in {key}; choose from {', '.join(known)}")
        if len(set(given)) != len(given):
            raise bad(f"{key} names one twice: {given}")
        return tuple(given)
    tasks, strategies = names("tasks", TASKS, "task"), names("strategies", STRATEGIES, "strategy")
    stages = names("stages", STAGES, "stage")
    if stages != tuple(stage for stage in STAGES if stage in stages):
        raise bad(f"stages run in the order {', '.join(STAGES)}; got {', '.join(stages)}")
    seeds = values["seeds"]
    if _count(seeds):
        seeds = list(range(seeds))
    if not isinstance(seeds, list) or not seeds or not all(map(_seed, seeds)) or len(set(seeds)) != len(seeds):
        raise bad(f"seeds must be a number of seeds (0, 1, ...) or a list of distinct seeds >= 0; "
                  f"got {values['seeds']!r}")
    budget = values["budget"]
    if not isinstance(budget, dict):
        raise bad(f"budget must be a mapping of {', '.join(BUDGET)}; got {budget!r}")
    for key in budget:
        if key not in BUDGET:
            raise bad(f"unknown budget key {key!r}"
                      + (" (the campaign sets it per run)" if key in PER_RUN else f"; choose from {', '.join(BUDGET)}"))
    try:
        budget = {name: typed(name, budget.get(name, DEFAULTS[name])) for name in BUDGET}
    except ValueError as error:
        raise bad(f"budget: {error}") from None
    if budget["n0"] > budget["evals"]:
        raise bad(f"budget: n0 = {budget['n0']} is more than evals = {budget['evals']} (the first samples are "
                  f"among the evaluated ones)")
    try:
        RunConfig(task=tasks[0], strategy=strategies[0], seed=seeds[0], **budget)
    except ValueError as error:
        raise bad(f"budget: {error}") from None
    if not _count(values["in_flight"]):
        raise bad(f"in_flight must be a positive integer (runs at once); got {values['in_flight']!r}")
    later = {stage: _stage(stage, values, stages, budget, bad) for stage in LATER if stage in stages}
    for stage in LATER:
        if stage in values and stage not in stages:
            raise bad(f"key {stage!r} gives the settings of a stage not in stages")
    campaign = Campaign(tasks, strategies, tuple(seeds), budget, stages, values["in_flight"], later)
    try:
        campaign.runs()
    except ValueError as error:
        raise bad(str(error)) from None
    return campaign


def _stage(stage: str, values: dict, stages: tuple, budget: dict, bad) -> dict:
    """The checked settings of a later stage: {evals} (bo-effectiveness: and bodies)."""
    keys = ("evals", "bodies") if stage == "bo-effectiveness" else ("evals",)
    settings = values.get(stage)
    if not isinstance(settings, dict) or set(settings) != set(keys):
        raise bad(f"stage {stage} needs the key {stage}: a mapping of {', '.join(keys)}; got {settings!r}")
    if not _count(settings["evals"]) or settings["evals"] < budget["n0"]:
        raise bad(f"{stage}: evals must be an integer >= n0 = {budget['n0']}; got {settings['evals']!r}")
    if stage == "bo-effectiveness":
        if settings["evals"] < budget["evals"]:
            raise bad(f"{stage}: evals = {settings['evals']} is less than the budget's {budget['evals']}, the "
                      f"samples of IL that SL takes its own from")
        bodies = settings["bodies"]
        if bodies == BEST:
            if "evolution" not in stages:
                raise bad(f"{stage}: bodies: {BEST} takes the evolution stage's best bodies; add it to stages "
                          f"or give the bodies")
        elif not isinstance(bodies, list) or not bodies or not all(isinstance(b, str) for b in bodies):
            raise bad(f"{stage}: bodies must be {BEST!r} or a list of bodies like '00000/33333/30003/30003/40004'; "
                      f"got {bodies!r}")
        else:
            try:
                settings = settings | {"bodies": [to_text(parse_body(b)) for b in bodies]}
            except ValueError as error:
                raise bad(f"{stage}: {error}") from None
    if stage == "potential" and "evolution" not in stages:
        raise bad(f"{stage} re-learns the evolution stage's best bodies: add evolution to stages")
    return dict(settings)


def _seed(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _count(value) -> bool:
    return _seed(value) and value > 0


def preset(name: str) -> Campaign:
    """A campaign shipped with the package (PRESETS)."""
    if name not in PRESETS:
        raise ValueError(f"no preset {name!r}; the presets are {', '.join(PRESETS)}")
    text = resources.files("vsr_evolution").joinpath("campaign", "presets", f"{name}.yaml").read_text()
    return parse(ros_yaml(text), f"preset {name}")
