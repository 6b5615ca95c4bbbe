"""Variation of bodies (SPEC.md, Body): random bodies, mutation, population diversity.

Both operators return only bodies the simulator accepts (vsr_sim.body.problem is None):
one 4-connected polyomino with at least one actuator. A random body without an
actuator is drawn again, and so is a mutant that breaks a rule.
"""
import itertools

import numpy as np

from vsr_sim import body as vbody

MIN_VOXELS, MAX_VOXELS = 5, 25
RANDOM_SIZE = (10, 20)


def random_body(rng: np.random.Generator) -> np.ndarray:
    """Grow a body from a random cell to a random size in 10..20 by 4-adjacent voxels."""
    while True:
        body = np.zeros((vbody.SIZE, vbody.SIZE), dtype=np.int64)
        target = rng.integers(RANDOM_SIZE[0], RANDOM_SIZE[1] + 1)
        body.flat[rng.integers(body.size)] = rng.integers(1, 5)
        while np.count_nonzero(body) < target:
            frontier = np.flatnonzero(_frontier(body))
            body.flat[frontier[rng.integers(len(frontier))]] = rng.integers(1, 5)
        if vbody.problem(body) is None:
            return body


def _frontier(body: np.ndarray) -> np.ndarray:
    """Empty cells 4-adjacent to the body."""
    filled = body != vbody.EMPTY
    grown = filled.copy()
    grown[1:] |= filled[:-1]
    grown[:-1] |= filled[1:]
    grown[:, 1:] |= filled[:, :-1]
    grown[:, :-1] |= filled[:, 1:]
    return grown & ~filled


def mutate(body: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Change 1, 2 or 3 random cells to another symbol; retry until the body is valid."""
    while True:
        child = body.copy()
        cells = rng.choice(child.size, size=rng.integers(1, 4), replace=False)
        child.flat[cells] = (child.flat[cells] + rng.integers(1, 5, size=len(cells))) % 5
        if MIN_VOXELS <= np.count_nonzero(child) <= MAX_VOXELS and vbody.problem(child) is None:
            return child


def mutate_theta(theta: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Gaussian mutation of an individual learner's brain, kept in the box [0, 1]."""
    return np.clip(theta + rng.normal(0.0, sigma, size=theta.shape), 0.0, 1.0)


def diversity(bodies: list[np.ndarray]) -> float:
    """Mean pairwise dissimilarity of a generation's bodies."""
    pairs = list(itertools.combinations(bodies, 2))
    if not pairs:
        return 0.0
    return float(np.mean([vbody.dissimilarity(a, b) for a, b in pairs]))
