"""One episode: (body, brain parameters, task) -> q, in a real Evolution Gym world.

An Arena holds one body in one task's world and reuses its simulator (reset between
episodes) for the 50 episodes of a learning run; a reset gives the same physics as a
new simulator. An episode is 500 `sim.step()` calls with a new action every 5 steps,
the first from the state at reset. A call can report the robot unstable: that call
does not advance time, and a later one can succeed again. By the task's rule the episode
makes all 500 calls whatever the simulator reports ("go-on", the authors' code), or ends
at the first such call ("stop"); q is measured at the end either way, so a valid body
always gets a finite q. `Arena.unstable` lists the calls that reported instability.
"""
from importlib import resources

import numpy as np
from evogym import EvoSim, EvoWorld, WorldObject
from evogym.utils import get_full_connectivity

from vsr_sim.body import ACTUATORS, validate
from vsr_sim.brain import Brain
from vsr_sim.observation import Observer
from vsr_sim.tasks import STEPS, Task, quality

CONTROL_EVERY = 5
EvoSim._has_displayed_version = True        # no banner on every simulator


def _world_path(name: str) -> str:
    return str(resources.files("vsr_sim").joinpath("worlds", name))


def world(task: Task) -> EvoWorld:
    """The task's world without the robot: its terrain and the parts Catch adds.

    Arena simulates it and vsr_sim.render draws it, so the two cannot diverge. (EvoSim
    orders objects by robot-or-not and name, so adding the robot afterwards is no change.)
    """
    evo_world = EvoWorld.from_json(_world_path(task.world_file))
    for name, file, x, y in task.catch_objects():
        part = WorldObject.from_json(_world_path(file))
        part.set_pos(x, y)
        part.rename(name)
        evo_world.add_object(part)
    return evo_world


class Arena:
    def __init__(self, body, task: Task):
        self.body = validate(body)
        self.task = task
        evo_world = world(task)
        evo_world.add_from_array("robot", self.body, *task.start, connections=get_full_connectivity(self.body))
        self.sim = EvoSim(evo_world)
        self.observer = Observer(self.body, task.n_inputs, task.distance_inputs, task.voxel_area)
        self.package = "package" if task.has_package else None
        self.unstable: list[int] = []        # the steps of the last episode that reported instability
        actuators = np.flatnonzero(np.isin(self.body, ACTUATORS))
        if self.sim.object_pos_at_time(0, "robot").shape[1] != self.observer.n_points or \
                not np.array_equal(self.sim.get_actuator_indices("robot").ravel(), actuators):
            raise RuntimeError("Evolution Gym numbers this body's point masses or actuators "
                               "differently from vsr_sim.observation")

    def _positions(self, name: str | None) -> np.ndarray | None:
        return None if name is None else self.sim.object_pos_at_time(self.sim.get_time(), name)

    def run(self, parameters, trace: list | None = None) -> float:
        """q of one episode; with a list as `trace`, appends (robot, package) point-mass
        positions after the reset and after every step, for rendering."""
        go_on = self.task.on_instability == "go-on"
        brain = Brain(parameters, self.task.n_inputs)
        sim = self.sim
        sim.reset()
        self.unstable = []
        robot_start, package_start = self._positions("robot"), self._positions(self.package)
        if trace is not None:
            trace.append((robot_start, package_start))
        for step in range(STEPS):
            if step % CONTROL_EVERY == 0:
                t = sim.get_time()
                observation = self.observer.observe(sim.object_pos_at_time(t, "robot"),
                                                    sim.object_vel_at_time(t, "robot"),
                                                    self._positions(self.package), step)
                sim.set_action("robot", brain.act(observation))
            if sim.step():
                self.unstable.append(step)
                if not go_on:
                    break
            if trace is not None:
                trace.append((self._positions("robot"), self._positions(self.package)))
        return quality(robot_start, self._positions("robot"), package_start, self._positions(self.package))


def run_episode(body, parameters, task: Task, trace: list | None = None) -> float:
    """q of one episode of `body` with brain `parameters` on `task`."""
    return Arena(body, task).run(parameters, trace)
