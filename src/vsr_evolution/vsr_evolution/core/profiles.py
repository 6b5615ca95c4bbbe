"""The method profiles: `paper` (the default) follows the paper where it speaks, and
`authors` the authors' code where the two disagree or the paper says nothing
(docs/method.md, row by row). Neither copies the authors' bugs.

Both profiles share the rules the paper is silent on and that follow the authors' code
(an episode makes all its steps, Similar-* ties go to the fitter): those are RunConfig's
`on_instability` and `similar_ties`, so that runs recorded before them replay with
LEGACY_RULES.
"""
from dataclasses import dataclass
from typing import Callable

import numpy as np

from vsr_evolution.core.genotype import mutate, mutate_voxels

LEGACY_RULES = {"on_instability": "stop", "similar_ties": "index"}     # runs made before 2026-12-20 (paper)


@dataclass(frozen=True)
class Profile:
    first_random: int | None        # generation 0's random samples before BO (None: n0)
    mutate: Callable[[np.ndarray, np.random.Generator], np.ndarray]
    random_body_from_actuator: bool  # a random body grows from an actuator voxel
    tournament_with_replacement: bool
    voxel_area: str                 # vsr_sim.tasks.VOXEL_AREAS


PROFILES = {
    "paper": Profile(first_random=None, mutate=mutate, random_body_from_actuator=False,
                     tournament_with_replacement=False, voxel_area="shoelace"),
    "authors": Profile(first_random=1, mutate=mutate_voxels, random_body_from_actuator=True,
                       tournament_with_replacement=True, voxel_area="edges"),
}


def profile(name: str) -> Profile:
    """The profile of a name; ValueError naming the known ones."""
    if name not in PROFILES:
        raise ValueError(f"unknown profile {name!r}; choose one of {', '.join(PROFILES)}")
    return PROFILES[name]

