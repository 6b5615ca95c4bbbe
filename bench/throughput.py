"""Episode throughput of the distributed system against a process pool, back to back.

The same run (No-BO, so nearly all the time is episodes), in this process tree, by
`vsr-launch` with W workers and one learner and by `vsr-evolve --jobs W` (a
multiprocessing.Pool of W processes), three times each in the order system, pool,
pool, system, system, pool, so a drift of the machine's speed falls on both alike. All
runs write identical files; each is timed from start to exit, node start-up and
shutdown included. Prints `system_over_pool: X` last: the median time of the pool's
runs over the median of the system's (medians: one run slowed by the machine, which
here happens, does not decide it). Exits with 1 if the files differ.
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
FILES = ("generations.csv", "result.json")


def timed(args: list[str]) -> float:
    """Wall seconds of running `args` to its exit (also used by recording.py)."""
    start = time.perf_counter()
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def identical(out: Path, runs: int) -> bool:
    """Whether the runs in out/1 ... out/<runs - 1> wrote the files of out/0, byte for byte."""
    return all(filecmp.cmp(out / "0" / f, out / str(i) / f, shallow=False) for f in FILES for i in range(1, runs))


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
    system, pool = statistics.median(times["system"]), statistics.median(times["pool"])
    print(f"{episodes} episodes a run, W = {options.workers}, median of 3: system {system:.1f} s "
          f"({episodes / system:.2f}/s), pool {pool:.1f} s ({episodes / pool:.2f}/s); identical files: {same}")
    print(f"system_over_pool: {pool / system:.3f}")
    if not same:
        sys.exit("the runs wrote different files: the ratio compares different work")


if __name__ == "__main__":
    main()
