"""Memory a resumed manager takes to read its run from the bag.

Writes the bag of a run killed after G generations of P robots with 50 samples of 321
parameters each (the paper's evals and brain; random numbers, as only sizes matter),
then reads it as the manager does ("resume": all samples of the last complete
generation on, the brain of every other robot) and with every sample ("all"), and
prints the peak of Python and numpy allocations (tracemalloc) and the time of each
(a second, untraced read).
`resume_over_all_memory: X` last.
"""
import argparse
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
from rclpy.serialization import serialize_message

from vsr_evolution.core.genotype import random_body
from vsr_evolution.core.run import RunConfig
from vsr_evolution.core.runlog import read_run
from vsr_msgs.msg import Generation, GenerationStats, LearningResult, Sample
from vsr_msgs_py import topics
from vsr_msgs_py.bag import BagWriter
from vsr_msgs_py.convert import body_to_msg, run_to_msg

EVALS, D, RUN = 50, 321, "bench"


def write_bag(path: Path, pop: int, gens: int) -> None:
    rng = np.random.default_rng(0)
    config = RunConfig(task="carry", pop=pop, gens=gens + 1, evals=EVALS)
    with BagWriter(path) as bag:
        for topic, kind in ((topics.RUN, "Run"), (topics.GENERATION, "Generation"),
                            (topics.RESULTS, "LearningResult"), (topics.GENERATION_STATS, "GenerationStats")):
            bag.add_topic(topic, f"vsr_msgs/msg/{kind}")
        clock = iter(range(1, 10**9))
        write = lambda topic, msg: bag.write(topic, serialize_message(msg), next(clock))   # noqa: E731
        write(topics.RUN, run_to_msg(RUN, config))
        for g in range(gens):
            write(topics.GENERATION, Generation(run=RUN, generation=g, parents=[-1] * pop,
                                                bodies=[body_to_msg(random_body(rng)) for _ in range(pop)]))
            for i in range(pop):
                samples = [Sample(parameters=rng.random(D), q=float(q)) for q in rng.normal(size=EVALS)]
                write(topics.RESULTS, LearningResult(run=RUN, generation=g, robot=i, samples=samples))
            write(topics.GENERATION_STATS, GenerationStats(run=RUN, generation=g, best_q=1.0))
            bag.flush()


def measure(bag: Path, kept: str) -> tuple[int, float]:
    """(peak bytes, seconds) of reading the run keeping `kept`: two reads, as tracing
    allocations slows the read several times over."""
    tracemalloc.start()
    read_run(bag, results=kept)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    started = time.perf_counter()
    read_run(bag, results=kept)
    return peak, time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pop", type=int, default=200, help="robots per generation (default 200, the paper's)")
    parser.add_argument("--gens", type=int, default=10, help="generations in the bag (default 10)")
    options = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bag"
        write_bag(bag, options.pop, options.gens)
        size = sum(f.stat().st_size for f in bag.iterdir())
        print(f"bag of {options.gens} generations x {options.pop} robots x {EVALS} samples x {D}: {size / 1e6:.0f} MB")
        figures = {kept: measure(bag, kept) for kept in ("all", "resume")}
    for kept, (peak, seconds) in figures.items():
        print(f"{kept}: peak {peak / 1e6:.0f} MB, {seconds:.1f} s")
    print(f"resume_over_all_memory: {figures['resume'][0] / figures['all'][0]:.3f}")


if __name__ == "__main__":
    main()
