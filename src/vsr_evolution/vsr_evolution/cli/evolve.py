"""vsr-evolve: a whole evolution in one process (the reference run), or on a local pool.

Writes generations.csv and result.json (identical for the same command and seed, with
any --jobs) and run.log (timings, host and the Evolution Gym build) into --out.
"""
import argparse
import dataclasses
import importlib.metadata
import multiprocessing
import platform
import sys
import time
from datetime import timedelta
from pathlib import Path

from tqdm import tqdm

from vsr_evolution.core.records import write_generations, write_result
from vsr_evolution.core.run import RunConfig, evolve
from vsr_evolution.core.settings import config_of, read_params_file
from vsr_learner.job import run_job
from vsr_learner.strategies import STRATEGIES
from vsr_sim.tasks import TASKS

HELP = {
    "task": f"one of {', '.join(TASKS)}",
    "strategy": f"one of {', '.join(STRATEGIES)}",
    "pop": "population size",
    "gens": "generations",
    "evals": "evaluated samples per body (n_final)",
    "n0": "inherited (or first random) samples per body",
    "seed": "run seed: every random stream derives from it",
    "tournament": "tournament size of parent selection",
    "il_sigma": "mutation sigma of the individual learner's theta",
    "distance_inputs_always": "give every task the 321-parameter brain (distance inputs 0 without a package)",
    "catch_per_episode": "draw Catch's package offsets for every episode (default: once per generation)",
    "bodies": "fixed bodies instead of the GA's, e.g. '00000/33333/30003/30003/40004 ...'; --pop must be their "
              "number, --gens 1 (or >= 2 with a social strategy, which learns by IL in generation 0, then from it)",
    "teacher_samples": "teachers give from their first N samples only (0: all)",
}


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """One option per RunConfig field, with the paper's defaults."""
    for field in dataclasses.fields(RunConfig):
        flag = "--" + field.name.replace("_", "-")
        if field.type in (bool, "bool"):
            parser.add_argument(flag, action="store_true", help=HELP[field.name])
        else:
            kind = {"int": int, "float": float, "str": str}.get(field.type, field.type)
            parser.add_argument(flag, type=kind, default=field.default,
                                help=f"{HELP[field.name]} (default {field.default})")


def run_parser(prog: str, description: str) -> argparse.ArgumentParser:
    """The options every way of running an evolution shares: the RunConfig, --out and
    --params-file (read by `parse_run_args`)."""
    parser = argparse.ArgumentParser(prog=prog, description=description,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_config_arguments(parser)
    parser.add_argument("--out", type=Path, help="output folder (required, here or in the params file)")
    parser.add_argument("--params-file", type=Path,
                        help="a ROS 2 parameters file of the manager (manager: ros__parameters: {task: carry, "
                             "pop: 20, out: runs/x, ...}); options on the command line win over it")
    return parser


def params_file_defaults(parser: argparse.ArgumentParser, path: Path) -> dict:
    """The option defaults a manager parameters file gives (the command line wins)."""
    try:
        values = read_params_file(path)
    except ValueError as error:
        parser.error(str(error))
    for name in sorted(values.keys() & {"run_id", "resume"}):
        parser.error(f"{path}: {name} is the manager's own; a run goes on with vsr-launch --resume")
    return {name: Path(value) if name == "out" else value for name, value in values.items()}


def parse_run_args(parser: argparse.ArgumentParser, argv=None) -> tuple[argparse.Namespace, RunConfig]:
    """Options and RunConfig of a command line, the params file's settings first."""
    argv = sys.argv[1:] if argv is None else list(argv)
    options = parser.parse_args(argv)
    if options.params_file:
        parser.set_defaults(**params_file_defaults(parser, options.params_file))
        options = parser.parse_args(argv)
    if options.out is None:
        parser.error("--out is required (on the command line or as 'out' in the params file)")
    return options, config_from(parser, options)


def config_from(parser: argparse.ArgumentParser, options: argparse.Namespace) -> RunConfig:
    """The RunConfig of parsed options; a bad value ends the program with its message."""
    try:
        return config_of(vars(options))
    except ValueError as error:
        parser.error(str(error))


def main(argv=None) -> int:
    parser = run_parser("vsr-evolve", __doc__)
    parser.add_argument("--jobs", type=int, default=1, help="local worker processes (default 1)")
    options, config = parse_run_args(parser, argv)
    if options.jobs < 1:
        parser.error("--jobs must be >= 1")
    options.out.mkdir(parents=True, exist_ok=True)

    started = time.monotonic()
    total_jobs = config.pop * config.gens
    bar = tqdm(total=total_jobs, unit="robot", desc="learning", file=sys.stderr)
    log = open(options.out / "run.log", "w")
    log.write(f"host {platform.node()}\nstarted {time.strftime('%Y-%m-%d %H:%M:%S')}\n"
              f"command {' '.join(sys.argv)}\njobs {options.jobs}\n"
              f"evogym {importlib.metadata.version('evogym')}\n")
    pool = multiprocessing.get_context("spawn").Pool(options.jobs) if options.jobs > 1 else None

    def evaluate(jobs):
        mapped = pool.imap_unordered(run_job, jobs) if pool else map(run_job, jobs)
        results = []
        for result in mapped:
            results.append(result)
            bar.update()
        return results

    def report(stats):
        elapsed = time.monotonic() - started
        done = (stats.generation + 1) * config.pop
        eta = elapsed / done * (total_jobs - done)
        line = (f"generation {stats.generation + 1}/{config.gens}: best q {stats.best_q:.3f}, "
                f"median q {stats.median_q:.3f}, diversity {stats.diversity:.2f}, "
                f"episodes {stats.episodes}, elapsed {timedelta(seconds=round(elapsed))}, "
                f"ETA {timedelta(seconds=round(eta))}")
        tqdm.write(line)
        log.write(f"{line}\n")
        log.flush()

    try:
        run = evolve(config, evaluate, report)
    finally:
        bar.close()
        if pool:
            pool.close()
            pool.join()
    write_generations(options.out / "generations.csv", run.generations)
    write_result(options.out / "result.json", run)
    log.write(f"finished in {time.monotonic() - started:.1f} s\n")
    log.close()
    print(f"q* = {run.q_star:.3f}; results in {options.out}/ (generations.csv, result.json, run.log)")
    return 0
