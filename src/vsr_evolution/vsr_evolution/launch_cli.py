"""vsr-launch: the distributed system on this machine: the recorder, the sample archive,
the manager, L learners and W simulation workers, each in its own process. It shows one
live progress line from /vsr/status and, at the end of the run or on Ctrl-C, stops
every process it started. The run's messages are recorded into OUT/bag (a rosbag2 bag),
from which `vsr-launch --resume OUT` goes on with a run that was stopped or killed.
More learners and workers can join from other hosts on the same ROS_DOMAIN_ID
(`ros2 run vsr_learner learner`, `ros2 run vsr_sim worker`).
"""
import dataclasses
import os
import signal
import subprocess
import sys
import time
import uuid
from datetime import timedelta
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException

from vsr_evolution.evolve_cli import parse_run_args, run_parser
from vsr_evolution.run import RunConfig
from vsr_evolution.runlog import read_run
from vsr_msgs.msg import Run, RunStatus
from vsr_msgs_py import topics
from vsr_msgs_py.bag import IncompleteBag, recover

STOP_GRACE = 10.0            # seconds a node has to exit on SIGTERM before SIGKILL
BAG = "bag"                  # the recorder's bag, inside the run's folder


def _executable(name: str) -> str:
    return os.path.join(os.path.dirname(sys.executable), name)


def parameter(name: str, value) -> list[str]:
    """`-p name:=value`; ROS reads the value as YAML, so a string is quoted (else an out
    folder named 2026 would arrive as an integer)."""
    if isinstance(value, bool):
        text = str(value).lower()
    elif isinstance(value, (str, Path)):
        text = "'" + str(value).replace("'", "''") + "'"
    else:
        text = repr(value)
    return ["-p", f"{name}:={text}"]


def manager_arguments(config: RunConfig | None, out: Path, run_id: str, resume: Path | None = None) -> list[str]:
    """The manager's command line: every setting as a ROS parameter (or the bag it resumes)."""
    args = [_executable("vsr-manager"), "--ros-args"]
    for field in dataclasses.fields(RunConfig) if resume is None else ():
        args += parameter(field.name, getattr(config, field.name))
    args += parameter("resume", resume) if resume else []
    return args + parameter("out", out) + parameter("run_id", run_id)


def resumed(parser, options) -> tuple[RunConfig, str]:
    """The settings and run id of the run in --resume's bag, recovered if it was killed."""
    if any(getattr(options, f.name) != f.default for f in dataclasses.fields(RunConfig)) or options.params_file:
        parser.error("--resume takes the run's settings from its bag; give no run options with it")
    bag = options.resume / BAG
    try:
        try:
            log = read_run(bag, results="none")
        except IncompleteBag:
            info = recover(bag)
            print(f"{bag} was not closed (the run was killed): recovered, {info.message_count} messages saved")
            log = read_run(bag, results="none")
    except ValueError as error:
        parser.error(f"cannot resume from {options.resume}: {error}")
    print(f"resuming run {log.run}: {len(log.stats)} of {log.config.gens} generations finished in its bag")
    options.out = options.resume
    return log.config, log.run


def default_slots(pop: int, learners: int, workers: int) -> int:
    """Bodies each learner learns at once: BO is sequential per body, so every body of a
    generation is in flight, and at least two per worker, so workers stay busy to the
    end of each generation."""
    return -(-max(pop, 2 * workers) // learners)


def progress(status: RunStatus) -> str:
    eta = "?" if status.eta != status.eta else timedelta(seconds=round(status.eta))
    return (f"generation {min(status.generation + 1, status.generations)}/{status.generations}, "
            f"jobs {status.jobs_done}/{status.jobs_total}, best q {status.best_q:.3f}, "
            f"median q {status.median_q:.3f}, q* {status.q_star:.3f}, episodes {status.episodes}, "
            f"elapsed {timedelta(seconds=round(status.elapsed))}, ETA {eta}")


def stop(processes: list[subprocess.Popen]) -> None:
    """SIGTERM to every process group, SIGKILL to what is left after the grace time."""
    for process in processes:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGTERM)
    deadline = time.monotonic() + STOP_GRACE
    for process in processes:
        try:
            process.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


