"""vsr-campaign: the runs of a campaign (a file, or a preset: paper, small, smoke; see
vsr_evolution.campaign.plan and the README's "Campaigns") on one pool of nodes: one archive,
L learners and W simulation workers serve every run, and up to `in_flight` runs (each
its manager and recorder) are in flight at once, so that the pool keeps busy while a
run waits at its generation barrier. Each run's files (generations.csv, result.json,
run.log, its bag, nodes.log; finished.json once its bag is found whole) go to
DIR/<stage>/<task>/<strategy>/seed<k>/; its
generations.csv and result.json are vsr-evolve's with the same options, byte for byte.
A later stage's run starts once the evolution runs whose best bodies it learns on are
finished (vsr_evolution.campaign.plan says which).
DIR/campaign.yaml holds the resolved settings, DIR/analysis/ the figures and tests of
vsr-analyze at the end.
One live progress line (runs, jobs, episodes, rate, ETA) goes to the terminal, and the
same to /vsr/campaign (vsr_msgs/CampaignStatus) for remote watching. Stopped or killed,
`vsr-campaign --resume DIR` goes on: finished runs are kept as they are, unfinished
ones go on from their bags, and the files at the end are those of an uninterrupted
campaign. A node that dies is started again, as vsr-launch does. More learners and
workers can join from other hosts with the key
(DIR/key, or --key); `--discovery-server` runs the campaign without multicast, as
vsr-launch's does.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import time
import uuid
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from tqdm import tqdm

from vsr_evolution.cli import analyze as analyze_cli
from vsr_evolution.campaign.plan import FILE, PRESETS, Campaign, PlannedRun, difference, given, read, write
from vsr_evolution.cli.launch import (BAG, STOP_GRACE, DiedTooOften, Shared, _executable,
                                      add_discovery_option, default_slots, discovery_server, incomplete,
                                      manager_arguments, recovered, shared_args, stop, the_key,
                                      use_discovery_server)
from vsr_evolution.core.runlog import read_run
from vsr_evolution.core.settings import EXTRA
from vsr_msgs.msg import CampaignStatus, Run, RunStatus
from vsr_msgs_py import topics
from vsr_msgs_py.bag import IncompleteBag, check, recover
from vsr_msgs_py.convert import seconds
from vsr_msgs_py.signing import ENV, key_of
from vsr_msgs_py.spin import PARENT
from vsr_msgs_py.trust import Trust
from vsr_sim.body import to_text

STATUS_PERIOD = 1.0          # seconds between progress updates (bar and topic)
LINE_PERIOD = 30.0           # seconds between progress lines when the output is not a terminal
HEARD = topics.latched(100)  # status and run messages of many managers at once: none lost to a depth of 1
FINISHED = "finished.json"   # in a run's folder: its bag's files when the campaign found them whole


def say(said: str) -> None:
    """A line above the progress bar."""
    tqdm.write(said, file=sys.stderr)


class Failed(Exception):
    """A run that cannot go on: the campaign stops (what is finished is kept)."""


@dataclass
class Flight:
    """A run in flight: its manager, its recorder, and what was heard of it."""
    planned: PlannedRun
    run_id: str
    manager: subprocess.Popen
    recorder: subprocess.Popen | None    # None until a resumed run's manager has announced it
    log: object
    ended: float | None = None           # when its manager exited 0
    replayed: int = 0                    # the episodes its bag gives back (a resumed run's)
    last: RunStatus | None = None


@dataclass
class Progress:
    jobs_finished: int = 0               # jobs and episodes of the finished runs
    episodes_finished: int = 0
    runs_done: int = 0
    session_episodes: int = 0            # episodes learned this session by runs finished in it
    flights: dict = field(default_factory=dict)      # run id -> Flight
    done: set = field(default_factory=set)           # the folders of the finished runs

    def count(self, planned: PlannedRun, episodes: int) -> None:
        """Count a finished run."""
        self.done.add(planned.folder)
        self.runs_done += 1
        self.jobs_finished += planned.jobs
        self.episodes_finished += episodes

    def finish(self, flight: Flight, episodes: int) -> None:
        """Count a run that finished this session, and what it learned in it."""
        self.count(flight.planned, episodes)
        self.session_episodes += episodes - flight.replayed


def settle(parser: argparse.ArgumentParser, options) -> tuple[Path, Campaign]:
    """The campaign's folder and settings; a bad file, a folder that is not the
    campaign's or would be overwritten ends the program before anything starts."""
    try:
        if options.resume:
            if options.out:
                parser.error("give --out for a new campaign or --resume for one that was stopped, not both")
            folder = options.resume
            if not (folder / FILE).exists():
                parser.error(f"{folder} is not a campaign's folder: it has no {FILE}")
            campaign = read(folder / FILE)
            if options.campaign:
                other = difference(campaign, given(options.campaign))
                if other:
                    parser.error(f"{folder} is a campaign of other settings than {options.campaign} ({other}: the "
                                 f"folder's first); resume it without naming a campaign, or choose another folder")
            return folder, campaign
        if not options.campaign or not options.out:
            parser.error(f"give a campaign (a file, or one of {', '.join(PRESETS)}) and --out DIR, or --resume DIR")
        campaign = given(options.campaign)
    except ValueError as error:
        parser.error(str(error))
    folder = options.out
    if folder.exists() and not folder.is_dir():
        parser.error(f"{folder} is a file: a campaign needs a folder of its own")
    if (folder / FILE).exists():
        parser.error(f"{folder} holds a campaign already: --resume {folder} goes on with it")
    if folder.exists() and any(folder.iterdir()):
        parser.error(f"{folder} is not empty: a new campaign needs a folder of its own")
    folder.mkdir(parents=True, exist_ok=True)
    write(campaign, folder)
    return folder, campaign


