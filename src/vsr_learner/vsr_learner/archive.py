"""The sample archive: every learned robot's samples, by generation, and teacher choice.

The reference run and the sample-archive node answer teacher requests through this one
class, so a distributed run inherits exactly what a run in one process inherits: the
teachers of generation g are the robots of generation g - 1, and the random strategies
draw from the stream keyed by (run seed, g, robot, "teachers").
"""
from dataclasses import replace

import numpy as np

from vsr_learner.strategies import Teacher, choose
from vsr_sim.seeding import stream


class NotYet(ValueError):
    """A teacher request that may succeed later: the generation asked for has not
    reached the archive, or not all of its robots have."""


class Archive:
    def __init__(self):
        self._sizes: dict[int, int] = {}                       # generation -> population size
        self._robots: dict[int, dict[int, Teacher]] = {}

    def open_generation(self, generation: int, size: int) -> None:
        """Announce a generation of `size` robots (before or after its first results)."""
        if size < 1:
            raise ValueError(f"generation {generation} must have at least one robot")
        if self._sizes.setdefault(generation, size) != size:
            raise ValueError(f"generation {generation} already has {self._sizes[generation]} robots")

    def add(self, generation: int, teacher: Teacher) -> bool:
        """Store a learned robot; False (and nothing changes) if it is already stored."""
        size = self._sizes.get(generation)
        if size is None:
            raise ValueError(f"generation {generation} does not exist")
        if not 0 <= teacher.index < size:
            raise ValueError(f"robot {teacher.index} is outside generation {generation} (size {size})")
        robots = self._robots.setdefault(generation, {})
        if teacher.index in robots:
            return False
        robots[teacher.index] = teacher
        return True

    def drop_before(self, generation: int) -> None:
        """Forget the generations before `generation` (a run in one process needs only the last)."""
        for g in [g for g in self._sizes if g < generation]:
            del self._sizes[g]
            self._robots.pop(g, None)

    def counts(self) -> dict[int, tuple[int, int]]:
        """Per generation: (robots stored, population size)."""
        return {g: (len(self._robots.get(g, {})), size) for g, size in sorted(self._sizes.items())}

    def complete(self, generation: int) -> bool:
        stored, size = self.counts().get(generation, (0, None))
        return stored == size

    def teachers(self, generation: int) -> list[Teacher]:
        """The learned robots of a complete generation, by index; NotYet if it is newer
        than the ones known or not complete."""
        if generation not in self._sizes:
            if generation > max(self._sizes, default=-1):
                raise NotYet(f"generation {generation} does not exist yet")
            raise ValueError(f"generation {generation} does not exist (any more)")
        if not self.complete(generation):
            stored, size = self.counts()[generation]
            raise NotYet(f"generation {generation} is not complete: {stored} of {size} robots stored")
        return [self._robots[generation][i] for i in range(self._sizes[generation])]

    def initial_samples(self, seed: int, strategy: str, generation: int, robot: int, body: np.ndarray,
                        parent: int | None, n_0: int, first: int = 0,
                        similar_ties: str = "fitness") -> tuple[list[int], list[np.ndarray]]:
        """(teachers, samples) for robot `robot` of `generation` of the run with `seed`;
        with `first`, each teacher is seen through its first `first` samples only."""
        if generation < 1:
            raise ValueError("generation 0 has no teachers")
        teachers = self.teachers(generation - 1)
        if first:
            teachers = [replace(t, X=t.X[:first], q=t.q[:first]) for t in teachers]
        return choose(strategy, teachers, body, parent, stream(seed, generation, robot, "teachers"), n_0,
                      similar_ties)
