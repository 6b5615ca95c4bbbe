"""Episode round trips per second through manager, assigner, learner and workers, with
episodes that cost nothing (the real worker node with its episode replaced, for the
benches only), so the figure is the messaging's own limit. Runs the real archive,
assigner, manager and learner, a No-BO run, and 2 such workers; the rate is taken from
the manager's status messages between the first and the last finished job. Every message
is signed, as in the system (a key is made for the bench). Prints `round_trips_per_s: X`
last. Its `measure` also serves bench/scale.py (cluster sizes) and bench/wire.py (two
simulated hosts).
"""
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

import rclpy

from vsr_msgs.msg import Heartbeat, RunStatus, WorkerAssignment
from vsr_msgs_py import topics
from vsr_msgs_py.convert import is_ping
from vsr_msgs_py.signing import ENV, new_key

PER_PROCESS = 8              # stand-in workers per process (one DDS participant serves them all)
TICK = os.sysconf("SC_CLK_TCK")
IDLE_SECONDS = 10.0          # how long the idle nodes' CPU is measured, before the run


def fake_workers(names: list[str], episode_seconds: float = 0.0) -> None:
    """The real worker nodes, several in this process, with an episode that takes no
    CPU (q is the mean of the parameters) and `episode_seconds` of sleep, on as many
    threads as workers; each prints `first <name> <time>` at its first episode."""
    import argparse

    from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from vsr_msgs_py.signing import key_of
    from vsr_msgs_py.spin import signals_shut_down
    from vsr_sim.serving import worker_node

    class Arena:                    # an episode that costs nothing: only the messaging is timed
        unstable = []

        def __init__(self, body, task):
            pass

        def run(self, parameters):
            time.sleep(episode_seconds)
            return float(parameters.mean())

    worker_node.Arena = Arena

    class Worker(worker_node.Worker):
        def on_evaluate(self, request, response):
            if not self.episodes and not is_ping(request):        # its first episode
                # One write: lines of the processes sharing the log must not run into each other.
                os.write(1, f"first {self.get_name()} {time.time()}\n".encode())
            return super().on_evaluate(request, response)

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    executor = MultiThreadedExecutor(len(names)) if episode_seconds else SingleThreadedExecutor()   # as each's own
    for name in names:
        executor.add_node(Worker(argparse.Namespace(name=name, key=key_of())))
    with signals_shut_down(watchdog=True):         # as the nodes stop (rclpy's handler once left one spinning)
        try:
            executor.spin()
        except Exception:
            pass


def resident_mib(pid: int) -> float:
    """The resident memory of a process (/proc), 0 once it is gone."""
    try:
        with open(f"/proc/{pid}/status") as status:
            return next(int(line.split()[1]) for line in status if line.startswith("VmRSS:")) / 1024
    except (OSError, StopIteration):
        return 0.0


def cpu_seconds(pid: int) -> float:
    """The user and system CPU a process has used so far (/proc), 0 once it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            fields = stat.read().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / TICK


class Balance:
    """How much of the workers' time the assignment leaves idle while episodes wait: every
    second, the worker slots of consumers that have more workers than demand, up to the
    episodes of those that have fewer (demand from the consumers' heartbeats: the most
    each held or had waiting since its beat before; workers from the assignments they are
    sent; a worker lent to a second consumer counts for its owner, the one with more
    workers), over all the workers' time; bench/balance.py measures by the workers'
    own time instead."""

    def __init__(self, node):
        self.node, self.demand, self.workers = node, {}, {}
        self.idle_while_waiting = self.worker_seconds = self.seconds = 0.0
        self.beats = 0                                   # consumers' heartbeats heard while sampling
        node.create_subscription(Heartbeat, topics.CONSUMERS, self.heard, topics.HEARTBEAT_QOS)

    def heard(self, beat) -> None:
        if beat.server not in self.demand:
            self.node.create_subscription(WorkerAssignment, topics.assignment_topic(beat.server),
                                          lambda told, c=beat.server: self.workers.__setitem__(c, list(told.workers)),
                                          topics.ASSIGNMENT_QOS)
        self.demand[beat.server] = beat.load
        self.beats += self.seconds > 0

    def sample(self, seconds: float) -> None:
        owner = {}
        for consumer, workers in sorted(self.workers.items(), key=lambda item: len(item[1])):
            owner |= dict.fromkeys(workers, consumer)          # the consumer with the most, last
        own = {c: sum(1 for o in owner.values() if o == c) for c in self.workers}
        waiting = sum(max(0, d - own.get(c, 0)) for c, d in self.demand.items())
        idle = sum(max(0, n - self.demand.get(c, 0)) for c, n in own.items())
        self.idle_while_waiting += min(waiting, idle) * seconds
        self.worker_seconds += len(owner) * seconds
        self.seconds += seconds

    def beats_per_s(self) -> float:
        """A consumer's heartbeats a second, on average, while sampled."""
        return self.beats / len(self.demand) / self.seconds if self.seconds else math.nan

    def share(self) -> float:
        """The idle share (NaN for a system without an assigner)."""
        return self.idle_while_waiting / self.worker_seconds if self.worker_seconds else math.nan


