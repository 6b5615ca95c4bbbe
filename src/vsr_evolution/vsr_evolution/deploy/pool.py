"""The node pool: the sample archive, the assigner, learners and simulation workers that
serve every run of a vsr-launch or a vsr-campaign, each in its own process and session,
signing with the deployment key and ending when the process that started them does. A node that ends
is started again under its name (the managers and learners hand what it held to others),
RESTARTS times at most."""
import argparse
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from vsr_evolution.core.settings import EXTRA
from vsr_msgs_py.signing import ENV, OWN_KEY, Key, deployment_key, new_key
from vsr_msgs_py.spin import PARENT, domain_error

STOP_GRACE = 10.0            # seconds a node has to exit on SIGTERM before SIGKILL
DISCOVERY_PORT = 11811       # Fast DDS's default discovery-server port
DISCOVERY_ENV = "ROS_DISCOVERY_SERVER"
RESTARTS = 5                 # times a node (the archive, the assigner, a learner, a worker, a recorder) is
                             # started again before the run or the campaign is stopped


class DiedTooOften(Exception):
    """A node ended more than RESTARTS times."""


def ending(code: int) -> str:
    """How a process ended, from its return code: "exit 1", or "killed by SIGKILL"."""
    return f"killed by {signal.Signals(-code).name}" if code < 0 else f"exit {code}"


def executable(name: str) -> str:
    """A console script of this environment (vsr-manager, vsr-worker, ...)."""
    return os.path.join(os.path.dirname(sys.executable), name)


