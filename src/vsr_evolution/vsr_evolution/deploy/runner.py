"""The runner: planned runs scheduled on one node pool, up to `in_flight` at once, in the
one rclpy context of the process that starts them. A vsr-launch is a runner of one run,
whose manager and recorder are processes; a vsr-campaign one of many, hosted in its own
process. It hears every run's status, starts again what dies, reports
progress through one callback, and stops every process it started when it ends. As a
node's, its process prints the stacks of its threads on `kill -USR1`."""
import faulthandler
import os
import signal
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Callable

import rclpy
from rclpy.signals import SignalHandlerOptions

from vsr_evolution.core.run import RunConfig
from vsr_evolution.core.runlog import RunLog
from vsr_evolution.deploy.flight import Failed, Flight, resume_point
from vsr_evolution.deploy.folder import RunFolder
from vsr_evolution.deploy.hosted import Host, HostedFlight
from vsr_evolution.deploy.pool import (
    DISCOVERY_PORT,
    Children,
    DiedTooOften,
    Pool,
    PoolSettings,
    executable,
    pool_commands,
    stop,
)
from vsr_msgs.msg import CampaignStatus, Heartbeat, RunStatus
from vsr_msgs_py import topics
from vsr_msgs_py.signing import Key
from vsr_msgs_py.spin import signals_shut_down
from vsr_msgs_py.text import plural
from vsr_msgs_py.trust import Trust

STATUS_PERIOD = 1.0          # seconds between progress reports
HEARD = topics.heard(topics.STATUS_QOS)    # the status of every run in flight


@dataclass
class Scheduled:
    """A run to run: its settings (or a way to get them once the runs it depends on are
    done), its folder, and what its bag gives back if it was read already."""
    config: RunConfig
    folder: RunFolder
    jobs: int
    ready: Callable[[set], bool] = lambda done: True      # given the folders of the finished runs
    resolve: Callable[[], RunConfig] | None = None       # the settings, once ready (a later stage's bodies)
    resumed: RunLog | None = None
    run_id: str | None = None                            # None: a new one (a resumed run keeps its own)


@dataclass
class Progress:
    """What is done: the finished runs (before this session and in it) and the runs in flight."""
    jobs_total: int
    episodes_total: int
    runs_total: int
    jobs_finished: int = 0
    episodes_finished: int = 0
    runs_done: int = 0
    session_episodes: int = 0            # episodes learned this session by runs finished in it
    flights: dict = field(default_factory=dict)      # run id -> Flight or HostedFlight
    done: set = field(default_factory=set)           # the folders of the finished runs

    def count(self, run: Scheduled, episodes: int) -> None:
        """Count a finished run."""
        self.done.add(run.folder.path)
        self.runs_done += 1
        self.jobs_finished += run.jobs
        self.episodes_finished += episodes

    def status(self, name: str, elapsed: float) -> CampaignStatus:
        """The progress as a campaign's status; its ETA counts episodes (a later stage's
        job is longer) learned this session, not those the bags of resumed runs gave back."""
        flights = [f for f in self.flights.values() if f.last]
        jobs = self.jobs_finished + sum(f.last.jobs_done for f in flights)
        episodes = self.episodes_finished + sum(f.last.episodes for f in flights)
        learned = self.session_episodes + sum(max(f.last.episodes - f.replayed, 0) for f in flights)
        return CampaignStatus(campaign=name, runs_done=self.runs_done, runs_in_flight=len(self.flights),
                              runs_total=self.runs_total, jobs_done=jobs, jobs_total=self.jobs_total,
                              episodes=episodes, episodes_per_s=learned / elapsed if elapsed > 0 else 0.0,
                              elapsed=elapsed,
                              eta=elapsed / learned * (self.episodes_total - episodes) if learned else float("nan"))


