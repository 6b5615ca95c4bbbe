"""A run's settings as command-line options: one per RunConfig field with the paper's
defaults, --out, --overwrite and --params-file (a manager's ROS 2 parameters file, which the command
line overrides), shared by vsr-evolve and vsr-launch."""
import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Callable, NoReturn

from vsr_evolution.core.profiles import PROFILES
from vsr_evolution.core.run import RunConfig
from vsr_evolution.core.settings import config_of, read_params_file
from vsr_learner.strategies import SIMILAR_TIES, STRATEGIES
from vsr_sim.tasks import ON_INSTABILITY, TASKS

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
    "profile": f"the method where the paper is silent or differs from its authors' code: "
               f"{' or '.join(PROFILES)} (docs/method.md)",
    "on_instability": f"{' or '.join(ON_INSTABILITY)}: an episode makes all its steps whatever the simulator "
                      f"reports, or ends at the first unstable one (the rule of runs before 2026-12-20)",
    "similar_ties": f"{' or '.join(SIMILAR_TIES)}: Similar-* breaks ties in dissimilarity by fitness, or by "
                    f"the lower index (the rule of runs before 2026-12-20)",
}


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """One option per RunConfig field, with the paper's defaults."""
    for field in dataclasses.fields(RunConfig):
        flag = "--" + field.name.replace("_", "-")
        if field.type in (bool, "bool"):
            parser.add_argument(flag, action="store_true", help=HELP[field.name])
        else:
            kind = {"int": int, "float": float, "str": str}.get(field.type, field.type)
            default = "" if field.default == "" else f" (default {field.default})"
            parser.add_argument(flag, type=kind, default=field.default, help=HELP[field.name] + default)


def run_parser(prog: str, description: str) -> argparse.ArgumentParser:
    """The options every way of running an evolution shares: the RunConfig, --out,
    --overwrite and --params-file (read by `parse_run_args`)."""
    parser = argparse.ArgumentParser(prog=prog, description=description,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_config_arguments(parser)
    parser.add_argument("--out", type=Path, help="output folder, new or empty (required, here or in the params file)")
    parser.add_argument("--overwrite", action="store_true",
                        help="write into an --out that is not empty, replacing the run files in it")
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


def parse_run_args(parser: argparse.ArgumentParser, argv=None,
                   more: Callable[[argparse.Namespace], list[str]] | None = None,
                   resumable: Callable[[Path], bool] = lambda out: False) -> tuple[argparse.Namespace, RunConfig]:
    """Options and RunConfig of a command line, the params file's settings first. Every
    error in them, in --out (which the command could --resume, if `resumable` says so) and
    in what `more` finds in the options ends the program, before anything is written, all
    of them named (input_error)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    options = parser.parse_args(argv)
    if options.params_file:
        parser.set_defaults(**params_file_defaults(parser, options.params_file))
        options = parser.parse_args(argv)
    errors = ["--out is required (on the command line or as 'out' in the params file)"] if options.out is None \
        else out_errors(options.out, options.overwrite, resumable)
    try:
        config = config_of(vars(options))
    except ValueError as error:
        errors += str(error).splitlines()
    errors += more(options) if more else []
    if errors:
        input_error(parser, errors)
    return options, config


def out_errors(out: Path, overwrite: bool, resumable: Callable[[Path], bool] = lambda out: False,
               what: str = "run") -> list[str]:
    """What keeps a new run (or another `what`) from writing into `out`: a file of that
    name, or a folder with something in it (unless `overwrite`): nothing computed is
    replaced unasked."""
    if out.exists() and not out.is_dir():
        return [f"--out {out} is a file, not a folder"]
    held = sorted(path.name for path in out.iterdir()) if out.is_dir() else []
    if held and not overwrite:
        go_on = f", go on with its run (--resume {out})" if resumable(out) else ""
        return [f"--out {out} is not empty ({', '.join(held[:4])}{', ...' if len(held) > 4 else ''}): choose a new "
                f"folder{go_on}, or replace the {what} in it (--overwrite)"]
    return []


def input_error(parser: argparse.ArgumentParser, errors: list[str]) -> NoReturn:
    """End the program with exit code 2, naming every error of its input."""
    parser.error(errors[0] if len(errors) == 1 else f"{len(errors)} errors:\n  " + "\n  ".join(errors))
