"""CPU time per episode of the patched Evolution Gym over upstream, per task.

Each build runs in a process of its own (its install under .venv/evogym/ first on
PYTHONPATH); the two are handed the same episodes in turn (A B A B ...), so drift of the
machine's speed reaches both alike. An episode's time is the CPU time of the thread that
runs it (time.thread_time: BLAS helper threads and other processes do not count). Both
builds must return the same q, bit for bit, or the bench fails. Prints per task the
medians and their ratio, then `simulator_speedup_<task>: X` and, last,
`simulator_speedup_min: Z`. --baseline/--candidate compare any two installs (for example
two versions of the patch).
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from vsr_sim.tasks import TASKS

BUILDS = Path(__file__).resolve().parents[1] / ".venv" / "evogym"


def worker() -> None:
    """Runs the episodes read from stdin (JSON lines), answering {cpu, q} for each."""
    from vsr_sim.episode import Arena
    from vsr_sim.tasks import make_task

    arenas = {}
    for line in sys.stdin:
        case = json.loads(line)
        key = (case["task"], json.dumps(case["body"]), tuple(case["catch_offset"]))
        if key not in arenas:
            arenas[key] = Arena(np.array(case["body"]), make_task(case["task"], offset=case["catch_offset"]))
        arena = arenas[key]
        x = np.random.default_rng(case["seed"]).random(arena.task.parameter_count)
        start = time.thread_time()
        q = arena.run(x)
        print(json.dumps({"cpu": time.thread_time() - start, "q": q.hex()}), flush=True)


def start(install: Path) -> subprocess.Popen:
    if not (install / "evogym").is_dir():
        sys.exit(f"no evogym in {install}: run make setup")
    path = filter(None, [str(install), os.environ.get("PYTHONPATH")])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(path)}
    return subprocess.Popen([sys.executable, __file__, "--worker"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env=env)


def episodes(bodies: int, brains: int) -> list[dict]:
    from vsr_evolution.core.genotype import random_body

    rng = np.random.default_rng(2026)
    out = []
    for task in TASKS:
        for b in range(bodies):
            body = random_body(rng).tolist()
            offset = [int(rng.integers(-6, 5)), int(rng.integers(0, 6))] if task == "catch" else [0, 0]
            out += [{"task": task, "body": body, "catch_offset": offset, "seed": 100 * b + k} for k in range(brains)]
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--baseline", type=Path, default=BUILDS / "upstream", help="install to time against")
    parser.add_argument("--candidate", type=Path, default=BUILDS / "patched", help="install to time")
    parser.add_argument("--bodies", type=int, default=6, help="random bodies per task (an episode's cost varies with "
                                                              "its body: with 6 episodes a task, Simple gave 4.3 "
                                                              "one day and 6.2 another)")
    parser.add_argument("--brains", type=int, default=4, help="random brains per body")
    options = parser.parse_args()
    if options.worker:
        worker()
        return 0
    processes = {"baseline": start(options.baseline), "candidate": start(options.candidate)}
    cpu = {task: {"baseline": [], "candidate": []} for task in TASKS}
    for i, case in enumerate(episodes(options.bodies, options.brains)):
        answers = {}
        for name in (("baseline", "candidate") if i % 2 == 0 else ("candidate", "baseline")):
            processes[name].stdin.write(json.dumps(case) + "\n")
            processes[name].stdin.flush()
            answers[name] = json.loads(processes[name].stdout.readline())
            cpu[case["task"]][name].append(answers[name]["cpu"])
        if answers["baseline"]["q"] != answers["candidate"]["q"]:
            print(f"the builds differ on {case}: q {answers['baseline']['q']} against "
                  f"{answers['candidate']['q']}", file=sys.stderr)
            return 1
    for process in processes.values():
        process.stdin.close()
        process.wait()
    speedups = {}
    for task in TASKS:
        base, cand = (statistics.median(cpu[task][name]) for name in ("baseline", "candidate"))
        speedups[task] = base / cand
        print(f"{task}: {len(cpu[task]['baseline'])} episodes, median CPU {base:.3f} s with "
              f"{options.baseline}, {cand:.3f} s with {options.candidate}")
    for task in TASKS:
        print(f"simulator_speedup_{task}: {speedups[task]:.2f}")
    print(f"simulator_speedup_min: {min(speedups.values()):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
