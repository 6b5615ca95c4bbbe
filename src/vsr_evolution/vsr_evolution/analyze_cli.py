"""vsr-analyze: the analysis of recorded runs, from their bags alone.

Per run: q*, best and median q and diversity per generation, descriptors of the best
body. Across runs, grouped by task and strategy: boxplots of q* and pairwise two-sided
Mann-Whitney U tests with Benjamini-Hochberg correction, as in the paper. Writes
runs.csv, generations.csv, tests.csv, PNG figures (fitness, diversity, q*, descriptors
per task) and summary.md into --out. A run that did not finish counts with the
generations it completed (and says so). Given a campaign's folder (vsr-campaign), it
analyses the campaign's runs, each named by its folder, into DIR/analysis; a run whose
bag is unreadable (killed: vsr-bag recover mends it) or has no complete generation yet
is left out, and said so.
"""
import argparse
import sys
from pathlib import Path

from vsr_evolution.analysis import RunSummary, analyze
from vsr_evolution.campaign import FILE, read
from vsr_evolution.runlog import RunLog, read_runs


def summary(name: str, log: RunLog) -> RunSummary:
    last = log.last_complete()
    if last < 0:
        raise ValueError(f"{name}: no generation is complete")
    generation, robot = log.best
    return RunSummary(name, log.config.task, log.config.strategy, log.config.seed, log.stats[generation].best_q,
                      log.bodies[generation][robot], [log.stats[g] for g in range(last + 1)])


def campaign_bags(folder: Path) -> list[tuple[Path, str]]:
    """The bags of a campaign's runs that exist, each named by its run's folder."""
    bags = [(folder / planned.folder / "bag", str(planned.folder)) for planned in read(folder / FILE).runs()]
    return [(bag, name) for bag, name in bags if bag.exists()]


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
        if len(options.bags) == 1 and (options.bags[0] / FILE).exists():
            bags = campaign_bags(options.bags[0])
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
    except ValueError as error:
        print(f"vsr-analyze: {error}", file=sys.stderr)
        return 1
    print(f"{len(runs)} runs analysed; {len(written)} files in {options.out}/ (summary.md first)")
    return 0
