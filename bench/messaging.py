"""Episode round trips per second through manager, learner and workers, with episodes
that cost nothing (the real worker node with its episode replaced, for the benches
only), so the figure is the messaging's own limit. Runs the real archive, manager and
learner, a No-BO run, and 2 such workers; the rate is taken from the manager's status
messages between the first and the last finished job. Every message is signed, as in the system (a key is
made for the bench). Prints `round_trips_per_s: X` last. bench/scale.py runs the same
at cluster size.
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

from vsr_msgs.msg import RunStatus
from vsr_msgs_py import topics
from vsr_msgs_py.signing import ENV, new_key

PER_PROCESS = 8              # stand-in workers per process (one DDS participant serves them all)


def fake_workers(names: list[str]) -> None:
    """The real worker nodes, several in this process, with an episode that takes no
    time (q is the mean of the parameters); each prints `first <name> <time>` at its
    first episode."""
    import argparse

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from vsr_msgs_py.signing import key_of
    from vsr_msgs_py.spin import signals_shut_down
    from vsr_sim import worker_node

    class Arena:                    # an episode that costs nothing: only the messaging is timed
        unstable = []

        def __init__(self, body, task):
            pass

        def run(self, parameters):
            return float(parameters.mean())

    worker_node.Arena = Arena

    class Worker(worker_node.Worker):
        def on_evaluate(self, request, response):
            if not self.episodes:
                print(f"first {self.get_name()} {time.time()}", flush=True)
            return super().on_evaluate(request, response)

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    executor = SingleThreadedExecutor()            # as each worker's own
    for name in names:
        executor.add_node(Worker(argparse.Namespace(name=name, key=key_of())))
    with signals_shut_down(watchdog=True):         # as the nodes stop (rclpy's handler once left one spinning)
        try:
            executor.spin()
        except Exception:
            pass


@dataclass
class Measured:
    episodes: int
    run_seconds: float          # the manager's elapsed time at its last status
    round_trips_per_s: float    # between the first and the last finished job
    served: int                 # workers that had an episode
    all_busy_after: float       # seconds from the manager's start until every worker had one
    false_departures: list      # the log lines of live learners or workers taken for gone


def measure(learners: int, workers: int, pop: int, gens: int, evals: int, slots: int,
            limit: float = 600) -> Measured:
    bin_dir = os.path.dirname(sys.executable)
    run = ["-p", "task:=steps", "-p", "strategy:=no-bo", "-p", f"pop:={pop}", "-p", f"gens:={gens}",
           "-p", f"evals:={evals}", "-p", "n0:=1", "-p", "seed:=1"]
    with tempfile.TemporaryDirectory() as out, tempfile.TemporaryFile("w+") as said:
        os.environ[ENV] = str(new_key(os.path.join(out, "key")))

        def start(args):
            return subprocess.Popen(args, stdout=said, stderr=subprocess.STDOUT, text=True)
        nodes = [start([os.path.join(bin_dir, "vsr-archive")])]
        names = [f"fake_worker_{i}" for i in range(workers)]
        nodes += [start([sys.executable, __file__, "--fake-workers", *names[i:i + PER_PROCESS]])
                  for i in range(0, workers, PER_PROCESS)]
        nodes += [start([os.path.join(bin_dir, "vsr-learner"), "--slots", str(slots), "--name", f"learner_{i}"])
                  for i in range(learners)]
        rclpy.init()
        watcher = rclpy.create_node("messaging_bench")
        seen = []
        watcher.create_subscription(RunStatus, topics.STATUS, seen.append, topics.STATUS_QOS)
        time.sleep(5.0)                         # the nodes are up and heard before the run starts
        started = time.time()
        manager = start([os.path.join(bin_dir, "vsr-manager"), "--ros-args", *run, "-p", f"out:={out}"])
        try:
            while manager.poll() is None and time.time() < started + limit:
                rclpy.spin_once(watcher, timeout_sec=0.1)
        finally:
            for node in nodes + [manager]:
                node.terminate()
                node.wait()
            watcher.destroy_node()
            rclpy.try_shutdown()
        said.seek(0)
        log = said.read()
    done = [s for s in seen if s.jobs_done > 0]
    if manager.returncode != 0 or not done:
        raise SystemExit(f"the run failed, took over {limit} s or sent no status (exit {manager.returncode}, "
                         f"{len(seen)} status messages); the nodes said:\n{log[-5000:]}")
    first, last = done[0], done[-1]
    firsts = [float(t) for t in re.findall(r"^first \S+ (\S+)$", log, re.M)]
    return Measured(episodes=last.episodes, run_seconds=last.elapsed,
                    round_trips_per_s=(last.episodes - first.episodes) / (last.elapsed - first.elapsed),
                    served=len(firsts), all_busy_after=max(firsts) - started if len(firsts) == workers else math.inf,
                    false_departures=[line for line in log.splitlines() if "fell silent" in line])


def main() -> None:
    measured = measure(learners=1, workers=2, pop=40, gens=2, evals=50, slots=40)
    print(f"{measured.episodes} episodes through 1 learner and 2 stand-in workers in "
          f"{measured.run_seconds:.1f} s of run")
    print(f"round_trips_per_s: {measured.round_trips_per_s:.0f}")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--fake-workers"]:
        fake_workers(sys.argv[2:])
    else:
        main()