@dataclass
class Measured:
    episodes: int
    run_seconds: float          # the manager's elapsed time at its last status
    round_trips_per_s: float    # between the first and the last finished job
    served: int                 # workers that had an episode
    unserved: list              # the names of those that had none
    all_busy_after: float       # seconds from the manager's start until every worker had one
    false_departures: list      # the log lines of live learners or workers taken for gone
    cpu_per_round_trip: float   # CPU seconds of every process (archive, workers, learners, manager) per episode
    probed_per_round_trip: float  # the growth of `probe` per episode from the manager's start to the run's end
                                  # (bench/wire.py: bytes on a link)
    probed_idle_per_s: float    # its growth per second with no run (IDLE_SECONDS before it)
    cpu_by_role: dict           # CPU seconds per episode of the archive, the workers, the learners, the manager
    idle_learner: float         # cores a learner used, on average, with no run (IDLE_SECONDS before it)
    idle_worker_process: float  # cores a process of PER_PROCESS stand-in workers used then
    learner_mib: float          # a learner's resident memory then
    idle_assigner: float        # cores the assigner used then (NaN without one)
    idle_while_waiting: float   # Balance.share() over the run
    consumer_beats_per_s: float  # heartbeats a second of each consumer (learner, manager) during the run


def measure(learners: int, workers: int, pop: int, gens: int, evals: int, slots: int,
            limit: float = 600, per_process: int = PER_PROCESS, on_workers_host=lambda args: args,
            probe=lambda: 0, settle: float = 5.0, episode_seconds: float = 0.0) -> Measured:
    """The run's figures; `on_workers_host` is the command that runs the stand-in
    workers' args (bench/wire.py: on another simulated host), and `probe` is read with
    the CPU at every status; the nodes have `settle` seconds to find each other before
    their idle CPU is measured; a stand-in episode sleeps `episode_seconds`."""
    bin_dir = os.path.dirname(sys.executable)
    run = ["-p", "task:=steps", "-p", "strategy:=no-bo", "-p", f"pop:={pop}", "-p", f"gens:={gens}",
           "-p", f"evals:={evals}", "-p", "n0:=1", "-p", "seed:=1"]
    with tempfile.TemporaryDirectory() as out, tempfile.TemporaryFile("w+") as said:
        os.environ[ENV] = str(new_key(os.path.join(out, "key")))

        def start(args):
            return subprocess.Popen(args, stdout=said, stderr=subprocess.STDOUT, text=True)
        nodes = [start([os.path.join(bin_dir, "vsr-archive")])]
        # The bench also runs on a checkout from before the assigner, for before-and-after figures.
        assigners = [start([os.path.join(bin_dir, "vsr-assigner")])] \
            if os.path.exists(os.path.join(bin_dir, "vsr-assigner")) else []
        nodes += assigners
        names = [f"fake_worker_{i}" for i in range(workers)]
        worker_processes = [start(on_workers_host([sys.executable, __file__, "--fake-workers", str(episode_seconds),
                                                   *names[i:i + per_process]]))
                            for i in range(0, workers, per_process)]
        learner_processes = [start([os.path.join(bin_dir, "vsr-learner"), "--slots", str(slots),
                                    "--name", f"learner_{i}"]) for i in range(learners)]
        nodes += worker_processes + learner_processes
        rclpy.init()
        watcher = rclpy.create_node("messaging_bench")
        seen, cpu, probed = [], [], []           # the status messages; each process's CPU and the probe as each came
        watcher.create_subscription(RunStatus, topics.STATUS, seen.append, topics.STATUS_QOS)
        balance = Balance(watcher)
        time.sleep(settle)                      # the nodes are up and heard before the run starts
        idle_from, probed_from = {p.pid: cpu_seconds(p.pid) for p in nodes}, probe()
        time.sleep(IDLE_SECONDS)
        idle = {pid: (cpu_seconds(pid) - used) / IDLE_SECONDS for pid, used in idle_from.items()}
        probed_idle = (probe() - probed_from) / IDLE_SECONDS
        learner_mib = sum(resident_mib(p.pid) for p in learner_processes) / learners
        started, probed_at_start = time.time(), probe()
        manager = start([os.path.join(bin_dir, "vsr-manager"), "--ros-args", *run, "-p", f"out:={out}"])
        try:
            sampled = time.time()
            while manager.poll() is None and time.time() < started + limit:
                rclpy.spin_once(watcher, timeout_sec=0.1)
                if time.time() - sampled >= 1.0:
                    balance.sample(time.time() - sampled)
                    sampled = time.time()
                if len(cpu) < len(seen):
                    used, value = {p.pid: cpu_seconds(p.pid) for p in nodes + [manager]}, probe()
                    probed += [value] * (len(seen) - len(cpu))
                    cpu += [used] * (len(seen) - len(cpu))
        finally:
            for node in nodes + [manager]:
                node.terminate()
                node.wait()
            watcher.destroy_node()
            rclpy.try_shutdown()
        said.seek(0)
        log = said.read()
    done = [i for i, s in enumerate(seen) if s.jobs_done > 0]
    if manager.returncode != 0 or not done:
        raise SystemExit(f"the run failed, took over {limit} s or sent no status (exit {manager.returncode}, "
                         f"{len(seen)} status messages); the nodes said:\n{log[-5000:]}")
    # Between the first and the last status with a finished job (the manager is still
    # there at the last one: it ends after it).
    first, last = seen[done[0]], seen[done[-1]]
    episodes = last.episodes - first.episodes
    roles = {"archive": nodes[:1], "assigner": assigners, "workers": worker_processes,
             "learners": learner_processes, "manager": [manager]}
    cpu_by_role = {role: sum(cpu[done[-1]][p.pid] - cpu[done[0]][p.pid] for p in processes) / episodes
                   for role, processes in roles.items()}
    firsts = [float(t) for t in re.findall(r"^first \S+ (\S+)$", log, re.M)]
    unserved = sorted(set(names) - set(re.findall(r"^first (\S+) \S+$", log, re.M)))
    return Measured(episodes=last.episodes, run_seconds=last.elapsed,
                    round_trips_per_s=episodes / (last.elapsed - first.elapsed),
                    served=len(firsts), unserved=unserved,
                    all_busy_after=max(firsts) - started if len(firsts) == workers else math.inf,
                    false_departures=[line for line in log.splitlines() if "fell silent" in line],
                    cpu_per_round_trip=sum(cpu_by_role.values()), cpu_by_role=cpu_by_role,
                    probed_per_round_trip=(probed[done[-1]] - probed_at_start) / last.episodes,
                    probed_idle_per_s=probed_idle,
                    idle_learner=sum(idle[p.pid] for p in learner_processes) / learners, learner_mib=learner_mib,
                    idle_while_waiting=balance.share(),
                    consumer_beats_per_s=balance.beats_per_s(),
                    idle_assigner=idle[assigners[0].pid] if assigners else math.nan,
                    idle_worker_process=sum(idle[p.pid] for p in worker_processes) / len(worker_processes))


def main() -> None:
    measured = measure(learners=1, workers=2, pop=40, gens=2, evals=50, slots=40)
    print(f"{measured.episodes} episodes through 1 learner and 2 stand-in workers in "
          f"{measured.run_seconds:.1f} s of run")
    print(f"round_trips_per_s: {measured.round_trips_per_s:.0f}")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--fake-workers"]:
        fake_workers(sys.argv[3:], float(sys.argv[2]))
    else:
        main()
