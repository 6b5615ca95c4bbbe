"""Where a new robot's first samples come from (SPEC.md, Social learning).

A strategy picks teachers among the learned robots of the previous generation and
takes parameter vectors from their samples; the learner re-evaluates them on its own
body. Similar-* breaks ties in dissimilarity by fitness, best first, as the authors'
code does (it ranks a population sorted by fitness), or with similar_ties "index" (runs
recorded before 2026-12-20) by the lower index; other ties go to the lower index
(stable sorts), so a choice is exact.
A vector is never taken twice (siblings often share an inherited best sample, and a
repeated point would make the GP's kernel matrix singular): the next best stands in.
"""
from dataclasses import dataclass

import numpy as np

from vsr_sim.body import dissimilarity

SOCIAL = ("parent", "best-one", "best-many", "similar-one", "similar-many",
          "random-one", "random-many")
STRATEGIES = ("no-bo", "individual") + SOCIAL
SIMILAR_TIES = ("fitness", "index")       # Similar-*'s ties in dissimilarity: the fitter, or the lower index
# The approaches as the paper names them, for figures and tables.
PAPER_NAMES = {"no-bo": "No-BO", "individual": "IL", "parent": "Parent", "best-one": "Best-One",
               "best-many": "Best-Many", "similar-one": "Similar-One", "similar-many": "Similar-Many",
               "random-one": "Random-One", "random-many": "Random-Many"}


@dataclass(frozen=True)
class Teacher:
    """A learned robot of the previous generation, as a teacher is seen."""
    index: int
    body: np.ndarray
    X: np.ndarray        # (n, d) its evaluated samples, in evaluation order
    q: np.ndarray        # (n,) their qualities

    @property
    def fitness(self) -> float:
        return float(self.q.max())

    def best(self, k: int) -> list[np.ndarray]:
        """Its k best samples, best first."""
        return [self.X[i] for i in np.argsort(-self.q, kind="stable")[:k]]


def check_strategy(name: str) -> str:
    if name not in STRATEGIES:
        raise ValueError(f"unknown strategy {name!r}; choose one of {', '.join(STRATEGIES)}")
    return name


def choose(strategy: str, teachers: list[Teacher], body: np.ndarray, parent: int | None,
           rng: np.random.Generator, n_0: int = 8, similar_ties: str = "fitness") -> tuple[list[int], list[np.ndarray]]:
    """(indices of the chosen teachers, the samples taken from them) for a social strategy;
    `similar_ties` "index" is the rule of runs recorded before 2026-12-20."""
    check_strategy(strategy)
    if similar_ties not in SIMILAR_TIES:
        raise ValueError(f"similar_ties must be one of {', '.join(SIMILAR_TIES)}, got {similar_ties!r}")
    if strategy not in SOCIAL:
        raise ValueError(f"strategy {strategy!r} takes no teachers")
    if not teachers:
        raise ValueError("no teachers: the previous generation is empty")
    if strategy == "parent":
        chosen = [next((t for t in teachers if t.index == parent), None)]
        if chosen[0] is None:
            raise ValueError(f"parent {parent} is not among the teachers")
    elif strategy.startswith("best"):
        fitness = np.array([t.fitness for t in teachers])
        chosen = [teachers[i] for i in np.argsort(-fitness, kind="stable")]
    elif strategy.startswith("similar"):
        distance = np.array([dissimilarity(body, t.body) for t in teachers])
        fitness = np.array([t.fitness for t in teachers]) if similar_ties == "fitness" else np.zeros(len(teachers))
        chosen = [teachers[i] for i in np.lexsort((-fitness, distance))]
    else:
        chosen = [teachers[i] for i in rng.permutation(len(teachers))]
    chosen = chosen[:n_0] if strategy.endswith("-many") else chosen[:1]
    return [t.index for t in chosen], _distinct_by_rank(chosen, n_0)


def _distinct_by_rank(teachers: list[Teacher], n_0: int) -> list[np.ndarray]:
    """The teachers' best samples, rank by rank (every teacher's best, then every
    second best, ...), skipping repeats of a vector already taken, until n_0: one
    teacher gives its n_0 best, n_0 teachers give the best of each."""
    taken: list[np.ndarray] = []
    ranked = [t.best(len(t.q)) for t in teachers]
    for rank in range(max(len(r) for r in ranked)):
        for samples in ranked:
            if rank < len(samples) and not any(np.array_equal(samples[rank], x) for x in taken):
                taken.append(samples[rank])
                if len(taken) == n_0:
                    return taken
    return taken
