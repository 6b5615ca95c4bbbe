"""Cost of one BO suggestion at n = 50, d = 321 over the cost of one Simple episode,
both measured in this process. Prints `bo_suggest_over_episode: X` last."""
import time

import numpy as np

from vsr_evolution.core.genotype import random_body
from vsr_learner.bo import BOSettings, suggest
from vsr_sim.episode import Arena
from vsr_sim.tasks import make_task

SUGGESTIONS = 10
EPISODES = 3


def main() -> None:
    rng = np.random.default_rng(0)
    task = make_task("simple", distance_inputs_always=True)        # d = 321
    arena = Arena(random_body(rng), task)
    X = rng.random((50, task.parameter_count))
    y = np.array([arena.run(x) for x in X[:EPISODES]] + list(rng.normal(0, 5, 50 - EPISODES)))
    start = time.perf_counter()
    for x in X[:EPISODES]:
        arena.run(x)
    episode = (time.perf_counter() - start) / EPISODES
    settings = BOSettings()
    suggest(X, y, settings, np.random.default_rng(SUGGESTIONS))    # imports scikit-learn once
    start = time.perf_counter()
    for i in range(SUGGESTIONS):
        suggest(X, y, settings, np.random.default_rng(i))
    suggestion = (time.perf_counter() - start) / SUGGESTIONS
    print(f"episode {episode:.3f} s, suggestion {suggestion * 1000:.1f} ms "
          f"(n = 50, d = {task.parameter_count})")
    print(f"bo_suggest_over_episode: {suggestion / episode:.4f}")


if __name__ == "__main__":
    main()
