"""vsr-analyze: the analysis of recorded runs, from their bags alone.

Per run: q*, best and median q and diversity per generation, descriptors of the best
body. Across runs, grouped by task and strategy: boxplots of q* and pairwise two-sided
Mann-Whitney U tests with Benjamini-Hochberg correction, as in the paper. Writes
runs.csv, generations.csv, tests.csv, PNG figures (fitness, diversity, q*, descriptors
per task) and summary.md into --out. A run that did not finish counts with the
generations it completed (and says so).
"""
import argparse
import sys
from pathlib import Path

from vsr_evolution.analysis import RunSummary, analyze
from vsr_evolution.runlog import RunLog, read_runs


def summary(name: str, log: RunLog) -> RunSummary:
    last = log.last_complete()
    if last < 0:
        raise ValueError(f"{name}: no generation is complete")
    generation, robot = log.best
    return RunSummary(name, log.config.task, log.config.strategy, log.config.seed, log.stats[generation].best_q,
                      log.bodies[generation][robot], [log.stats[g] for g in range(last + 1)])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="vsr-analyze", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bags", nargs="+", type=Path, help="bag folders (a run's RUN_DIR/bag)")
    parser.add_argument("--out", type=Path, required=True, help="folder for the tables, figures and summary")
    options = parser.parse_args(argv)
    runs, seen = [], set()
    try:
        for bag in options.bags:
            logs = read_runs(bag, results="none")
            for run_id, log in logs.items():
                if run_id in seen:
                    print(f"{bag}: run {run_id} is in an earlier bag too; counted once", file=sys.stderr)
                    continue
                seen.add(run_id)
                name = bag.resolve().parent.name if bag.name == "bag" else bag.name
                name = name if len(logs) == 1 else f"{name}:{run_id[:8]}"
                runs.append(summary(name, log))
                if not log.finished:
                    print(f"{name}: unfinished, {log.last_complete() + 1} of {log.config.gens} generations",
                          file=sys.stderr)
        written = analyze(runs, options.out)
    except ValueError as error:
        print(f"vsr-analyze: {error}", file=sys.stderr)
        return 1
    print(f"{len(runs)} runs analysed; {len(written)} files in {options.out}/ (summary.md first)")
    return 0
