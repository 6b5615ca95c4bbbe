"""Whole trajectories of episodes, to compare two Evolution Gym builds (see test_simulator.py).

Run as a script in a process whose `evogym` is the build to record (PYTHONPATH first):

    python tests/trajectories.py CASES.json OUT.npz [K N]

With K and N it records only the cases K, K + N, K + 2N, ... (a process's share of N),
each under its own index. Each case is {"task", "body" (5 x 5), "catch_offset", and
"seed" (a random brain) or "action" (a constant action for every actuator); "hanging":
[x, y] adds a soft chain that hangs from a fixed voxel at (x, y)}. For each case OUT.npz
holds q, the time the simulator reached, and every point mass's position and velocity
(the whole world, terrain included) after the reset and at every control step.
"""
import json
import sys

import numpy as np


def _with_hanging(world, x: int, y: int):
    """`world` with a soft chain hanging from a fixed voxel at (x, y): edges between
    fixed and free points, which no task world has."""
    from evogym.utils import get_full_connectivity
    chain = np.array([[5, 5], [2, 1], [2, 2], [1, 2]])
    world.add_from_array("hanging", chain, x, y - 3, connections=get_full_connectivity(chain))
    return world


def record(case: dict) -> dict:
    """q and the whole state at every control step of one episode of `case`."""
    from vsr_sim import episode
    from vsr_sim.episode import CONTROL_EVERY, Arena
    from vsr_sim.tasks import make_task

    task = make_task(case["task"], offset=case.get("catch_offset"))
    world = episode.world
    if "hanging" in case:
        episode.world = lambda t: _with_hanging(world(t), *case["hanging"])
    try:
        arena = Arena(np.array(case["body"]), task)
    finally:
        episode.world = world
    sim = arena.sim
    positions, velocities = [], []

    def keep():
        t = sim.get_time()
        positions.append(np.array(sim.pos_at_time(t)))
        velocities.append(np.array(sim.vel_at_time(t)))

    step = sim.step

    def step_and_keep():
        unstable = step()
        if sim.get_time() % CONTROL_EVERY == 0 or unstable:
            keep()
        return unstable

    sim.step = step_and_keep
    if "action" in case:
        n_actuators = len(sim.get_actuator_indices("robot"))
        sim.set_action = lambda name, _: type(sim).set_action(sim, name, np.full(n_actuators, case["action"]))
    parameters = np.random.default_rng(case.get("seed", 0)).random(task.parameter_count)
    sim.reset()
    keep()
    q = arena.run(parameters)
    return {"q": np.float64(q), "time": np.int64(sim.get_time()),
            "pos": np.stack(positions), "vel": np.stack(velocities)}


def main(cases_path: str, out_path: str, k: str = "0", n: str = "1") -> int:
    cases = json.loads(open(cases_path).read())
    arrays = {}
    for i in range(int(k), len(cases), int(n)):
        for key, value in record(cases[i]).items():
            arrays[f"{i}/{key}"] = value
    np.savez(out_path, **arrays)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
