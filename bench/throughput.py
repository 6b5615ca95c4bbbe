"""Episode throughput of the distributed system against a process pool, back to back.

The same run (No-BO, so nearly all the time is episodes), in this process tree, by
`vsr-launch` with W workers and one learner and by `vsr-evolve --jobs W` (a
multiprocessing.Pool of W processes), three times each in the order system, pool,
pool, system, system, pool, so a drift of the machine's speed falls on both alike. All
runs write identical files; each is timed from start to exit, node start-up and
shutdown included. Prints `system_over_pool: X` last: the median time of the pool's
runs over the median of the system's (medians: one run slowed by the machine, which
here happens, does not decide it). Exits with 1 if the files differ.

What the machine allows: the system starts W + 6 processes (launcher, manager, recorder,
archive, assigner, learner, workers), the pool W + 1. Each side's processes are started at once,
importing their executables' modules (the system's also make an rclpy node) and doing
nothing else, three times each, alternating; `system_over_pool_ceiling`, printed before
the ratio, is what `system_over_pool` would be if the system cost nothing but its extra
start-up: pool / (pool + system's start-up - pool's start-up).
"""
import argparse
import filecmp
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

POP, GENS, EVALS = 20, 2, 5
RUN = ["--task", "steps", "--strategy", "no-bo", "--pop", str(POP), "--gens", str(GENS), "--evals", str(EVALS),
       "--n0", "1", "--seed", "1"]
ORDER = ("system", "pool", "pool", "system", "system", "pool")
SYSTEM_MODULES = ["vsr_evolution.cli.launch", "vsr_evolution.nodes.manager", "vsr_evolution.nodes.recorder",
                  "vsr_learner.archive_node", "vsr_sim.serving.assigner_node",
                  "vsr_learner.learner_node"]                         # and vsr_sim.serving.worker_node a worker
POOL_MODULES = ["vsr_evolution.cli.evolve"]                                    # and vsr_learner.job a process
FILES = ("generations.csv", "result.json")


def timed(args: list[str]) -> float:
    """Wall seconds of running `args` to its exit (also used by recording.py)."""
    start = time.perf_counter()
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def identical(out: Path, runs: int) -> bool:
    """Whether the runs in out/1 ... out/<runs - 1> wrote the files of out/0, byte for byte."""
    return all(filecmp.cmp(out / "0" / f, out / str(i) / f, shallow=False) for f in FILES for i in range(1, runs))


def start_up_seconds(modules: list[str], node: bool) -> float:
    """Wall seconds until processes started at once, each importing one of `modules` (and
    with `node` making an rclpy node), have all ended."""
    code = "import importlib, sys; importlib.import_module(sys.argv[1])"
    if node:
        code += "; import rclpy; rclpy.init(); rclpy.create_node('start_up').destroy_node(); rclpy.shutdown()"
    start = time.perf_counter()
    processes = [subprocess.Popen([sys.executable, "-c", code, module]) for module in modules]
    if any(process.wait() != 0 for process in processes):
        sys.exit(f"importing one of {modules} failed")
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workers", type=int, default=2)
    options = parser.parse_args()
    bin_dir = os.path.dirname(sys.executable)
    episodes = POP * GENS * EVALS
    commands = {"system": [os.path.join(bin_dir, "vsr-launch"), *RUN, "--learners", "1",
                           "--workers", str(options.workers)],
                "pool": [os.path.join(bin_dir, "vsr-evolve"), *RUN, "--jobs", str(options.workers)]}
    times = {"system": [], "pool": []}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for i, name in enumerate(ORDER):
            times[name].append(timed(commands[name] + ["--out", str(out / str(i))]))
            print(f"{name}: {times[name][-1]:.1f} s", flush=True)
        same = identical(out, len(ORDER))
    system_start, pool_start = [], []
    for _ in range(3):
        system_start.append(start_up_seconds(SYSTEM_MODULES + ["vsr_sim.serving.worker_node"] * options.workers,
                                             node=True))
        pool_start.append(start_up_seconds(POOL_MODULES + ["vsr_learner.job"] * options.workers, node=False))
    system, pool = statistics.median(times["system"]), statistics.median(times["pool"])
    extra = statistics.median(system_start) - statistics.median(pool_start)
    print(f"{episodes} episodes a run, W = {options.workers}, median of 3: system {system:.1f} s "
          f"({episodes / system:.2f}/s), pool {pool:.1f} s ({episodes / pool:.2f}/s); identical files: {same}")
    print(f"start-up, median of 3: the system's {len(SYSTEM_MODULES) + options.workers} processes "
          f"{statistics.median(system_start):.2f} s, the pool's {len(POOL_MODULES) + options.workers} "
          f"{statistics.median(pool_start):.2f} s")
    print(f"system_over_pool_ceiling: {pool / (pool + extra):.3f}")
    print(f"system_over_pool: {pool / system:.3f}")
    if not same:
        sys.exit("the runs wrote different files: the ratio compares different work")


if __name__ == "__main__":
    main()