def main(argv=None) -> int:
    parser = run_parser("vsr-launch", __doc__)
    parser.add_argument("--learners", type=int, default=1, help="learner processes (default 1)")
    parser.add_argument("--workers", type=int, default=os.cpu_count(),
                        help=f"simulation-worker processes (default: the cores, {os.cpu_count()})")
    parser.add_argument("--slots", type=int, default=0,
                        help="bodies each learner learns at once (default: its share of a generation, and at "
                             "least two per worker, so workers stay busy to the end of each generation)")
    parser.add_argument("--resume", type=Path, metavar="RUN_DIR",
                        help="go on with the run of RUN_DIR (its --out) from what its bag holds")
    parser.add_argument("--no-record", action="store_true", help="do not record the run into OUT/bag")
    options = parser.parse_args(argv)
    if options.resume:
        config, run_id = resumed(parser, options)
    else:
        options, config = parse_run_args(parser, argv)
        run_id = uuid.uuid4().hex
        if not options.no_record and (options.out / BAG).exists():
            parser.error(f"{options.out / BAG} exists: a run was recorded there; --resume {options.out} "
                         f"or choose another --out")
    if options.learners < 1 or options.workers < 1:
        parser.error("--learners and --workers must be >= 1")
    slots = options.slots or default_slots(config.pop, options.learners, options.workers)
    options.out.mkdir(parents=True, exist_ok=True)
    log = open(options.out / "nodes.log", "a" if options.resume else "w")

    def start(args):
        return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)

    record = [] if options.no_record else [_executable("vsr-recorder"), "--out", str(options.out / BAG),
                                           "--run", run_id] + (["--append"] if options.resume else [])
    # A resumed run's recorder starts once the manager has read the bag and published the
    # run (it would otherwise find the file being appended); what the manager publishes
    # meanwhile is latched, so none of it is lost.
    recorder = start(record) if record and not options.resume else None
    processes = [start([_executable("vsr-archive")])]
    processes += [start([_executable("vsr-worker"), "--name", f"worker_{i}"]) for i in range(options.workers)]
    processes += [start([_executable("vsr-learner"), "--name", f"learner_{i}", "--slots", str(slots)])
                  for i in range(options.learners)]
    manager = start(manager_arguments(config, options.out, run_id, options.resume and options.out / BAG))
    processes.append(manager)

    rclpy.init()
    node = rclpy.create_node("launcher")
    live = sys.stdout.isatty()          # one line rewritten in a terminal, a line per update elsewhere
    node.create_subscription(RunStatus, topics.STATUS, lambda s: s.run == run_id and print(
        "\r" + progress(s) + "\033[K" if live else progress(s), end="" if live else "\n", flush=True),
        topics.STATUS_QOS)
    announced = []
    node.create_subscription(Run, topics.RUN, lambda r: r.run == run_id and announced.append(r), topics.RUN_QOS)
    interrupted = False
    try:
        while manager.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.1)
            if record and recorder is None and announced:
                recorder = start(record)
    except (KeyboardInterrupt, ExternalShutdownException):
        interrupted = True
        print("\ninterrupted: stopping the nodes", flush=True)
    finally:
        if recorder is not None:
            if not interrupted and manager.returncode == 0:      # it stops once it has the run's end
                try:
                    recorder.wait(timeout=STOP_GRACE)
                except subprocess.TimeoutExpired:
                    print("\nthe recorder did not see the run's end; stopping it", file=sys.stderr)
            processes.append(recorder)
        stop(processes)
        node.destroy_node()
        rclpy.try_shutdown()
        log.close()
    print()
    if interrupted:
        print(f"the run was interrupted; node output in {options.out}/nodes.log", file=sys.stderr)
        return 130
    if manager.returncode == 0:
        print(f"results in {options.out}/ (generations.csv, result.json, run.log; node output in nodes.log"
              f"{'' if options.no_record else '; the bag of the run in ' + BAG})")
    else:
        print(f"the manager failed (exit {manager.returncode}): see {options.out}/nodes.log", file=sys.stderr)
    return manager.returncode
