"""Episode throughput of the distributed system against a process pool, back to back.

The same run (No-BO, so nearly all the time is episodes) twice, both in this process
tree: `vsr-launch` with W workers and one learner, then `vsr-evolve --jobs W` (a
multiprocessing.Pool of W processes). Both write identical files; each is timed from
start to exit, node start-up included. Prints `system_over_pool: X` last (episodes per
second of the system over those of the pool).
"""
import argparse
import filecmp
import os
import subprocess
import sys
import tempfile
import time

POP, GENS, EVALS = 20, 2, 5
RUN = ["--task", "steps", "--strategy", "no-bo", "--pop", str(POP), "--gens", str(GENS), "--evals", str(EVALS),
       "--n0", "1", "--seed", "1"]


def timed(args: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workers", type=int, default=2)
    options = parser.parse_args()
    bin_dir = os.path.dirname(sys.executable)
    episodes = POP * GENS * EVALS
    with tempfile.TemporaryDirectory() as out:
        system = timed([os.path.join(bin_dir, "vsr-launch"), *RUN, "--out", f"{out}/system",
                        "--learners", "1", "--workers", str(options.workers)])
        pool = timed([os.path.join(bin_dir, "vsr-evolve"), *RUN, "--out", f"{out}/pool",
                      "--jobs", str(options.workers)])
        same = all(filecmp.cmp(f"{out}/system/{f}", f"{out}/pool/{f}", shallow=False)
                   for f in ("generations.csv", "result.json"))
    print(f"{episodes} episodes, W = {options.workers}: system {system:.1f} s ({episodes / system:.2f}/s), "
          f"pool {pool:.1f} s ({episodes / pool:.2f}/s); identical files: {same}")
    print(f"system_over_pool: {pool / system:.3f}")


if __name__ == "__main__":
    main()