def finished(out: Path, planned: PlannedRun) -> int | None:
    """The episodes of a run whose files are written and whose bag is whole, None if it
    is not finished; ValueError if its bag is another run's. A bag found whole once is
    not read again while its files are unchanged (FINISHED says so): a paper-size run's
    bag is 1.3 GB."""
    if (out / "result.json").exists() and marked(out, planned):
        return episodes_of(out)
    try:
        log = read_run(out / BAG, results="none")
        episodes = episodes_of(out)
    except Exception:          # no bag, a killed or broken one, no files yet: resumed (or started) later
        return None
    if log.config != planned.config:
        raise ValueError(f"{out / BAG} is the bag of another run ({log.config}), not of {planned.folder}")
    if not (log.finished and (out / "result.json").exists()):
        return None
    mark(out, planned)
    return episodes


def bag_files(bag: Path) -> dict:
    """The files of a bag, each with its size and modification time."""
    return {path.name: [path.stat().st_size, path.stat().st_mtime_ns] for path in sorted(bag.iterdir())}


def mark(out: Path, planned: PlannedRun) -> None:
    """Say in the run's folder that its bag, as its files are now, is a finished bag of its run."""
    (out / FINISHED).write_text(json.dumps({"config": planned.config.as_dict(), "bag": bag_files(out / BAG)},
                                           indent=1) + "\n")


def marked(out: Path, planned: PlannedRun) -> bool:
    """True if the run's folder says its bag, as its files are now, is a finished bag of its run."""
    try:
        said = json.loads((out / FINISHED).read_text())
        return said == {"config": planned.config.as_dict(), "bag": bag_files(out / BAG)}
    except (OSError, ValueError):
        return False


def ready(planned: PlannedRun, done: set) -> bool:
    """True when the runs whose best bodies a run takes are finished (or it takes none)."""
    return all(source in done for group in planned.sources for source in group)


def best_in(folder: Path):
    """The `best` of PlannedRun.resolved: (q*, body text) of a finished run of the campaign."""
    def best(run: Path) -> tuple[float, str]:
        result = json.loads((folder / run / "result.json").read_text())
        return result["q_star"], to_text(np.array(result["body"]))
    return best


def strays(folder: Path, runs: list[PlannedRun]) -> list[Path]:
    """The run folders of `folder` (stage/task/strategy/seed<k>/ with a bag) that its plan
    does not name: an earlier layout's, which the campaign neither uses nor removes."""
    planned = {folder / run.folder for run in runs}
    return sorted(bag.parent for bag in folder.glob(f"*/*/*/seed*/{BAG}") if bag.parent not in planned)


