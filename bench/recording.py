"""Episode throughput of the distributed system with the recorder on against off.

The same No-BO run by `vsr-launch`, recorded and with --no-record, in the order on,
off, off, on, on, off, so a drift of the machine's speed falls on both alike. All runs
write identical files. Also prints the recorder's own CPU time against the workers'
(what it takes from the episodes, steadier than wall time on a noisy machine) and the
bag's size per 1,000 episodes. `recording_overhead: X` last: the median wall time with
the recorder over the median without, minus 1 (medians: one run slowed by the machine
does not decide it). Exits with 1 if the files differ.
"""
import argparse
import os
import re
import statistics
import sys
import tempfile
from pathlib import Path

from throughput import identical, timed  # bench/, the script's folder, is on the path

from vsr_sim.tasks import make_task

POP, GENS, EVALS, TASK = 10, 2, 5, "steps"
RUN = ["--task", TASK, "--strategy", "no-bo", "--pop", str(POP), "--gens", str(GENS), "--evals", str(EVALS),
       "--n0", "1", "--seed", "2"]
ORDER = ("on", "off", "off", "on", "on", "off")


def cpu_seconds(log: Path, node: str, count: int) -> float:
    """CPU seconds the `count` nodes named `node...` logged at their exit (summed); a missing
    line would pass for 0 s."""
    found = re.findall(rf"\[{node}[^\]]*\]: .*?([0-9.]+) s of CPU", log.read_text())
    assert len(found) == count, f"{log}: {len(found)} CPU lines of {node} nodes, expected {count}"
    return sum(map(float, found))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workers", type=int, default=2)
    options = parser.parse_args()
    launch = [os.path.join(os.path.dirname(sys.executable), "vsr-launch"), *RUN, "--workers", str(options.workers)]
    episodes = POP * GENS * EVALS
    times = {"on": [], "off": []}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for i, mode in enumerate(ORDER):
            record = ["--no-record"] if mode == "off" else []
            times[mode].append(timed(launch + ["--out", str(out / str(i))] + record))
            print(f"recorder {mode}: {times[mode][-1]:.1f} s", flush=True)
        same = identical(out, len(ORDER))
        recorded = [i for i, mode in enumerate(ORDER) if mode == "on"]
        recorder_cpu = sum(cpu_seconds(out / str(i) / "nodes.log", "recorder", 1) for i in recorded)
        worker_cpu = sum(cpu_seconds(out / str(i) / "nodes.log", "worker", options.workers) for i in recorded)
        bag_bytes = sum(f.stat().st_size for i in recorded for f in (out / str(i) / "bag").iterdir())
    on, off = statistics.median(times["on"]), statistics.median(times["off"])
    print(f"{episodes} episodes a run, W = {options.workers}, {len(ORDER) // 2} runs each: median recorder on "
          f"{on:.1f} s, off {off:.1f} s; identical files: {same}")
    print(f"recorder CPU {recorder_cpu:.2f} s against the workers' {worker_cpu:.1f} s: "
          f"{recorder_cpu / worker_cpu:.4f}")
    print(f"bag size: {bag_bytes / len(recorded) / episodes * 1000 / 1e6:.2f} MB per 1,000 episodes "
          f"({EVALS} samples of {make_task(TASK).parameter_count} parameters per robot)")
    print(f"recording_overhead: {on / off - 1:.4f}")
    if not same:
        sys.exit("the runs wrote different files: the ratio compares different work")


if __name__ == "__main__":
    main()
