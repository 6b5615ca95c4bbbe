"""Bytes on the wire per episode as learners are added: the archive, the assigner, the
manager and the learners on one simulated host, WORKERS stand-in workers
(bench/messaging.py's, whose episodes cost nothing) on another (network namespaces on a
bridge, as tests/netns.py makes them; needs root), counting the bytes through the
workers' host's link from the manager's start to the run's end, per episode. Runs 1
learner, then LEARNERS, each twice, interleaved; prints each, then last
`bytes_per_episode_growth: X`, the bytes per episode with LEARNERS learners over those
with 1. Goal: X <= 1.2.
"""
import os
import subprocess
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
from netns import Hosts  # noqa: E402

LEARNERS, WORKERS, ROUNDS = 8, 8, 2
POP, GENS, EVALS = 16, 2, 200


def link_bytes(host: str) -> int:
    """Bytes sent and received so far by the host's eth0."""
    counted = subprocess.run(["ip", "netns", "exec", host, "cat", "/sys/class/net/eth0/statistics/tx_bytes",
                              "/sys/class/net/eth0/statistics/rx_bytes"], capture_output=True, text=True, check=True)
    return sum(int(n) for n in counted.stdout.split())


def inside(learners: int, names: list[str]) -> None:
    """On the first host: one run, the workers on the second; prints its bytes per episode."""
    from messaging import measure
    hosts = Hosts(len(names))
    hosts.names = names
    got = measure(learners=learners, workers=WORKERS, pop=POP, gens=GENS, evals=EVALS, slots=POP // learners,
                  per_process=WORKERS, on_workers_host=lambda args: hosts.command(1, args),
                  probe=lambda: link_bytes(names[1]))
    print(f"{got.probed_idle_per_s:.1f} {got.probed_per_round_trip:.1f} {got.served} {len(got.false_departures)}",
          flush=True)


def main() -> None:
    per_episode = {1: [], LEARNERS: []}
    with Hosts(2) as hosts:
        for _ in range(ROUNDS):
            for learners in per_episode:
                said = subprocess.run(hosts.command(0, [sys.executable, __file__, "--inside", str(learners),
                                                        *hosts.names]), capture_output=True, text=True)
                if said.returncode != 0:
                    raise SystemExit(f"the run with {learners} learners failed:\n{said.stdout}{said.stderr}")
                idle, size, served, false = said.stdout.split()[-4:]
                per_episode[learners].append(float(size))
                print(f"{learners} learners x {WORKERS} workers on another host: {float(size):.0f} bytes on the "
                      f"workers' link per episode, {float(idle):.0f} B/s with no run; {served} workers served; "
                      f"false departures: {false}", flush=True)
    print(f"bytes_per_episode_growth: {min(per_episode[LEARNERS]) / min(per_episode[1]):.2f}")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--inside"]:
        inside(int(sys.argv[2]), sys.argv[3:])
    else:
        main()
