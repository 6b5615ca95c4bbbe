"""Controller overhead of an episode, measured against the bare simulator in this process.

For the same bodies and worlds: the full episode (observation and brain every 5
steps) against the bare `sim.step()` loop. Two baselines: the bare loop replaying the
actions the controller chose (same physics, so the ratio is the controller's cost),
and the bare loop with constant actions (the issue's baseline; the robot then moves
differently, so physics costs differ too). Prints both, `episode_overhead_ratio: X`
(replayed actions, worst of Simple and Carry) last.
"""
import time

import numpy as np

from vsr_evolution.genotype import random_body
from vsr_sim.episode import CONTROL_EVERY, Arena
from vsr_sim.tasks import STEPS, make_task

BODIES = 3
REPEATS = 2


def full(arena: Arena, x: np.ndarray, actions: list) -> float:
    """Seconds of one full episode; the actions it sends are appended to `actions`."""
    sim, set_action = arena.sim, arena.sim.set_action
    sim.set_action = lambda name, action: (actions.append(action.copy()), set_action(name, action))
    try:
        start = time.perf_counter()
        arena.run(x)
        return time.perf_counter() - start
    finally:
        del sim.set_action


def bare(arena: Arena, actions: list) -> float:
    """Seconds of the bare step loop sending `actions` (one per control period)."""
    sim = arena.sim
    start = time.perf_counter()
    sim.reset()
    for step in range(STEPS):
        if step % CONTROL_EVERY == 0:
            sim.set_action("robot", actions[min(step // CONTROL_EVERY, len(actions) - 1)])
        if sim.step():
            break
    return time.perf_counter() - start


def main() -> None:
    rng = np.random.default_rng(0)
    worst = 0.0
    for name in ("simple", "carry"):
        task = make_task(name)
        totals = np.zeros(3)                      # full, replayed, constant
        for _ in range(BODIES):
            arena = Arena(random_body(rng), task)
            x = rng.random(task.parameter_count)
            constant = [np.ones(arena.observer.n_actuators)]
            for _ in range(REPEATS):              # interleaved, so drift hits all alike
                actions = []
                totals += (full(arena, x, actions), bare(arena, actions), bare(arena, constant))
        full_s, replay_s, constant_s = totals / (BODIES * REPEATS)
        worst = max(worst, full_s / replay_s)
        print(f"{name}: full {full_s:.3f} s, bare with replayed actions {replay_s:.3f} s, "
              f"bare with constant actions {constant_s:.3f} s per episode; "
              f"ratio {full_s / replay_s:.4f} (constant actions: {full_s / constant_s:.4f})")
    print(f"episode_overhead_ratio: {worst:.4f}")


if __name__ == "__main__":
    main()
