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
import argparse
import dataclasses
import os
import signal
import subprocess
import sys
import time
import uuid
from collections import Counter
from pathlib import Path
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException

from vsr_evolution.cli.evolve import parse_run_args, run_parser
from vsr_evolution.core.run import RunConfig
from vsr_evolution.core.runlog import RunLog, read_run
from vsr_evolution.core.settings import EXTRA
from vsr_msgs.msg import Run, RunStatus
from vsr_msgs_py import topics
from vsr_msgs_py.bag import IncompleteBag, check, recover
from vsr_msgs_py.convert import seconds
from vsr_msgs_py.signing import ENV, key_of, new_key
from vsr_msgs_py.spin import PARENT
from vsr_msgs_py.trust import Trust

STOP_GRACE = 10.0            # seconds a node has to exit on SIGTERM before SIGKILL
BAG = "bag"                  # the recorder's bag, inside the run's folder
DISCOVERY_PORT = 11811       # Fast DDS's default discovery-server port
DISCOVERY_ENV = "ROS_DISCOVERY_SERVER"
KEY = "key"                  # the run's own deployment key, inside the run's folder, when none is given
RESTARTS = 5                 # times a node (the archive, a learner, a worker, a recorder) is started again
                             # before the run or the campaign is stopped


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


def manager_arguments(config: RunConfig | None, out: Path, run_id: str, resume: Path | None = None,
                      verify: float = EXTRA["verify"]) -> list[str]:
    """The manager's command line: every setting as a ROS parameter (or the bag it resumes)."""
    args = [_executable("vsr-manager"), "--ros-args"] + parameter("verify", float(verify))
    for field in dataclasses.fields(RunConfig) if resume is None else ():
        args += parameter(field.name, getattr(config, field.name))
    args += parameter("resume", resume) if resume else []
    return args + parameter("out", out) + parameter("run_id", run_id)


def resumed(parser, options) -> tuple[RunConfig, str]:
    """The settings and run id of the run in --resume's bag, recovered if it was killed."""
    if any(getattr(options, f.name) != f.default for f in dataclasses.fields(RunConfig)) or options.params_file:
        parser.error("--resume takes the run's settings from its bag; give no run options with it")
    try:
        log = recovered(options.resume / BAG)
    except ValueError as error:
        parser.error(f"cannot resume from {options.resume}: {error}")
    print(f"resuming run {log.run}: {len(log.stats)} of {log.config.gens} generations finished in its bag")
    options.out = options.resume
    return log.config, log.run


def recovered(bag: Path) -> RunLog:
    """The run of a bag (its settings and run id), which is recovered first if its
    recorder was killed; ValueError if it is not a run's bag."""
    try:
        return read_run(bag, results="none")
    except IncompleteBag:
        info = recover(bag)
        print(f"{bag} was not closed (the run was killed): recovered, {info.message_count} messages saved")
        return read_run(bag, results="none")


def add_discovery_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--discovery-server", nargs="?", const="", metavar="HOST:PORT",
                        help=f"discover nodes through a Fast DDS discovery server instead of multicast: the one "
                             f"at HOST:PORT, or without one, a server of its own (vsr-discovery) on port "
                             f"{DISCOVERY_PORT}, which nodes on other hosts reach at this host's address")


def discovery_server(parser: argparse.ArgumentParser, given: str | None) -> tuple[str | None, bool]:
    """The discovery server's HOST:PORT (None: multicast), and whether it is our own."""
    if given == "":
        return f"127.0.0.1:{DISCOVERY_PORT}", True
    if given is not None and (given.count(":") != 1 or not given.rsplit(":", 1)[1].isdigit()):
        parser.error(f"--discovery-server takes HOST:PORT, got {given!r}")
    return given, False


def use_discovery_server(server: str | None, own: bool, children: dict, log) -> list[subprocess.Popen]:
    """Point this process and the nodes it starts (`children`, their environment) at the
    discovery server; start it if it is our own (the list of what was started)."""
    if server is None:
        return []
    os.environ[DISCOVERY_ENV] = children[DISCOVERY_ENV] = server
    return [subprocess.Popen([_executable("vsr-discovery"), "--port", str(DISCOVERY_PORT)], stdout=log,
                             stderr=subprocess.STDOUT, start_new_session=True, env=children)] if own else []


