"""Controller overhead of an episode, against the bare simulator, in this process.

Primary figure: a full episode's wall time over the time spent inside its own
`sim.step()` calls (same episode, same physics, so machine noise between runs cannot
tilt it); everything else in the episode is the controller's cost. Secondary, the
issue's baseline: the bare `sim.step()` loop with constant actions on the same bodies
(the robot then moves differently, so physics costs differ and the ratio is noisier).
Prints per task, then `episode_overhead_ratio: X`, the worst of Simple and Carry, last.
"""
import time

import numpy as np

from vsr_evolution.core.genotype import random_body
from vsr_sim.episode import Arena
from vsr_sim.tasks import STEPS, make_task

BODIES = 3
REPEATS = 3                 # the fastest of these counts: noise only ever adds time


def full(arena: Arena, x: np.ndarray) -> tuple[float, float]:
    """(wall seconds of one episode, seconds inside its sim.step calls)."""
    sim, step = arena.sim, arena.sim.step
    inside = [0.0]

    def timed_step():
        start = time.perf_counter()
        unstable = step()
        inside[0] += time.perf_counter() - start
        return unstable

    sim.step = timed_step
    try:
        start = time.perf_counter()
        arena.run(x)
        return time.perf_counter() - start, inside[0]
    finally:
        del sim.step


def bare(arena: Arena) -> float:
    """Wall seconds of the bare loop with constant actions."""
    sim = arena.sim
    start = time.perf_counter()
    sim.reset()
    sim.set_action("robot", np.ones(arena.observer.n_actuators))
    for _ in range(STEPS):
        if sim.step():
            break
    return time.perf_counter() - start


def main() -> None:
    rng = np.random.default_rng(0)
    worst = 0.0
    for name in ("simple", "carry"):
        task = make_task(name)
        totals = np.zeros(3)                      # episode, inside sim.step, bare constant
        for _ in range(BODIES):
            arena = Arena(random_body(rng), task)
            x = rng.random(task.parameter_count)
            times = [(*full(arena, x), bare(arena)) for _ in range(REPEATS)]
            totals += np.min(times, axis=0)
        episode, stepping, constant = totals / BODIES
        worst = max(worst, episode / stepping)
        print(f"{name}: episode {episode:.3f} s, of which sim.step {stepping:.3f} s: ratio "
              f"{episode / stepping:.4f}; bare loop with constant actions {constant:.3f} s: "
              f"ratio {episode / constant:.4f}")
    print(f"episode_overhead_ratio: {worst:.4f}")


if __name__ == "__main__":
    main()
