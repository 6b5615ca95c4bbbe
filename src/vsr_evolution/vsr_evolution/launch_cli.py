"""vsr-launch: the distributed system on this machine: the sample archive, the manager,
L learners and W simulation workers, each in its own process. It shows one live
progress line from /vsr/status and, at the end of the run or on Ctrl-C, stops every
process it started. More learners and workers can join from other hosts on the same
ROS_DOMAIN_ID (`ros2 run vsr_learner learner`, `ros2 run vsr_sim worker`).
"""
import dataclasses
import os
import signal
import subprocess
import sys
import time
from datetime import timedelta
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException

from vsr_evolution.evolve_cli import config_from, run_parser
from vsr_evolution.run import RunConfig
from vsr_msgs.msg import RunStatus
from vsr_msgs_py import topics

STOP_GRACE = 10.0            # seconds a node has to exit on SIGTERM before SIGKILL


def _executable(name: str) -> str:
    return os.path.join(os.path.dirname(sys.executable), name)


def manager_arguments(config: RunConfig, out: Path) -> list[str]:
    """The manager's command line: every setting as a ROS parameter."""
    args = [_executable("vsr-manager"), "--ros-args"]
    for field in dataclasses.fields(RunConfig):
        value = getattr(config, field.name)
        args += ["-p", f"{field.name}:={str(value).lower() if isinstance(value, bool) else value}"]
    return args + ["-p", f"out:={out}"]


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
    options = parser.parse_args(argv)
    config = config_from(parser, options)
    if options.learners < 1 or options.workers < 1:
        parser.error("--learners and --workers must be >= 1")
    slots = options.slots or -(-max(config.pop, 2 * options.workers) // options.learners)
    options.out.mkdir(parents=True, exist_ok=True)
    log = open(options.out / "nodes.log", "w")

    def start(args):
        return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)

    processes = [start([_executable("vsr-archive")])]
    processes += [start([_executable("vsr-worker"), "--name", f"worker_{i}"]) for i in range(options.workers)]
    processes += [start([_executable("vsr-learner"), "--name", f"learner_{i}", "--slots", str(slots)])
                  for i in range(options.learners)]
    manager = start(manager_arguments(config, options.out))
    processes.append(manager)

    rclpy.init()
    node = rclpy.create_node("launcher")
    live = sys.stdout.isatty()          # one line rewritten in a terminal, a line per update elsewhere
    node.create_subscription(RunStatus, topics.STATUS, lambda s: print(
        "\r" + progress(s) + "\033[K" if live else progress(s), end="" if live else "\n", flush=True),
        topics.STATUS_QOS)
    try:
        while manager.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.5)
    except (KeyboardInterrupt, ExternalShutdownException):
        print("\ninterrupted: stopping the nodes")
    finally:
        stop(processes)
        node.destroy_node()
        rclpy.try_shutdown()
        log.close()
    print()
    if manager.returncode == 0:
        print(f"results in {options.out}/ (generations.csv, result.json, run.log; node output in nodes.log)")
    else:
        print(f"the manager failed (exit {manager.returncode}): see {options.out}/nodes.log", file=sys.stderr)
    return manager.returncode