def default_slots(pop: int, learners: int, workers: int) -> int:
    """Bodies each learner learns at once: BO is sequential per body, so every body of a
    generation is in flight, and at least two per worker, so workers stay busy to the
    end of each generation."""
    return -(-max(pop, 2 * workers) // learners)


def progress(status: RunStatus) -> str:
    """The status line; any value the wire can carry prints."""
    return (f"generation {min(status.generation + 1, status.generations)}/{status.generations}, "
            f"jobs {status.jobs_done}/{status.jobs_total}, best q {status.best_q:.3f}, "
            f"median q {status.median_q:.3f}, q* {status.q_star:.3f}, episodes {status.episodes}, "
            f"elapsed {seconds(status.elapsed)}, ETA {seconds(status.eta)}")


def the_key(given: Path | None, out: Path) -> Path:
    """The deployment key file of the run: the one given or $VSR_KEY names, else the
    run's own (made in OUT on its first launch)."""
    path = given or os.environ.get(ENV) or out / KEY
    if not given and not os.environ.get(ENV) and not Path(path).exists():
        new_key(path)
        print(f"a new deployment key for the run in {path}: give it (--key) to nodes started on other hosts")
    key_of(path)                                       # readable, or ValueError naming the file
    return Path(path)


class DiedTooOften(Exception):
    """A node ended more than RESTARTS times."""


class Shared:
    """The nodes of a run or a campaign that serve every run (the archive, learners,
    workers), each started again under its name when it ends, RESTARTS times at most:
    the managers and learners hand what a dead one held to others, so a long run goes on
    after a crash instead of waiting for nodes that are gone."""

    def __init__(self, start: Callable[[list[str]], subprocess.Popen], args: dict[str, list[str]]):
        self.start, self.args, self.restarts = start, args, Counter()
        self.processes = {name: start(command) for name, command in args.items()}

    def keep(self, say: Callable[[str], None]) -> None:
        """Start again each node that ended, saying so; DiedTooOften for one that ended
        more than RESTARTS times."""
        for name, process in self.processes.items():
            if process.poll() is None:
                continue
            self.ended(name, process, say)
            self.processes[name] = self.start(self.args[name])

    def ended(self, name: str, process: subprocess.Popen, say: Callable[[str], None]) -> None:
        """Count that the node `name` ended and is to start again (a recorder, which its
        caller starts, is counted here too), and say so; DiedTooOften past RESTARTS."""
        self.restarts[name] += 1
        if self.restarts[name] > RESTARTS:
            raise DiedTooOften(f"{name} died {self.restarts[name]} times")
        say(f"{name} ended (exit {process.returncode}); starting another ({self.restarts[name]} of {RESTARTS})")


def shared_args(tag: str, workers: int, learners: int, slots: int) -> dict[str, list[str]]:
    """The commands of the archive, `workers` workers and `learners` learners, by name."""
    args = {"the archive": [_executable("vsr-archive"), "--ros-args", "-r", f"__node:=archive_{tag}"]}
    args |= {f"worker {i}": [_executable("vsr-worker"), "--name", f"worker_{tag}_{i}"] for i in range(workers)}
    return args | {f"learner {i}": [_executable("vsr-learner"), "--name", f"learner_{tag}_{i}", "--slots", str(slots)]
                   for i in range(learners)}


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
    parser.add_argument("--verify", type=float, default=EXTRA["verify"], metavar="F",
                        help=f"the fraction of results whose best sample a worker evaluates again before it is "
                             f"accepted (default {EXTRA['verify']}: one episode per verified result)")
    add_discovery_option(parser)
    parser.add_argument("--key", type=Path, metavar="FILE",
                        help=f"the deployment key every node signs with (default: ${ENV}, else OUT/{KEY}, "
                             f"made for the run)")
    options = parser.parse_args(argv)
    if options.resume:
        config, run_id = resumed(parser, options)
    else:
        options, config = parse_run_args(parser, argv)
        run_id = uuid.uuid4().hex
        if not options.no_record and (options.out / BAG).exists():
            parser.error(f"{options.out / BAG} exists: a run was recorded there; --resume {options.out} "
                         f"or choose another --out")
    if not 0 <= options.verify <= 1:
        parser.error(f"--verify is a fraction of the results, in [0, 1]; got {options.verify}")
    if options.learners < 0 or options.workers < 0:
        parser.error("--learners and --workers must be >= 0")
    slots = options.slots or (options.learners and default_slots(config.pop, options.learners, options.workers))
    server, own = discovery_server(parser, options.discovery_server)
    options.out.mkdir(parents=True, exist_ok=True)
    try:
        key_file = the_key(options.key, options.out)
    except ValueError as error:
        parser.error(str(error))
    log = open(options.out / "nodes.log", "a" if options.resume else "w")
    children = os.environ | {PARENT: str(os.getpid())}     # each node ends when this process does
    own_server = use_discovery_server(server, own, children, log)
    tag = run_id[:8]

    def start(args, *ros_args):
        return subprocess.Popen(args[:1] + ["--key", str(key_file)] + args[1:] + list(ros_args), stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True, env=children)

    bag = options.out / BAG
    record = [] if options.no_record else [_executable("vsr-recorder"), "--out", str(bag), "--run", run_id,
                                           "--name", f"recorder_{tag}"]
    # A resumed run's recorder starts once the manager has read the bag and published the
    # run (it would otherwise find the file being appended); what the manager publishes
    # meanwhile is latched, so none of it is lost.
    recorder = start(record) if record and not options.resume else None
    shared = Shared(start, shared_args(tag, options.workers, options.learners, slots))
    manager = start(manager_arguments(config, options.out, run_id, options.resume and options.out / BAG,
                                      verify=options.verify), "-r", f"__node:=manager_{tag}")
    if not options.learners or not options.workers:
        reach = f"<this host's address>:{DISCOVERY_PORT}" if own else server
        print(f"no {'learners' if not options.learners else 'workers'} here: the run waits for those of other "
              f"hosts (ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}"
              f"{', ROS_DISCOVERY_SERVER=' + reach if server else ''}, --key {key_file})", flush=True)

    rclpy.init()
    node = rclpy.create_node("launcher")
    trust = Trust(node, key_of(key_file))
    live = sys.stdout.isatty()          # one line rewritten in a terminal, a line per update elsewhere
    trust.subscription(RunStatus, topics.STATUS, lambda s: s.run == run_id and print(
        "\r" + progress(s) + "\033[K" if live else progress(s), end="" if live else "\n", flush=True),
        topics.STATUS_QOS)
    announced = []
    trust.subscription(Run, topics.RUN, lambda r: r.run == run_id and announced.append(r), topics.RUN_QOS)
    interrupted = False

    def say(said: str) -> None:
        print("\n" + said, flush=True)
    try:
        while manager.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.1)
            if record and (recorder is None or recorder.poll() not in (None, 0)) and announced:
                if recorder is not None:                        # it died: a new one appends to the bag
                    shared.ended("the recorder", recorder, say)
                    try:
                        recover(bag)
                    except (OSError, ValueError) as error:
                        print(f"the bag cannot be recovered: {error}", file=sys.stderr)
                recorder = start(record + (["--append"] if bag.exists() else []))
            shared.keep(say)
    except DiedTooOften as error:
        interrupted = True
        print(f"{error}: stopping the run", file=sys.stderr)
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
        stop(own_server + list(shared.processes.values()) + [manager] + ([recorder] if recorder else []))
        node.destroy_node()
        rclpy.try_shutdown()
        log.close()
    print()
    if interrupted:
        print(f"the run was interrupted; node output in {options.out}/nodes.log", file=sys.stderr)
        return 130
    if manager.returncode != 0:
        print(f"the manager failed (exit {manager.returncode}): see {options.out}/nodes.log", file=sys.stderr)
        return manager.returncode
    missing = not options.no_record and incomplete(bag, run_id)
    if missing:
        print(f"the run finished, but its bag {bag} is not whole: {missing}", file=sys.stderr)
        return 1
    print(f"results in {options.out}/ (generations.csv, result.json, run.log; node output in nodes.log"
          f"{'' if options.no_record else '; the bag of the run in ' + BAG})")
    return 0


def incomplete(bag: Path, run_id: str) -> str:
    """What the bag of a finished run lacks ('' if nothing): every generation's bodies,
    figures and results must be in it, for --resume, vsr-replay and vsr-analyze."""
    try:
        log = read_run(bag, run_id, results="none")
    except IncompleteBag:
        return "it was not closed (vsr-bag recover mends it)"
    except ValueError as error:
        return str(error)
    if not log.finished:
        return f"generation {log.last_complete() + 1} of {log.config.gens} is not complete in it"
    if topics.RUN_EXTRAS not in check(bag).topics:
        return f"it has no {topics.RUN_EXTRAS} (the run's fixed bodies and teacher samples)"
    return ""