class Joining:
    """Whether every learner and worker of the pool, started at `started`, has beaten once:
    heard until then, not after (a pool of a thousand workers beats a thousand times a second)."""

    def __init__(self, node, trust: Trust, tag: str, settings: PoolSettings, started: float):
        self.node, self.started, self.said = node, started, False
        self.wanted = {kind: count for kind, count in (("learner", settings.learners), ("worker", settings.workers))
                       if count}
        self.tag = tag
        self.heard: set[str] = set()
        self.subscriptions = [trust.subscription(Heartbeat, topic, self._beat, topics.HEARTBEAT_QOS)
                              for topic in (topics.LEARNERS, topics.WORKERS)] if self.wanted else []

    def _beat(self, beat: Heartbeat) -> None:
        if any(beat.server.startswith(f"/{kind}_{self.tag}_") for kind in self.wanted):
            self.heard.add(beat.server)

    def announcement(self) -> str:
        """Once, when all are up: the line that says so ('' before and after)."""
        if self.said or not self.wanted or any(
                sum(server.startswith(f"/{kind}_{self.tag}_") for server in self.heard) < count
                for kind, count in self.wanted.items()):
            return ""
        self.said = True
        for subscription in self.subscriptions:
            self.node.destroy_subscription(subscription)
        counts = " and ".join(plural(count, kind) for kind, count in self.wanted.items())
        return f"{counts} up after {time.monotonic() - self.started:.1f} s"


