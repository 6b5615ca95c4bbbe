"""A campaign's episode rate on its pool against the rate of one process, in one session.

The campaign: smoke-size runs (3 robots x 2 generations x 3 episodes), K = 6 of them,
3 in flight, on a pool of 1 learner and W = 2 workers (vsr-campaign, every node its
own process). Its rate is taken from its /vsr/campaign progress between the first
finished job and the end, so the pool's start-up is not in it; results are not verified
again (--verify 0), so every worker episode is a learning one. The single-process rate
is the same runs evolved in this process, one after another (vsr-evolve's loop). They
alternate (one process, two processes, campaign, one process, ...) so a drift of the
machine's speed falls on all. A run waits at each generation's barrier for its slowest
robot: only other runs' jobs keep the workers busy then. `campaign_over_pool` is the
median campaign rate over 2 x the median single-process rate.

What the machine allows: two processes, each evolving the same runs as the one process,
started at once with nothing between them (no messages, no other process).
`two_processes_over_pool` is their summed rate over 2 x the one process's rate: the most
any pool of 2 workers can reach on this machine, since a campaign does all their work and
more. `campaign_over_two_processes`, printed last, is the campaign's rate over their summed
rate (goal >= 0.95).

Where the CPU goes: the CPU time of every process of the campaign (read from /proc while
it runs, by executable; its pool's start-up included, its analysis not), per episode
learned, against the single process's CPU per episode (its episodes, BO and GA).
`cpu_over_one_process` is the single process's over the campaign's: on 2 cores that both
keep busy, the campaign's rate cannot be much above it whatever its scheduling.
"""
import multiprocessing
import os
import queue
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import rclpy
import yaml

from vsr_evolution.campaign.plan import parse
from vsr_evolution.core.run import evolve
from vsr_learner.job import run_job
from vsr_msgs.msg import CampaignStatus
from vsr_msgs_py import topics
from vsr_msgs_py.signing import ENV, new_key

WORKERS, ROUNDS = 2, 3
CAMPAIGN = {"tasks": ["steps"], "strategies": ["no-bo", "individual", "best-one"], "seeds": [1, 2],
            "budget": {"pop": 3, "gens": 2, "evals": 3, "n0": 1}, "stages": ["evolution"], "in_flight": 3}


def single_process() -> tuple[float, float]:
    """Episodes per second of the campaign's runs evolved here, one after another, and
    the CPU seconds an episode."""
    started, cpu, episodes = time.perf_counter(), time.process_time(), 0
    for planned in parse(CAMPAIGN, "bench").runs():
        run = evolve(planned.config, lambda jobs: [run_job(job) for job in jobs])
        episodes += run.generations[-1].episodes
    return episodes / (time.perf_counter() - started), (time.process_time() - cpu) / episodes


def _at_once(barrier, results) -> None:
    barrier.wait()
    results.put(single_process()[0])


def two_processes() -> float:
    """The summed episodes per second of two processes that each evolve the campaign's
    runs as `single_process` does, started at once."""
    context = multiprocessing.get_context("spawn")
    barrier, results = context.Barrier(2), context.Queue()
    processes = [context.Process(target=_at_once, args=(barrier, results), daemon=True) for _ in range(2)]
    for process in processes:
        process.start()
    try:
        rates = [results.get(timeout=1800) for _ in processes]
    except queue.Empty:
        raise SystemExit(f"a process of the two gave no rate (exit codes {[p.exitcode for p in processes]})")
    for process in processes:
        process.join()
    return sum(rates)


TICK = os.sysconf("SC_CLK_TCK")
CPU_PERIOD = 0.5             # seconds between two reads of the campaign's processes' CPU time


def children_cpu(parent: int, cpu: dict) -> None:
    """Record in `cpu` ({pid: (executable, CPU seconds)}) the parent's and its children's
    CPU time so far (a process that ends between two calls loses its last moments)."""
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            if int(pid) != parent and int(stat[1]) != parent:
                continue
            command = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            cpu[int(pid)] = (os.path.basename(command[1].decode()), (int(stat[11]) + int(stat[12])) / TICK)
        except (OSError, IndexError):
            continue                              # ended meanwhile