def episodes_of(out: Path) -> int:
    """The episodes of a run whose files are written (the last row of its generations.csv)."""
    return int((out / "generations.csv").read_text().splitlines()[-1].rsplit(",", 1)[1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="vsr-campaign", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("campaign", nargs="?", help=f"a campaign file, or a preset: {', '.join(PRESETS)}")
    parser.add_argument("--out", type=Path, metavar="DIR", help="the new campaign's folder (new or empty)")
    parser.add_argument("--resume", type=Path, metavar="DIR", help="go on with the campaign of DIR")
    parser.add_argument("--learners", type=int, default=1, help="learner processes (default 1)")
    parser.add_argument("--workers", type=int, default=os.cpu_count(),
                        help=f"simulation-worker processes (default: the cores, {os.cpu_count()})")
    parser.add_argument("--slots", type=int, default=0,
                        help="bodies each learner learns at once (default: its share of the runs in flight)")
    parser.add_argument("--verify", type=float, default=EXTRA["verify"], metavar="F",
                        help=f"the fraction of results a worker checks again (default {EXTRA['verify']})")
    parser.add_argument("--key", type=Path, metavar="FILE",
                        help=f"the deployment key (default: ${ENV}, else DIR/key, made for the campaign)")
    add_discovery_option(parser)
    options = parser.parse_args(argv)
    if options.learners < 0 or options.workers < 0 or options.slots < 0:
        parser.error("--learners, --workers and --slots must be >= 0")
    if not 0 <= options.verify <= 1:
        parser.error(f"--verify is a fraction of the results, in [0, 1]; got {options.verify}")
    server = discovery_server(parser, options.discovery_server)
    if options.key or os.environ.get(ENV):
        try:
            key_of(options.key or os.environ[ENV])       # readable before anything is written
        except ValueError as error:
            parser.error(str(error))
    folder, campaign = settle(parser, options)
    key_file = the_key(options.key, folder)
    runs = campaign.runs()
    for stray in strays(folder, runs):
        print(f"vsr-campaign: {stray} is not a run of this campaign's plan (an earlier layout's?): left as it is, "
              f"not used", file=sys.stderr)
    progress, pending = Progress(), deque()
    for planned in runs:
        try:
            if ready(planned, progress.done):
                planned = planned.resolved(best_in(folder))
                episodes = finished(folder / planned.folder, planned)
            else:
                episodes = None           # its bodies are not evolved yet
        except (OSError, ValueError, KeyError) as error:
            print(f"vsr-campaign: {error}; nothing was started", file=sys.stderr)
            return 1
        if episodes is None:
            pending.append(planned)
        else:
            progress.count(planned, episodes)
    print(f"campaign {folder}: {len(runs)} runs, {progress.runs_done} finished, {len(pending)} to run "
          f"({campaign.in_flight} at once)", flush=True)
    if pending:
        pool = Pool(folder, campaign, options, key_file, server)
        code = pool.run(pending, progress, sum(r.jobs for r in runs), sum(r.jobs * r.config.evals for r in runs),
                        len(runs))
        if code:
            return code
    return analyze_cli.main([str(folder)])


class Pool:
    """The campaign's nodes: the shared archive, learners and workers, and the manager
    and recorder of each run in flight."""

    def __init__(self, folder: Path, campaign: Campaign, options, key_file: Path, server: tuple):
        self.folder, self.campaign, self.key_file, self.verify = folder, campaign, key_file, options.verify
        self.env = os.environ | {PARENT: str(os.getpid())}     # each node ends when this process does
        self.log = open(folder / "nodes.log", "a")
        own_server = use_discovery_server(*server, self.env, self.log)
        self.tag = uuid.uuid4().hex[:8]
        runs = campaign.runs()
        in_flight = min(campaign.in_flight, len(runs))
        pop = max(r.config.pop for r in runs)
        slots = options.slots or (options.learners and default_slots(pop * in_flight, options.learners,
                                                                     options.workers))
        self.own_server = own_server
        self.shared = Shared(lambda args: self.start(args, self.log),
                             shared_args(self.tag, options.workers, options.learners, slots))

    def start(self, args, log, *ros_args) -> subprocess.Popen:
        return subprocess.Popen(args[:1] + ["--key", str(self.key_file)] + args[1:] + list(ros_args), stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True, env=self.env)

    def recorder(self, flight: Flight, append: bool) -> subprocess.Popen:
        bag = self.folder / flight.planned.folder / BAG
        return self.start([_executable("vsr-recorder"), "--out", str(bag), "--run", flight.run_id,
                           "--name", f"recorder_{flight.run_id[:8]}"] + (["--append"] if append else []), flight.log)

    def launch(self, planned: PlannedRun) -> Flight:
        """Start a run: afresh, or from its bag if it has one."""
        try:
            planned = planned.resolved(best_in(self.folder))
        except (OSError, ValueError, KeyError) as error:
            raise Failed(f"cannot take the bodies of {planned.folder} from its evolution runs: {error!r}") from None
        out = self.folder / planned.folder
        out.mkdir(parents=True, exist_ok=True)
        bag, run_id, replayed = out / BAG, uuid.uuid4().hex, 0
        if bag.exists():
            try:
                held = recovered_info(bag).topics
                if topics.RUN not in held or (topics.RUN_EXTRAS not in held and topics.RESULTS not in held):
                    shutil.rmtree(bag)
                    say(f"{bag} held no run (its recorder was killed first): {planned.folder} starts afresh")
                else:
                    log = recovered(bag)
                    if log.config != planned.config:
                        raise Failed(f"{bag} is the bag of another run ({log.config}), not of {planned.folder}")
                    run_id, replayed = log.run, len(log.learned) * planned.config.evals
            except Failed:
                raise
            except Exception as error:        # whatever the reader says of a broken bag, said as such
                raise Failed(f"cannot resume {planned.folder} from {bag}: {error}") from None
        resumed = bag.exists()
        log = open(out / "nodes.log", "a")
        manager = self.start(manager_arguments(planned.config, out, run_id, bag if resumed else None,
                                               verify=self.verify), log, "-r", f"__node:=manager_{run_id[:8]}")
        flight = Flight(planned, run_id, manager, None, log, replayed=replayed)
        if not resumed:
            flight.recorder = self.recorder(flight, append=False)
        return flight

    def run(self, pending: deque, progress: Progress, jobs_total: int, episodes_total: int, runs_total: int) -> int:
        rclpy.init()
        node = rclpy.create_node(f"campaign_{self.tag}")
        trust = Trust(node, key_of(self.key_file))
        flights = progress.flights

        def heard(status: RunStatus) -> None:
            flight = flights.get(status.run)
            if flight is not None:
                flight.last = status
        trust.subscription(RunStatus, topics.STATUS, heard, HEARD)
        announced: set[str] = set()
        trust.subscription(Run, topics.RUN, lambda r: announced.add(r.run), HEARD)
        publish = trust.publisher(CampaignStatus, topics.CAMPAIGN, topics.CAMPAIGN_QOS)
        live = sys.stderr.isatty()       # a bar in a terminal; elsewhere a line every LINE_PERIOD
        bar = tqdm(total=jobs_total, initial=progress.jobs_finished, unit="robot", desc="campaign", file=sys.stderr,
                   dynamic_ncols=True, disable=not live,
                   bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} robots, {postfix}")
        started, told, printed, code = time.monotonic(), 0.0, 0.0, 0
        try:
            while pending or flights:
                rclpy.spin_once(node, timeout_sec=0.1)
                while len(flights) < self.campaign.in_flight:
                    planned = next((p for p in pending if ready(p, progress.done)), None)
                    if planned is None:
                        break
                    pending.remove(planned)
                    flight = self.launch(planned)
                    flights[flight.run_id] = flight
                if pending and not flights:
                    raise Failed(f"{pending[0].folder} waits for runs that are not finished: {pending[0].sources}")
                for flight in list(flights.values()):
                    if self.tend(flight, announced):
                        del flights[flight.run_id]
                        flight.log.close()
                        mark(self.folder / flight.planned.folder, flight.planned)
                        progress.finish(flight, episodes_of(self.folder / flight.planned.folder))
                        say(f"finished {flight.planned.folder}")
                self.shared.keep(say)
                if time.monotonic() - told >= STATUS_PERIOD or not (pending or flights):
                    told = time.monotonic()
                    status = self.status(progress, jobs_total, episodes_total, runs_total, told - started)
                    bar.update(status.jobs_done - bar.n)
                    bar.set_postfix_str(f"runs {status.runs_done}/{runs_total} ({status.runs_in_flight} in flight), "
                                        f"episodes {status.episodes}, {status.episodes_per_s:.2f}/s, "
                                        f"elapsed {seconds(status.elapsed)}, ETA {seconds(status.eta)}", refresh=True)
                    if not live and (told - printed >= LINE_PERIOD or not (pending or flights)):
                        printed = told
                        print(line(status), file=sys.stderr, flush=True)
                    publish(status)
        except (Failed, DiedTooOften) as failure:
            print(f"\nvsr-campaign: {failure}; what is finished is kept: --resume {self.folder} goes on",
                  file=sys.stderr)
            code = 1
        except (KeyboardInterrupt, ExternalShutdownException):
            print(f"\ninterrupted: stopping the nodes; --resume {self.folder} goes on", file=sys.stderr)
            code = 130
        finally:
            bar.close()
            stop([f.manager for f in flights.values()] + [f.recorder for f in flights.values() if f.recorder]
                 + self.own_server + list(self.shared.processes.values()))
            node.destroy_node()
            rclpy.try_shutdown()
            self.log.close()
        return code

    def tend(self, flight: Flight, announced: set) -> bool:
        """True once the run has finished and its bag is whole; Failed if it cannot go on."""
        where = self.folder / flight.planned.folder
        if flight.recorder is None and flight.run_id in announced:      # a resumed run is read: record it
            flight.recorder = self.recorder(flight, append=True)
        if flight.recorder is not None and flight.recorder.poll() not in (None, 0) and flight.manager.poll() is None:
            # A dead recorder: another appends to the bag.
            self.shared.ended(f"the recorder of {flight.planned.folder}", flight.recorder, say)
            if (where / BAG).exists():
                try:
                    recovered_info(where / BAG)
                except Exception as error:
                    raise Failed(f"the bag of {flight.planned.folder} cannot be recovered: {error}") from None
            flight.recorder = self.recorder(flight, append=(where / BAG).exists())
        code = flight.manager.poll()
        if code is None:
            return False
        if code != 0:
            raise Failed(f"the manager of {flight.planned.folder} failed (exit {code}): see {where}/nodes.log")
        flight.ended = flight.ended or time.monotonic()
        if flight.recorder is None or flight.recorder.poll() is None:    # it stops once it has the run's end
            if time.monotonic() - flight.ended < STOP_GRACE:
                return False
            if flight.recorder is not None:
                stop([flight.recorder])
        missing = incomplete(where / BAG, flight.run_id)
        if missing:
            raise Failed(f"{flight.planned.folder} finished, but its bag is not whole: {missing}")
        return True

    def status(self, progress: Progress, jobs_total: int, episodes_total: int, runs_total: int,
               elapsed: float) -> CampaignStatus:
        """The campaign's progress; its ETA counts episodes (a later stage's job is longer)."""
        flights = progress.flights.values()
        jobs = progress.jobs_finished + sum(f.last.jobs_done for f in flights if f.last)
        episodes = progress.episodes_finished + sum(f.last.episodes for f in flights if f.last)
        # Learned this session: not what the bags of resumed runs gave back.
        learned = sum(max(f.last.episodes - f.replayed, 0) for f in flights if f.last)
        learned += progress.session_episodes
        return CampaignStatus(campaign=str(self.folder.resolve()), runs_done=progress.runs_done,
                              runs_in_flight=len(progress.flights), runs_total=runs_total, jobs_done=jobs,
                              jobs_total=jobs_total, episodes=episodes,
                              episodes_per_s=learned / elapsed if elapsed > 0 else 0.0, elapsed=elapsed,
                              eta=elapsed / learned * (episodes_total - episodes) if learned else float("nan"))


def line(status: CampaignStatus) -> str:
    """The progress line of a log file."""
    return (f"runs {status.runs_done}/{status.runs_total} ({status.runs_in_flight} in flight), "
            f"jobs {status.jobs_done}/{status.jobs_total}, episodes {status.episodes} "
            f"({status.episodes_per_s:.2f}/s), elapsed {seconds(status.elapsed)}, ETA {seconds(status.eta)}")


def recovered_info(bag: Path):
    """The BagInfo of a bag, recovered first if its writer was killed."""
    try:
        return check(bag)
    except IncompleteBag:
        recover(bag)
        return check(bag)