class Runner:
    """Runs scheduled runs on a pool of its own, as the node `name`_`tag`; `report(status,
    heard)` is called every STATUS_PERIOD with the status (named `label`) of all the runs
    (heard None), and with each run status heard. With `hosted`, each run's manager and
    recorder are nodes of this process (HostedFlight), else processes (Flight)."""

    def __init__(self, settings: PoolSettings, key_file: Path, key: Key, log_folder: Path, tag: str,
                 in_flight: int, bodies_in_flight: int, name: str, label: str, say: Callable[[str], None],
                 report: Callable[[CampaignStatus, RunStatus | None], None], record: bool = True,
                 publish: bool = True, hosted: bool = False):
        self.settings, self.key_file, self.key, self.tag = settings, key_file, key, tag
        self.log_folder, self.in_flight, self.bodies_in_flight = log_folder, in_flight, bodies_in_flight
        self.name, self.label, self.say, self.report = name, label, say, report
        self.record, self.publish, self.hosted = record, publish, hosted
        self.scheduled: dict[str, Scheduled] = {}        # run id -> the run in flight

    def run(self, pending: list[Scheduled], progress: Progress) -> int:
        """Run `pending` to their ends: 0, 1 if a run or node failed (what is finished is
        kept), 130 if interrupted."""
        faulthandler.register(signal.SIGUSR1, all_threads=True)
        server, own = self.settings.server()
        children = Children(self.key_file, server)
        logs: dict[Path, object] = {}
        self.log_folder.mkdir(parents=True, exist_ok=True)

        def log_of(folder: Path):
            """One handle a log file, appended to (vsr-launch's run and pool share one)."""
            if folder not in logs:
                logs[folder] = open(RunFolder(folder).nodes_log, "a")
            return logs[folder]
        begun = time.monotonic()
        pool, own_server = self._pool(children, log_of(self.log_folder), server, own)
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node(f"{self.name}_{self.tag}")
        trust = Trust(node, self.key)
        flights = progress.flights
        host = Host(node.context, self.key) if self.hosted else None
        start = partial(HostedFlight.start, host) if host else partial(Flight.start, children)

        def heard(status: RunStatus) -> None:
            flight = flights.get(status.run)
            if flight is not None:
                flight.last = status
                self.report(progress.status(self.label, time.monotonic() - started), status)
        trust.subscription(RunStatus, topics.STATUS, heard, HEARD)
        publish = trust.publisher(CampaignStatus, topics.CAMPAIGN, topics.CAMPAIGN_QOS) if self.publish else None
        started, told, code = time.monotonic(), 0.0, 0
        joining = Joining(node, trust, self.tag, self.settings, begun)
        with signals_shut_down(watchdog=False):
            try:
                while pending or flights:
                    rclpy.spin_once(node, timeout_sec=0.1)
                    self._take_off(pending, progress, start, log_of)
                    for flight in list(flights.values()):
                        if flight.finished(pool, self.say):
                            del flights[flight.run_id]
                            self._finish(flight, progress)
                    pool.keep(self.say)
                    said = joining.announcement()
                    if said:
                        self.say(said)
                    if time.monotonic() - told >= STATUS_PERIOD or not (pending or flights):
                        told = time.monotonic()
                        status = progress.status(self.label, told - started)
                        self.report(status, None)
                        if publish:
                            publish(status)
            except Exception as failure:      # once a signal shut the context down, rclpy calls raise
                interrupted = not node.context.ok()
                if not (interrupted or isinstance(failure, (Failed, DiedTooOften))):
                    raise
                self.say("interrupted: stopping the nodes" if interrupted else str(failure))
                code = 130 if interrupted else 1
            finally:
                stop([p for f in flights.values() for p in f.processes()] + own_server + list(pool.processes.values()))
                if host:
                    host.close()
                node.destroy_node()
                rclpy.try_shutdown()
                for log in logs.values():
                    log.close()
        return code

    def _pool(self, children: Children, log, server: str | None, own: bool) -> tuple[Pool, list]:
        """Start the pool's nodes (and a discovery server of our own, in the list), logging into `log`."""
        own_server = [children.start([executable("vsr-discovery"), "--port", str(DISCOVERY_PORT)], log,
                                     keyed=False)] if own else []
        slots = self.settings.slots_for(self.bodies_in_flight)
        pool = Pool(lambda command: children.start(command, log),
                    pool_commands(self.tag, self.settings.workers, self.settings.learners, slots))
        if not self.settings.learners or not self.settings.workers:
            reach = f"<this host's address>:{DISCOVERY_PORT}" if own else server
            self.say(f"no {'learners' if not self.settings.learners else 'workers'} here: the run waits for those "
                     f"of other hosts (ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}"
                     f"{', ROS_DISCOVERY_SERVER=' + reach if server else ''}, --key {self.key_file})")
        return pool, own_server

    def _take_off(self, pending: list[Scheduled], progress: Progress, start, log_of) -> None:
        """Start pending runs that are ready while fewer than `in_flight` fly; Failed if none
        flies and the pending ones wait for runs that are not finished."""
        while len(progress.flights) < self.in_flight:
            run = next((r for r in pending if r.ready(progress.done)), None)
            if run is None:
                break
            pending.remove(run)
            flight = self._launch(run, start, log_of)
            progress.flights[flight.run_id] = flight
        if pending and not progress.flights:
            raise Failed(f"{pending[0].folder.path} waits for runs that are not finished")

    def _launch(self, run: Scheduled, start: Callable[..., Flight | HostedFlight], log_of) -> Flight | HostedFlight:
        """Start a run's flight with `start` (Flight.start or HostedFlight.start, bound to what it starts on)."""
        if run.resolve:
            try:
                run.config = run.resolve()
            except (OSError, ValueError, KeyError) as error:
                raise Failed(f"cannot take the bodies of {run.folder.path} from its evolution runs: {error!r}") \
                    from None
        # A hosted manager is handed the log its bag is read into, once: a paper-size bag is 1.3 GB.
        resumed = run.resumed or resume_point(run.folder, run.config, self.say,
                                              results="resume" if self.hosted else "none")
        run.folder.path.mkdir(parents=True, exist_ok=True)
        flight = start(run.config, run.folder, self.settings.verify, log_of(run.folder.path), resumed, run.run_id,
                       record=self.record)
        self.scheduled[flight.run_id] = run
        return flight

    def _finish(self, flight: Flight | HostedFlight, progress: Progress) -> None:
        """Count a run that finished this session, and what it learned in it."""
        if self.record:
            flight.folder.mark(flight.config)
        episodes = flight.folder.episodes()
        progress.count(self.scheduled.pop(flight.run_id), episodes)
        progress.session_episodes += episodes - flight.replayed
        self.say(f"finished {flight.folder.path}")
