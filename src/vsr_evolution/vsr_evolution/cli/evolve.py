"""vsr-evolve: a whole evolution in one process (the reference run), or on a local pool.

Writes generations.csv and result.json (identical for the same command and seed, with
any --jobs) and run.log (timings, host and the Evolution Gym build) into --out.
"""
from vsr_evolution.core.options import parse_run_args, run_parser
from vsr_evolution.core.reference import evolve_locally
from vsr_evolution.deploy.folder import RunFolder


def main(argv=None) -> int:
    parser = run_parser("vsr-evolve", __doc__)
    parser.add_argument("--jobs", type=int, default=1, help="local worker processes (default 1)")
    options, config = parse_run_args(parser, argv, lambda given: [] if given.jobs >= 1 else ["--jobs must be >= 1"])
    if options.overwrite:
        RunFolder(options.out).clear()
    run = evolve_locally(config, options.out, options.jobs)
    print(f"q* = {run.q_star:.3f}; results in {options.out}/ (generations.csv, result.json, run.log)")
    return 0
