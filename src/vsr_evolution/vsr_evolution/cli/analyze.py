"""vsr-analyze: the analysis of recorded runs, from their bags alone.

Per run: q*, best and median q and diversity per generation, descriptors of the best
body. Across runs, grouped by task and strategy: boxplots of q* and pairwise two-sided
Mann-Whitney U tests with Benjamini-Hochberg correction, as in the paper. Writes
runs.csv, generations.csv, tests.csv, PNG figures (fitness, diversity, q*, descriptors
per task) and summary.md into --out. A run that did not finish counts with the
generations it completed (and says so). Given a campaign's folder (vsr-campaign), it
analyses the campaign's runs, each named by its folder, into DIR/analysis; a run whose
bag is unreadable (killed: vsr-bag recover mends it) or has no complete generation yet
is left out, and said so. The later stages' finished runs add potential.csv and .png
(each best body re-learned on each task, with a Kruskal-Wallis test across strategies in
potential_tests.csv) and bo_effectiveness.csv and _<task>.png (best q so far against
learning iteration for No-BO, IL and SL, with the Mann-Whitney U tests of the pairs in
bo_effectiveness_tests.csv), and their sections of summary.md.
"""
import argparse
import math
import sys
from pathlib import Path

from vsr_evolution.analysis import stages as stage_analysis
from vsr_evolution.analysis.evolution import RunSummary, analyze
from vsr_evolution.campaign.plan import FILE, Campaign, PlannedRun, read
from vsr_evolution.core.runlog import RunLog, read_run, read_runs
from vsr_evolution.analysis.stages import Learning, Relearned


def summary(name: str, log: RunLog) -> RunSummary:
    last = log.last_complete()
    if last < 0:
        raise ValueError(f"{name}: no generation is complete")
    generation, robot = log.best
    return RunSummary(name, log.config.task, log.config.strategy, log.config.seed, log.stats[generation].best_q,
                      log.bodies[generation][robot], [log.stats[g] for g in range(last + 1)])


def campaign_bags(folder: Path, plan: list[PlannedRun]) -> list[tuple[Path, str]]:
    """The bags of a campaign's evolution runs that exist, each named by its run's folder."""
    bags = [(folder / planned.folder / "bag", str(planned.folder)) for planned in plan if planned.stage == "evolution"]
    return [(bag, name) for bag, name in bags if bag.exists()]


def finished_runs(folder: Path, plan: list[PlannedRun], stage: str, results: str):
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
            print(f"{planned.folder}: left out ({error})", file=sys.stderr)
            continue
        yield planned, log


def stages(folder: Path, campaign: Campaign, plan: list[PlannedRun], evolved: dict[str, float],
           out: Path) -> tuple[list[Path], str]:
    """The tables, figures and summary sections of a campaign's later stages; `evolved`
    gives the q* of each evolution run by its folder."""
    source = {p.folder: p.config for p in plan if p.stage == "evolution"}    # robot i's: its sources[i]
    relearned = [Relearned(source[of].task, log.config.task, source[of].strategy, log.config.seed,
                           log.results[0, robot].fitness, evolved.get(str(of), math.nan))
                 for planned, log in finished_runs(folder, plan, "potential", "brains")
                 for robot, (of,) in enumerate(planned.sources)]
    learning = [Learning(log.config.task, method, log.config.seed, robot, log.results[generation, robot].q)
                for planned, log in finished_runs(folder, plan, "bo-effectiveness", "all")
                for generation, method in enumerate(("No-BO",) if log.config.strategy == "no-bo" else ("IL", "SL"))
                for robot in range(log.config.pop)]
    paths, text = stage_analysis.potential(relearned, out) if relearned else ([], "")
    if learning:
        more, section = stage_analysis.bo_effectiveness(learning, campaign.budget["evals"], out)
        paths, text = paths + more, text + "\n" + section
    return paths, text


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="vsr-analyze", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bags", nargs="+", type=Path,
                        help="bag folders (a run's RUN_DIR/bag), or one campaign's folder (vsr-campaign's DIR)")
    parser.add_argument("--out", type=Path,
                        help="folder for the tables, figures and summary (default for a campaign: DIR/analysis)")
    options = parser.parse_args(argv)
    runs, seen = [], set()
    try:
        folder = options.bags[0] if len(options.bags) == 1 and (options.bags[0] / FILE).exists() else None
        if folder:
            campaign = read(folder / FILE)
            plan = campaign.runs()
            bags = campaign_bags(folder, plan)
            options.out = options.out or options.bags[0] / "analysis"
        elif options.out is None:
            parser.error("--out is required unless the one folder given is a campaign's")
        else:
            bags = [(bag, None) for bag in options.bags]
        for bag, name in bags:
            try:
                logs = read_runs(bag, results="none")
                if name and not any(log.last_complete() >= 0 for log in logs.values()):
                    raise ValueError("no generation is complete")
            except Exception as error:
                if name is None:                     # a bag asked for by name: its error is the answer
                    raise
                print(f"{name}: left out ({error})", file=sys.stderr)     # a campaign's run not far enough yet
                continue
            for run_id, log in logs.items():
                if run_id in seen:
                    print(f"{bag}: run {run_id} is in an earlier bag too; counted once", file=sys.stderr)
                    continue
                seen.add(run_id)
                label = name or (bag.resolve().parent.name if bag.name == "bag" else bag.name)
                label = label if len(logs) == 1 else f"{label}:{run_id[:8]}"
                runs.append(summary(label, log))
                if not log.finished:
                    print(f"{label}: unfinished, {log.last_complete() + 1} of {log.config.gens} generations",
                          file=sys.stderr)
        written = analyze(runs, options.out)
        if folder:
            more, text = stages(folder, campaign, plan, {r.name: r.q_star for r in runs}, options.out)
            if text:
                with open(options.out / "summary.md", "a") as summary_file:
                    summary_file.write("\n" + text)
            written += more
    except ValueError as error:
        print(f"vsr-analyze: {error}", file=sys.stderr)
        return 1
    print(f"{len(runs)} runs analysed; {len(written)} files in {options.out}/ (summary.md first)")
    return 0