def pooled(folder: Path) -> tuple[float, Counter, int]:
    """Episodes per second of the campaign on its pool, between its first finished job and
    its end, the CPU seconds of its processes by executable, and its episodes."""
    spec = folder.parent / "campaign.yaml"
    spec.write_text(yaml.safe_dump(CAMPAIGN))
    heard: list[CampaignStatus] = []
    node = rclpy.create_node("campaign_bench")
    node.create_subscription(CampaignStatus, topics.CAMPAIGN, heard.append, topics.CAMPAIGN_QOS)
    process = subprocess.Popen([os.path.join(os.path.dirname(sys.executable), "vsr-campaign"), str(spec),
                                "--out", str(folder), "--workers", str(WORKERS), "--verify", "0"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    cpu, read = {}, 0.0
    while process.poll() is None:
        rclpy.spin_once(node, timeout_sec=0.1)
        if time.monotonic() - read >= CPU_PERIOD and (not heard or heard[-1].runs_done < heard[-1].runs_total):
            children_cpu(process.pid, cpu)         # (not in its analysis, at the end)
            read = time.monotonic()
    for _ in range(20):
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    if process.returncode != 0:
        raise SystemExit(f"the campaign failed (exit {process.returncode}):\n{process.stderr.read()[-3000:]}")
    mine = [s for s in heard if s.campaign == str(folder.resolve()) and s.episodes > 0]
    first, last = mine[0], mine[-1]
    if last.runs_done != last.runs_total:
        raise SystemExit(f"the last status heard is not the campaign's end: {last}")
    by_kind = Counter()
    for kind, seconds in cpu.values():
        by_kind[kind] += seconds
    return (last.episodes - first.episodes) / (last.elapsed - first.elapsed), by_kind, last.episodes


def main() -> None:
    rclpy.init()
    single, pair, pool, single_cpu, pool_cpu = [], [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        os.environ[ENV] = str(new_key(Path(tmp) / "key"))
        for k in range(ROUNDS):
            rate, cpu = single_process()
            single.append(rate)
            single_cpu.append(cpu)
            print(f"round {k + 1}: one process {rate:.2f} episodes/s, {cpu:.3f} s of CPU an episode", flush=True)
            pair.append(two_processes())
            print(f"round {k + 1}: two processes at once {pair[-1]:.2f} episodes/s in all", flush=True)
            (Path(tmp) / f"round{k}").mkdir()
            rate, by_kind, episodes = pooled(Path(tmp) / f"round{k}" / "campaign")
            pool.append(rate)
            pool_cpu.append(sum(by_kind.values()) / episodes)
            print(f"round {k + 1}: campaign on {WORKERS} workers {rate:.2f} episodes/s, {pool_cpu[-1]:.3f} s of CPU "
                  f"an episode in all (" + ", ".join(f"{kind} {seconds / episodes:.3f}"
                                                     for kind, seconds in by_kind.most_common()) + ")", flush=True)
    rclpy.try_shutdown()
    one, two, campaign = statistics.median(single), statistics.median(pair), statistics.median(pool)
    print(f"median: one process {one:.2f}, two processes {two:.2f}, campaign {campaign:.2f} episodes/s "
          f"({len(parse(CAMPAIGN, 'bench').runs())} runs, {CAMPAIGN['in_flight']} in flight, {WORKERS} workers)")
    print(f"cpu_over_one_process: {statistics.median(single_cpu) / statistics.median(pool_cpu):.2f}")
    print(f"campaign_over_pool: {campaign / (WORKERS * one):.2f}")
    print(f"two_processes_over_pool: {two / (WORKERS * one):.2f}")
    print(f"campaign_over_two_processes: {campaign / two:.2f}")


if __name__ == "__main__":
    main()
