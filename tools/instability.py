"""How often Evolution Gym reports a robot unstable, and what going on would do to q.

N random bodies and N mutants (of other random bodies), each with a uniformly random
brain, on the four tasks in turn (Catch at a random offset), every one drawn from its
own stream of one seed. Each episode runs by the rule "stop" (it ends at the first step
the simulator reports unstable) and, if that happened, again by "go-on", the authors'
code's (all 500 calls: a later call can succeed again). Prints how often instability is reported,
how often a later call succeeds, and the q of both rules for those episodes against the
q of the stable ones: if going on rewards blow-ups, its q lies far outside theirs.

    .venv/bin/python tools/instability.py [--bodies 1000] [--seed 1] [--jobs 2]
"""
import argparse
import os
from dataclasses import replace
from multiprocessing import Pool

import numpy as np

from vsr_evolution.core.genotype import mutate, random_body
from vsr_sim.episode import Arena
from vsr_sim.seeding import stream
from vsr_sim.tasks import STEPS, TASKS, make_task


def episode(args: tuple[int, int]) -> tuple:
    """(kind, task, q stopping, q going on, unstable steps going on) of episode `index`."""
    seed, index = args
    rng = stream(seed, index, "instability")
    kind = "mutant" if index % 2 else "random"
    body = mutate(random_body(rng), rng) if kind == "mutant" else random_body(rng)
    task = make_task(TASKS[index // 2 % len(TASKS)], rng=rng, on_instability="stop")
    theta = rng.random(task.parameter_count)
    arena = Arena(body, task)
    q = arena.run(theta)
    if not arena.unstable:
        return kind, task.name, q, q, []
    going_on = Arena(body, replace(task, on_instability="go-on"))
    q_on = going_on.run(theta)
    return kind, task.name, q, q_on, going_on.unstable


def percentiles(values) -> str:
    if not len(values):
        return "none"
    p = np.percentile(values, [1, 50, 99])
    return f"1% {p[0]:.3f}, median {p[1]:.3f}, 99% {p[2]:.3f}, max {np.max(values):.3f} (n = {len(values)})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--bodies", type=int, default=1000, help="random bodies, and as many mutants")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--jobs", type=int, default=os.cpu_count())
    options = parser.parse_args()
    with Pool(options.jobs) as pool:
        rows = pool.map(episode, [(options.seed, i) for i in range(2 * options.bodies)], chunksize=8)
    for kind in ("random", "mutant", None):
        mine = [r for r in rows if kind is None or r[0] == kind]
        unstable = [r for r in mine if r[4]]
        recovered = [r for r in unstable if len(r[4]) < STEPS - r[4][0]]     # a later call succeeded
        print(f"{kind or 'all'}: {len(unstable)} of {len(mine)} episodes report instability "
              f"({100 * len(unstable) / len(mine):.1f}%); in {len(recovered)} of them a later call succeeds")
    for task in TASKS:
        stable = np.array([r[2] for r in rows if r[1] == task and not r[4]])
        unstable = [r for r in rows if r[1] == task and r[4]]
        ours, on = np.array([r[2] for r in unstable]), np.array([r[3] for r in unstable])
        print(f"{task}: stable q {percentiles(stable)}")
        print(f"{task}: unstable, stopping {percentiles(ours)}")
        print(f"{task}: unstable, going on {percentiles(on)}")
        if len(stable) and len(on):
            top = np.percentile(stable, 99)
            print(f"{task}: going on gives q above the stable episodes' 99th percentile in {np.sum(on > top)} "
                  f"of {len(on)}, stopping in {np.sum(ours > top)}; first unstable step, median "
                  f"{np.median([r[4][0] for r in unstable]):.0f}; unstable calls going on, median "
                  f"{np.median([len(r[4]) for r in unstable]):.0f}")


if __name__ == "__main__":
    main()
