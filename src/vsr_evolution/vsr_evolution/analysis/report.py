"""The analysis of recorded runs from their bags alone: of bags given by name, or of a
campaign's folder. It reads the runs' logs, counts each run once, and writes the tables,
figures and summary.md of vsr_evolution.analysis.evolution and, for a campaign, those of
its later stages (vsr_evolution.analysis.stages), then index.html, which shows them with
the best robot of each task and strategy (vsr_evolution.analysis.page). What it leaves
out, or counts though unfinished, it tells `say` a line at a time.
"""
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path

from vsr_evolution.analysis.evolution import RunSummary, analyze
from vsr_evolution.analysis.page import Best, write_page
from vsr_evolution.analysis.stages import Learning, Relearned, bo_effectiveness, potential
from vsr_evolution.campaign.plan import Campaign, PlannedRun
from vsr_evolution.core.runlog import RunLog, read_run, read_runs
from vsr_msgs_py.text import plural

Say = Callable[[str], None]


@dataclass(frozen=True)
class Analysis:
    """What an analysis wrote: the number of runs it counted, its files and their folder."""
    runs: int
    files: list[Path]
    out: Path


def analyze_bags(bags: list[Path], out: Path, *, say: Say) -> Analysis:
    """The analysis of the runs in `bags` into `out`, each run named by its bag's folder; a
    bag that cannot be read, or holds no complete generation, is an error naming it."""
    runs = _run_summaries([(bag, None) for bag in bags], say)
    files = analyze([run for run, _ in runs], out)
    files += write_page(out, files, best_runs(runs), plural(len(runs), "recorded run"))
    return Analysis(len(runs), files, out)


def analyze_campaign(folder: Path, out: Path | None = None, *, say: Say) -> Analysis:
    """The analysis of a campaign's runs into `out` (default: folder/analysis): its evolution
    runs, each named by its run's folder, then its later stages' finished runs. A run whose
    bag is unreadable (killed: vsr-bag recover mends it) or not far enough yet is left out,
    and said so; a campaign file that cannot be read is a ValueError."""
    campaign = Campaign.saved(folder)
    plan = campaign.runs()
    out = out or folder / "analysis"
    runs = _run_summaries(_campaign_bags(folder, plan), say)
    files = analyze([run for run, _ in runs], out)
    more, text = _later_stages(folder, campaign, plan, {r.name: r.q_star for r, _ in runs}, out, say)
    if text:
        with open(out / "summary.md", "a") as summary_file:
            summary_file.write("\n" + text)
    files += more
    files += write_page(out, files, best_runs(runs), f"Campaign {folder.resolve().name}")
    return Analysis(len(runs), files, out)


def best_runs(runs: list[tuple[RunSummary, tuple[Path, str]]]) -> list[Best]:
    """The run of the highest q* of each task and strategy (the first of equals), and where
    its robot is recorded."""
    best: dict[tuple[str, str], Best] = {}
    for run, (bag, run_id) in runs:
        known = best.get((run.task, run.strategy))
        if known is None or run.q_star > known.q_star:
            best[run.task, run.strategy] = Best(run.task, run.strategy, run.name, run.q_star, bag, run_id)
    return [best[key] for key in sorted(best)]


def _campaign_bags(folder: Path, plan: list[PlannedRun]) -> list[tuple[Path, str]]:
    """The bags of a campaign's evolution runs that exist, each named by its run's folder."""
    bags = [(folder / planned.folder / "bag", str(planned.folder)) for planned in plan if planned.stage == "evolution"]
    return [(bag, name) for bag, name in bags if bag.exists()]


def _run_summaries(bags: list[tuple[Path, str | None]], say: Say) -> list[tuple[RunSummary, tuple[Path, str]]]:
    """The runs of `bags` (bag, name: None for a bag asked for by name), each counted once,
    each with its bag and run id."""
    runs, seen = [], set()
    for bag, name in bags:
        try:
            logs = read_runs(bag, results="none")
            if name and not any(log.last_complete() >= 0 for log in logs.values()):
                raise ValueError("no generation is complete")
        except Exception as error:
            if name is None:                     # a bag asked for by name: its error is the answer
                raise
            say(f"{name}: left out ({error})")   # a campaign's run not far enough yet
            continue
        for run_id, log in logs.items():
            if run_id in seen:
                say(f"{bag}: run {run_id} is in an earlier bag too; counted once")
                continue
            seen.add(run_id)
            label = name or (bag.resolve().parent.name if bag.name == "bag" else bag.name)
            label = label if len(logs) == 1 else f"{label}:{run_id[:8]}"
            runs.append((_run_summary(label, log), (bag, run_id)))
            if not log.finished:
                say(f"{label}: unfinished, {log.last_complete() + 1} of {log.config.gens} generations")
    return runs


def _run_summary(name: str, log: RunLog) -> RunSummary:
    """What the analysis needs of a run: its q*, best body and complete generations."""
    last = log.last_complete()
    if last < 0:
        raise ValueError(f"{name}: no generation is complete")
    generation, robot = log.best
    return RunSummary(name, log.config.task, log.config.strategy, log.config.seed, log.stats[generation].best_q,
                      log.bodies[generation][robot],
                      [replace(log.stats[g], unstable=log.unstable_in(g)) for g in range(last + 1)])


def _finished_runs(folder: Path, plan: list[PlannedRun], stage: str, results: str,
                   say: Say) -> Iterator[tuple[PlannedRun, RunLog]]:
    """The finished runs of a later stage of a campaign, one at a time with its bag's log
    (a paper-size stage's samples do not fit in memory at once); the others are said and
    left out."""
    for planned in plan:
        bag = folder / planned.folder / "bag"
        if planned.stage != stage or not bag.exists():
            continue
        try:
            log = read_run(bag, results=results)
            if not log.finished:
                raise ValueError(f"unfinished, {log.last_complete() + 1} of {log.config.gens} generations")
        except Exception as error:
            say(f"{planned.folder}: left out ({error})")
            continue
        yield planned, log


def _later_stages(folder: Path, campaign: Campaign, plan: list[PlannedRun], evolved: dict[str, float], out: Path,
                  say: Say) -> tuple[list[Path], str]:
    """The tables, figures and summary sections of a campaign's later stages; `evolved`
    gives the q* of each evolution run by its folder."""
    source = {p.folder: p.config for p in plan if p.stage == "evolution"}    # robot i's: its sources[i]
    relearned = [Relearned(source[of].task, log.config.task, source[of].strategy, log.config.seed,
                           log.results[0, robot].fitness, evolved.get(str(of), math.nan))
                 for planned, log in _finished_runs(folder, plan, "potential", "brains", say)
                 for robot, (of,) in enumerate(planned.sources)]
    learning = [Learning(log.config.task, method, log.config.seed, robot, log.results[generation, robot].q)
                for planned, log in _finished_runs(folder, plan, "bo-effectiveness", "all", say)
                for generation, method in enumerate(("No-BO",) if log.config.strategy == "no-bo" else ("IL", "SL"))
                for robot in range(log.config.pop)]
    paths, text = potential(relearned, out) if relearned else ([], "")
    if learning:
        more, section = bo_effectiveness(learning, campaign.budget["evals"], out)
        paths, text = paths + more, text + "\n" + section
    return paths, text
