"""Episode round trips per second through manager, learner and workers, with episodes
that cost nothing (a stand-in worker, for this bench only), so the figure is the
messaging's own limit. Runs the real archive, manager and learner, a No-BO run, and W
stand-in workers; the rate is taken from the manager's status messages between the
first and the last finished job. Every message is signed, as in the system (a key is
made for the bench). Prints `round_trips_per_s: X` last.
"""
import os
import subprocess
import sys
import tempfile

import rclpy

from vsr_msgs.msg import RunStatus
from vsr_msgs_py import topics
from vsr_msgs_py.signing import ENV, new_key

WORKERS = 2
POP, GENS, EVALS = 40, 2, 50


def fake_worker(name: str) -> None:
    """A worker whose episodes take no time: q is the mean of the parameters."""
    from rclpy.node import Node
    from vsr_msgs.srv import EvaluateEpisode
    from vsr_msgs_py.heartbeats import send_heartbeats
    from vsr_msgs_py.signing import key_of
    from vsr_msgs_py.trust import Trust

    rclpy.init()
    node = Node(name)
    trust = Trust(node, key_of())

    def evaluate(request, response):
        trust.signed(request, "an episode request")
        response.success, response.q = True, float(sum(request.parameters) / len(request.parameters))
        return trust.sign(response)

    node.create_service(EvaluateEpisode, "~/evaluate_episode", evaluate, qos_profile=topics.SERVICE_QOS)
    send_heartbeats(node, trust, topics.WORKERS, node.get_fully_qualified_name() + "/evaluate_episode", lambda: 0)
    try:
        rclpy.spin(node)
    except Exception:
        pass


def main() -> None:
    bin_dir = os.path.dirname(sys.executable)
    run = ["-p", "task:=steps", "-p", "strategy:=no-bo", "-p", f"pop:={POP}", "-p", f"gens:={GENS}",
           "-p", f"evals:={EVALS}", "-p", "n0:=1", "-p", "seed:=1"]
    with tempfile.TemporaryDirectory() as out:
        os.environ[ENV] = str(new_key(os.path.join(out, "key")))
        nodes = [subprocess.Popen([os.path.join(bin_dir, "vsr-archive")])]
        nodes += [subprocess.Popen([sys.executable, __file__, "--fake-worker", f"fake_worker_{i}"])
                  for i in range(WORKERS)]
        nodes.append(subprocess.Popen([os.path.join(bin_dir, "vsr-learner"), "--slots", str(POP)]))
        rclpy.init()
        watcher = rclpy.create_node("messaging_bench")
        seen = []
        watcher.create_subscription(RunStatus, topics.STATUS, seen.append, topics.STATUS_QOS)
        manager = subprocess.Popen([os.path.join(bin_dir, "vsr-manager"), "--ros-args", *run, "-p", f"out:={out}"])
        try:
            while manager.poll() is None:
                rclpy.spin_once(watcher, timeout_sec=0.1)
        finally:
            for node in nodes:
                node.terminate()
                node.wait()
    done = [s for s in seen if s.jobs_done > 0]
    first, last = done[0], done[-1]
    rate = (last.episodes - first.episodes) / (last.elapsed - first.elapsed)
    print(f"{last.episodes} episodes through 1 learner and {WORKERS} stand-in workers in "
          f"{last.elapsed:.1f} s of run")
    print(f"round_trips_per_s: {rate:.0f}")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--fake-worker"]:
        fake_worker(sys.argv[2])
    else:
        main()
