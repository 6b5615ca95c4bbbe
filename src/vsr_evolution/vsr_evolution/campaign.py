"""A campaign: the paper's experiments as one set of runs (SPEC.md, Experiments of the
paper), read from a YAML file whose every key is checked before anything starts.

Pure: the file's settings, the presets shipped with the package, the runs they make and
the folder of each. vsr-campaign (campaign_cli) runs them on one pool of nodes.

    tasks: [simple, carry]            # any of vsr_sim.tasks.TASKS
    strategies: [no-bo, best-many]    # any of the 9 approaches
    seeds: 5                          # seeds 0..4, or a list of seeds
    budget: {pop: 20, gens: 10, evals: 20, n0: 4}   # any RunConfig field but task, strategy, seed
    stages: [evolution]
    in_flight: 3                      # runs at once on the pool

Runs are ordered seed first, then task, then strategy, so a stopped campaign has the
whole comparison of its first seeds.
"""
import dataclasses
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import yaml

from vsr_evolution.run import RunConfig
from vsr_evolution.settings import DEFAULTS, ros_yaml, typed
from vsr_learner.strategies import STRATEGIES
from vsr_sim.tasks import TASKS

FILE = "campaign.yaml"        # the resolved settings, in the campaign's folder
PRESETS = ("paper", "small", "smoke")
STAGES = ("evolution", "potential", "bo-effectiveness")
BUILT = ("evolution",)        # the stages vsr-campaign runs so far
KEYS = ("tasks", "strategies", "seeds", "budget", "stages", "in_flight")
PER_RUN = ("task", "strategy", "seed")          # RunConfig fields a campaign sets per run
BUDGET = tuple(f.name for f in dataclasses.fields(RunConfig) if f.name not in PER_RUN)


@dataclass(frozen=True)
class Campaign:
    tasks: tuple[str, ...]
    strategies: tuple[str, ...]
    seeds: tuple[int, ...]
    budget: dict
    stages: tuple[str, ...]
    in_flight: int

    def runs(self) -> list["PlannedRun"]:
        """Every run of the campaign, in the order they start."""
        return [PlannedRun(stage, RunConfig(task=task, strategy=strategy, seed=seed, **self.budget))
                for stage in self.stages for seed in self.seeds for task in self.tasks for strategy in self.strategies]

    def as_dict(self) -> dict:
        """The settings as the campaign's folder keeps them (every default written out)."""
        return {"tasks": list(self.tasks), "strategies": list(self.strategies), "seeds": list(self.seeds),
                "budget": dict(self.budget), "stages": list(self.stages), "in_flight": self.in_flight}


@dataclass(frozen=True)
class PlannedRun:
    stage: str
    config: RunConfig

    @property
    def folder(self) -> Path:
        """Its folder in the campaign's: <stage>/<task>/<strategy>/seed<k>."""
        return Path(self.stage, self.config.task, self.config.strategy, f"seed{self.config.seed}")

    @property
    def jobs(self) -> int:
        return self.config.pop * self.config.gens


def parse(values, source: str) -> Campaign:
    """The campaign of a YAML mapping; ValueError naming `source` and what is wrong."""
    def bad(text: str) -> ValueError:
        return ValueError(f"{source}: {text}")
    if not isinstance(values, dict):
        raise bad(f"a campaign is a mapping of {', '.join(KEYS)}; got {type(values).__name__}")
    unknown = sorted(set(values) - set(KEYS), key=str)
    if unknown:
        raise bad(f"unknown key {unknown[0]!r}; a campaign's keys are {', '.join(KEYS)}")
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
    for stage in stages:
        if stage not in BUILT:
            raise bad(f"stage {stage!r} is not built yet; the stages vsr-campaign runs: {', '.join(BUILT)}")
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
    return Campaign(tasks, strategies, tuple(seeds), budget, stages, values["in_flight"])


def _seed(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _count(value) -> bool:
    return _seed(value) and value > 0


def read(path: Path) -> Campaign:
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


def preset(name: str) -> Campaign:
    """A campaign shipped with the package (PRESETS)."""
    if name not in PRESETS:
        raise ValueError(f"no preset {name!r}; the presets are {', '.join(PRESETS)}")
    text = resources.files("vsr_evolution").joinpath("presets", f"{name}.yaml").read_text()
    return parse(ros_yaml(text), f"preset {name}")


def given(what: str) -> Campaign:
    """The campaign a command line names: a preset's name, else a file."""
    return preset(what) if what in PRESETS and not Path(what).exists() else read(Path(what))


def write(campaign: Campaign, folder: Path) -> Path:
    path = Path(folder) / FILE
    path.write_text(yaml.safe_dump(campaign.as_dict(), sort_keys=False))
    return path


def difference(a: Campaign, b: Campaign) -> str:
    """The first setting in which two campaigns differ ('' if none)."""
    for key, value in a.as_dict().items():
        if b.as_dict()[key] != value:
            return f"{key}: {value!r} against {b.as_dict()[key]!r}"
    return ""
