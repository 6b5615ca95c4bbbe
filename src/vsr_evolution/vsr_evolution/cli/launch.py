"""vsr-launch: the distributed system on this machine: the recorder, the sample archive,
the manager, L learners and W simulation workers, each in its own process. It shows one
live progress line from /vsr/status and, at the end of the run or on Ctrl-C, stops
every process it started. The run's messages are recorded into OUT/bag (a rosbag2 bag),
from which `vsr-launch --resume OUT` goes on with a run that was stopped or killed.
Every node signs its traffic with the deployment key (--key, $VSR_KEY, or else a new
OUT/key made for the run); more learners and workers can join from other hosts on the
same ROS_DOMAIN_ID with a copy of it (`ros2 run vsr_learner learner --key FILE`,
`ros2 run vsr_sim worker --key FILE`). A dead archive, learner, worker or recorder of its
own is started again (the recorder appends to the bag, and gets what it missed from the
latched topics; what a learner or worker held goes to others); at the
end the launcher checks that the bag holds the whole run. The nodes end when it dies.
Its nodes' names hold the run id's first 8 digits, so launches on one domain never
clash; `--learners 0 --workers 0` makes a head host (manager, archive, recorder) whose
learners and workers run elsewhere; `--discovery-server` runs the system without
multicast, through a Fast DDS discovery server (its own, or one given as HOST:PORT).
"""
import dataclasses
import sys
import time
from pathlib import Path

from vsr_evolution.core.options import input_error, parse_run_args, run_parser
from vsr_evolution.core.run import RunConfig
from vsr_evolution.deploy.folder import BAG, RunFolder
from vsr_evolution.deploy.launch import launch_run, resumed_run
from vsr_evolution.deploy.pool import add_pool_arguments, pool_settings, start_errors
from vsr_msgs.msg import RunStatus
from vsr_msgs_py.text import LINE_PERIOD, figure, seconds


def progress(status: RunStatus) -> str:
    """The status line; any value the wire can carry prints."""
    return (f"generation {min(status.generation + 1, status.generations)}/{status.generations}, "
            f"jobs {status.jobs_done}/{status.jobs_total}, best q {figure(status.best_q)}, "
            f"median q {figure(status.median_q)}, q* {figure(status.q_star)}, episodes {status.episodes}, "
            f"elapsed {seconds(status.elapsed)}, ETA {seconds(status.eta)}")


def main(argv=None) -> int:
    parser = run_parser("vsr-launch", __doc__)
    add_pool_arguments(parser, "OUT")
    parser.add_argument("--resume", type=Path, metavar="RUN_DIR",
                        help="go on with the run of RUN_DIR (its --out) from what its bag holds")
    parser.add_argument("--no-record", action="store_true", help=f"do not record the run into OUT/{BAG}")
    options = parser.parse_args(argv)
    live = sys.stdout.isatty()          # one line rewritten in a terminal; elsewhere a line per job done

    printed = {"jobs": -1, "at": 0.0, "open": False}   # open: a live status line wants its newline

    def end_line() -> None:
        if printed["open"]:
            print(flush=True)
            printed["open"] = False

    def say(said: str) -> None:
        end_line()
        print(said, flush=True)

    def report(status: RunStatus) -> None:
        if live:
            print("\r" + progress(status) + "\033[K", end="", flush=True)
            printed["open"] = True
        elif status.jobs_done != printed["jobs"] or time.monotonic() - printed["at"] >= LINE_PERIOD:
            printed.update(jobs=status.jobs_done, at=time.monotonic())
            print(progress(status), flush=True)
    try:
        if options.resume:
            given = ["--resume takes the run's settings from its bag; give no run options with it"] \
                if any(getattr(options, f.name) != f.default for f in dataclasses.fields(RunConfig)) \
                or options.params_file or options.overwrite else []
            errors = given + start_errors(options, options.resume)
            if errors:
                input_error(parser, errors)
            try:
                resumed = resumed_run(options.resume, say)
            except ValueError as error:
                parser.error(f"cannot resume from {options.resume}: {error}")
            print(f"resuming run {resumed.run}: {len(resumed.stats)} of {resumed.config.gens} generations "
                  f"finished in its bag")
            config, out = resumed.config, options.resume
        else:
            options, config = parse_run_args(parser, argv, lambda given: start_errors(given, given.out or Path()),
                                             resumable=lambda out: RunFolder(out).bag.exists())
            resumed, out = None, options.out
        code = launch_run(config, out, pool_settings(options), resumed, not options.no_record, say, report,
                          options.overwrite)
    except ValueError as error:
        parser.error(str(error))
    end_line()
    if code == 130:
        print(f"the run was interrupted; node output in {out}/nodes.log", file=sys.stderr)
    elif code:
        print(f"the run failed: see {out}/nodes.log", file=sys.stderr)
    else:
        print(f"results in {out}/ (generations.csv, result.json, run.log; node output in nodes.log"
              f"{'' if options.no_record else '; the bag of the run in ' + BAG})")
    return code
