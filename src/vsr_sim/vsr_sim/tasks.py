"""The four tasks of the paper (SPEC.md, Tasks) as Evolution Gym worlds and a quality.

A Task is plain data (picklable, comparable): which world, where the robot starts, which
objects are added, how many brain inputs it implies, and the two rules of an episode the
paper leaves open (docs/method.md). Catch's package offsets are drawn when the task is
made, once per generation by default.
"""
from dataclasses import dataclass

import numpy as np

from vsr_sim.brain import parameter_count

TASKS = ("simple", "steps", "carry", "catch")
STATIC = ("simple", "steps", "carry")   # the same world every episode (Catch's package moves)
STEPS = 500                 # simulation steps of an episode
DROP_HEIGHT = 1.5           # a package whose lowest point mass ends below this was dropped
ON_INSTABILITY = ("go-on", "stop")     # all 500 steps (the authors'), or end at the first unstable one
VOXEL_AREAS = ("shoelace", "edges")     # the area of the 4 corners, or |TL-TR| x |TL-BL| (the authors')
_WORLDS = {"simple": "simple.json", "steps": "steps.json", "carry": "carry.json", "catch": "simple.json"}


@dataclass(frozen=True)
class Task:
    name: str
    distance_inputs: bool               # the two package-distance inputs of the brain
    catch_offset: tuple[int, int] = (0, 0)
    on_instability: str = "go-on"
    voxel_area: str = "shoelace"

    def __post_init__(self):
        if self.name not in TASKS:
            raise ValueError(f"unknown task {self.name!r}; choose one of {', '.join(TASKS)}")
        ox, oy = self.catch_offset
        if not (-6 <= ox <= 4 and 0 <= oy <= 5) or (self.name != "catch" and (ox, oy) != (0, 0)):
            raise ValueError(f"catch offset {self.catch_offset} is outside x -6..4, y 0..5 "
                             "(or set for a task other than catch)")
        if self.on_instability not in ON_INSTABILITY:
            raise ValueError(f"on_instability must be one of {', '.join(ON_INSTABILITY)}, got {self.on_instability!r}")
        if self.voxel_area not in VOXEL_AREAS:
            raise ValueError(f"voxel_area must be one of {', '.join(VOXEL_AREAS)}, got {self.voxel_area!r}")

    @property
    def has_package(self) -> bool:
        return self.name in ("carry", "catch")

    @property
    def start(self) -> tuple[int, int]:
        """Where the robot's 5 x 5 box is placed (its lower-left corner)."""
        return (16, 1) if self.name == "catch" else (1, 1)

    @property
    def n_inputs(self) -> int:
        return 27 + (2 if self.distance_inputs else 0) + 1

    @property
    def parameter_count(self) -> int:
        return parameter_count(self.n_inputs)

    @property
    def world_file(self) -> str:
        """The world's file in vsr_sim/worlds."""
        return _WORLDS[self.name]

    def catch_objects(self) -> list[tuple[str, str, int, int]]:
        """(name, world file, x, y) of the objects Catch adds to its flat world."""
        if self.name != "catch":
            return []
        ox, oy = self.catch_offset
        return [("package", "package.json", 10 + ox, 41 + oy),
                ("peg1", "peg.json", 6 + ox, 39 + oy),
                ("peg2", "peg.json", 8 + ox, 25 + oy)]


def make_task(name: str, distance_inputs_always: bool = False,
              rng: np.random.Generator | None = None, offset: tuple[int, int] | None = None,
              on_instability: str = "go-on", voxel_area: str = "shoelace") -> Task:
    """A task by name. The package-distance inputs are on where there is a package, or
    everywhere (as zeros) with distance_inputs_always; Catch draws its offsets from rng,
    or takes them as `offset`."""
    if name == "catch" and offset is None:
        if rng is None:
            raise ValueError("the catch task needs a random generator for its package offsets")
        offset = catch_offset(rng)
    offset = tuple(offset) if offset is not None else (0, 0)
    return Task(name, distance_inputs_always or name in ("carry", "catch"), offset, on_instability, voxel_area)


def catch_offset(rng: np.random.Generator) -> tuple[int, int]:
    """Catch's (ox, oy): ox uniform in -6..4, oy uniform in 0..5."""
    return int(rng.integers(-6, 5)), int(rng.integers(0, 6))


def quality(robot_start: np.ndarray, robot_end: np.ndarray,
            package_start: np.ndarray | None, package_end: np.ndarray | None) -> float:
    """q from point-mass positions (2 x n arrays, voxel units) at the start and the end."""
    if package_start is None:
        return float(robot_end[0].mean() - robot_start[0].mean())
    if package_end[1].min() < DROP_HEIGHT:
        return float(-abs(package_end[0].mean() - robot_end[0].mean()))
    return float(package_end[0].mean() - package_start[0].mean())