@dataclass(frozen=True)
class PoolSettings:
    """What the pool options of a command say."""
    learners: int
    workers: int
    slots: int                       # 0: each learner's share of what is in flight
    verify: float
    key: Path | None
    discovery: str | None            # a discovery server's HOST:PORT, "" for one of our own, None: multicast

    def server(self) -> tuple[str | None, bool]:
        """The discovery server's HOST:PORT (None: multicast), and whether it is our own."""
        if self.discovery == "":
            return f"127.0.0.1:{DISCOVERY_PORT}", True
        return self.discovery, False

    def slots_for(self, bodies: int) -> int:
        """Bodies each learner learns at once, for `bodies` in flight: BO is sequential per
        body, so every body is in flight, and at least two per worker, so workers stay
        busy to the end of each generation."""
        if self.slots or not self.learners:
            return self.slots
        return -(-max(bodies, 2 * self.workers) // self.learners)


def add_pool_arguments(parser: argparse.ArgumentParser, folder: str) -> None:
    """The options of the pool, for a command whose folder (OUT, DIR) holds its own key."""
    parser.add_argument("--learners", type=int, default=1, help="learner processes (default 1)")
    parser.add_argument("--workers", type=int, default=os.cpu_count(),
                        help=f"simulation-worker processes (default: the cores, {os.cpu_count()})")
    parser.add_argument("--slots", type=int, default=0,
                        help="bodies each learner learns at once (default: its share of the bodies in flight, and at "
                             "least two per worker, so workers stay busy to the end of each generation)")
    parser.add_argument("--verify", type=float, default=EXTRA["verify"], metavar="F",
                        help=f"the fraction of results whose best sample a worker evaluates again before it is "
                             f"accepted (default {EXTRA['verify']}: one episode per verified result)")
    parser.add_argument("--key", type=Path, metavar="FILE",
                        help=f"the deployment key every node signs with (default: ${ENV}, else {folder}/{OWN_KEY}, "
                             f"made for it)")
    parser.add_argument("--discovery-server", nargs="?", const="", metavar="HOST:PORT",
                        help=f"discover nodes through a Fast DDS discovery server instead of multicast: the one "
                             f"at HOST:PORT, or without one, a server of its own (vsr-discovery) on port "
                             f"{DISCOVERY_PORT}, which nodes on other hosts reach at this host's address")


def pool_settings(options: argparse.Namespace) -> PoolSettings:
    """The pool options parsed by `add_pool_arguments`; ValueError naming a bad one."""
    if options.learners < 0 or options.workers < 0 or options.slots < 0:
        raise ValueError("--learners, --workers and --slots must be >= 0")
    if not 0 <= options.verify <= 1:
        raise ValueError(f"--verify is a fraction of the results, in [0, 1]; got {options.verify}")
    given = options.discovery_server
    if given and (given.count(":") != 1 or not given.rsplit(":", 1)[1].isdigit()):
        raise ValueError(f"--discovery-server takes HOST:PORT, got {given!r}")
    return PoolSettings(options.learners, options.workers, options.slots, options.verify, options.key, given)


def start_errors(options: argparse.Namespace, folder: Path) -> list[str]:
    """Every error of the pool options, of the deployment key they name (read, not made)
    and of $ROS_DOMAIN_ID, for a command whose folder is `folder`: all are told before
    anything starts or is written."""
    errors = []
    try:
        pool_settings(options)
    except ValueError as error:
        errors.append(str(error))
    path, new = deployment_key(options.key, folder)
    if not new:
        try:
            Key.load(path)
        except ValueError as error:
            errors.append(str(error))
    domain = domain_error()
    return errors + ([domain] if domain else [])


def pool_key(given: Path | None, folder: Path, say: Callable[[str], None]) -> tuple[Path, Key]:
    """The key file of a run or campaign, and its key: the one given or $VSR_KEY names
    (ValueError if it is unreadable, before anything is written), else its own, made in
    `folder` on its first start."""
    path, new = deployment_key(given, folder)
    if new:
        path.parent.mkdir(parents=True, exist_ok=True)
        new_key(path)
        say(f"a new deployment key in {path}: give it (--key) to nodes started on other hosts")
    return path, Key.load(path)


class Children:
    """Starts nodes: each in a session of its own (a signal to its group reaches all of
    it), signing with the key, writing to a log, and ending when this process does."""

    def __init__(self, key_file: Path, server: str | None):
        self.key_file = key_file
        self.env = os.environ | {PARENT: str(os.getpid())}
        if server:                       # this process and every node discover through it
            os.environ[DISCOVERY_ENV] = self.env[DISCOVERY_ENV] = server

    def start(self, args: list[str], log, *ros_args: str, keyed: bool = True) -> subprocess.Popen:
        """Start `args` (a node's command line; `keyed`, given the key), its output into `log`."""
        key = ["--key", str(self.key_file)] if keyed else []
        return subprocess.Popen(args[:1] + key + args[1:] + list(ros_args), stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True, env=self.env)


def pool_commands(tag: str, workers: int, learners: int, slots: int) -> dict[str, list[str]]:
    """The command lines of the archive, the assigner, `workers` workers and `learners`
    learners, by the name the pool's messages give them; node names hold `tag`, so pools
    on one ROS domain never clash."""
    commands = {"the archive": [executable("vsr-archive"), "--ros-args", "-r", f"__node:=archive_{tag}"],
                "the assigner": [executable("vsr-assigner"), "--name", f"assigner_{tag}"]}
    commands |= {f"worker {i}": [executable("vsr-worker"), "--name", f"worker_{tag}_{i}"] for i in range(workers)}
    return commands | {f"learner {i}": [executable("vsr-learner"), "--name", f"learner_{tag}_{i}", "--slots",
                                        str(slots)] for i in range(learners)}


class Pool:
    """The nodes that serve every run, by name, each started again when it ends."""

    def __init__(self, start: Callable[[list[str]], subprocess.Popen], commands: dict[str, list[str]]):
        self.start, self.commands, self.restarts = start, commands, Counter()
        self.processes = {name: start(command) for name, command in commands.items()}

    def keep(self, say: Callable[[str], None]) -> None:
        """Start again each node that ended, saying so; DiedTooOften for one that ended
        more than RESTARTS times."""
        for name, process in self.processes.items():
            if process.poll() is None:
                continue
            self.ended(name, process, say)
            self.processes[name] = self.start(self.commands[name])

    def ended(self, name: str, process: subprocess.Popen, say: Callable[[str], None]) -> None:
        """Count that the node `name` ended and is to start again (a run's recorder, which
        its flight starts, is counted here too), and say so; DiedTooOften past RESTARTS."""
        self.restarts[name] += 1
        if self.restarts[name] > RESTARTS:
            raise DiedTooOften(f"{name} died {self.restarts[name]} times")
        say(f"{name} ended ({ending(process.returncode)}); starting another ({self.restarts[name]} of {RESTARTS})")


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
