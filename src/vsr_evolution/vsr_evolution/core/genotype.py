"""Variation of bodies (SPEC.md, Body): random bodies, mutation, population diversity.

Every operator returns only bodies the simulator accepts (vsr_sim.body.problem is None):
one 4-connected polyomino with at least one actuator. A random body without an
actuator is drawn again, and so is a mutant that breaks a rule. The `authors` profile's
operators (docs/method.md) are those of the authors' code (robot/body.py): a random body
grown from an actuator voxel, and a mutation that adds, changes or deletes voxels.
"""
import itertools

import numpy as np

from vsr_sim import body as vbody

MIN_VOXELS, MAX_VOXELS = 5, 25
RANDOM_SIZE = (10, 20)


def random_body(rng: np.random.Generator, from_actuator: bool = False) -> np.ndarray:
    """Grow a body from a random cell (of a random type, or with `from_actuator` of an
    actuator type, as the authors' code) to a random size in 10..20 by 4-adjacent voxels."""
    while True:
        body = np.zeros((vbody.SIZE, vbody.SIZE), dtype=np.int64)
        target = rng.integers(RANDOM_SIZE[0], RANDOM_SIZE[1] + 1)
        body.flat[rng.integers(body.size)] = rng.integers(3 if from_actuator else 1, 5)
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


def mutate_voxels(body: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The authors' mutation: add, change or delete (1/3 each) 1, 2 or 3 voxels, one at a
    time, each kept only if the body stays valid; a kind that would leave the body outside
    5..25 voxels is drawn again."""
    while True:
        kind, count = rng.random(), rng.integers(1, 4)
        size = np.count_nonzero(body)
        if (kind < 1 / 3 and size + count > MAX_VOXELS) or (kind >= 2 / 3 and size - count < MIN_VOXELS):
            continue
        child = body.copy()
        for _ in range(count):
            child = _voxel_changed(child, "add" if kind < 1 / 3 else "change" if kind < 2 / 3 else "delete", rng)
        return child


def _voxel_changed(body: np.ndarray, kind: str, rng: np.random.Generator) -> np.ndarray:
    """One add (an empty cell), change (a voxel to another type) or delete; drawn again
    until the body is valid."""
    while True:
        cell = rng.integers(body.size)
        if (body.flat[cell] == vbody.EMPTY) != (kind == "add"):
            continue
        child = body.copy()
        if kind == "add":
            child.flat[cell] = rng.integers(1, 5)
        elif kind == "change":
            while child.flat[cell] == body.flat[cell]:
                child.flat[cell] = rng.integers(1, 5)
        else:
            child.flat[cell] = vbody.EMPTY
        if vbody.problem(child) is None:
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
