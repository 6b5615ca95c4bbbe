"""Observations against the real simulator: point-mass numbering, areas, velocities."""
import numpy as np
import pytest

from vsr_evolution.core.genotype import random_body
from vsr_sim import body as vbody
from vsr_sim.episode import Arena
from vsr_sim.observation import Observer, corner_points
from vsr_sim.tasks import make_task

# Cells (0, 1) and (1, 2) meet only at a corner, with (0, 2) and (1, 1) empty.
CHECKERBOARD = vbody.parse("33000/30300/33300/00000/00000")


def rest_corners(body, start):
    """Where TL, TR, BL, BR of each filled cell lie before any step (voxel units)."""
    x, y = start
    return np.array([[(x + c + dc, y + 5 - r - dr) for dr, dc in ((0, 0), (0, 1), (1, 0), (1, 1))]
                     for r, c in np.argwhere(body != 0)], dtype=float)


@pytest.mark.parametrize("body", [CHECKERBOARD, vbody.parse("33333/30003/30003/30003/33333")]
                         + [random_body(np.random.default_rng(seed)) for seed in range(30)])
def test_corner_numbering_is_evogyms(body):
    task = make_task("simple")
    arena = Arena(body, task)         # checks the point count and actuator order itself
    positions = arena.sim.object_pos_at_time(0, "robot")
    corners, n = corner_points(body)
    assert n == positions.shape[1]
    got = np.stack([positions[0][corners], positions[1][corners]], axis=-1)
    assert np.allclose(got, rest_corners(body, task.start))


def test_checkerboard_corner_keeps_two_point_masses():
    corners, _ = corner_points(CHECKERBOARD)
    cells = [tuple(c) for c in np.argwhere(CHECKERBOARD != 0)]
    br_of_upper, tl_of_lower = corners[cells.index((0, 1))][3], corners[cells.index((1, 2))][0]
    assert br_of_upper != tl_of_lower
    positions = Arena(CHECKERBOARD, make_task("simple")).sim.object_pos_at_time(0, "robot")
    assert np.allclose(positions[:, br_of_upper], positions[:, tl_of_lower])


def test_observation_at_rest():
    body = vbody.parse("00000/00000/00000/13000/22224")
    arena = Arena(body, make_task("simple"))
    sim = arena.sim
    rows = arena.observer.observe(sim.object_pos_at_time(0, "robot"), sim.object_vel_at_time(0, "robot"),
                                  None, step=30)
    assert rows.shape == (2, 28)              # actuators at (3, 1) and (4, 4), row-major
    cells = rows[:, :27].reshape(2, 9, 3)
    # (3, 1): neighbourhood rows 2..4, cols 0..2 -> filled: (3,0) (3,1) (4,0) (4,1) (4,2)
    assert np.allclose(cells[0, :, 0], [0, 0, 0, 1, 1, 0, 1, 1, 1])
    # (4, 4): rows 3..5, cols 3..5 -> filled: (4, 3) (4, 4)
    assert np.allclose(cells[1, :, 0], [0, 0, 0, 1, 1, 0, 0, 0, 0])
    assert np.allclose(cells[:, :, 1:], 0)
    assert np.all(rows[:, -1] == 5)


def test_velocities_are_corner_means_and_package_distance_is_nearest_per_axis():
    body = vbody.parse("00000/00000/00000/33000/33000")
    task = make_task("carry")
    arena = Arena(body, task)
    sim = arena.sim
    rng = np.random.default_rng(5)
    for _ in range(60):
        sim.set_action("robot", rng.uniform(0.6, 1.6, 4))
        sim.step()
    t = sim.get_time()
    pos, vel = sim.object_pos_at_time(t, "robot"), sim.object_vel_at_time(t, "robot")
    package = sim.object_pos_at_time(t, "package")
    rows = arena.observer.observe(pos, vel, package, step=t)
    corners, _ = corner_points(body)
    self_cell = rows[:, 12:15]                  # the centre of the 3 x 3 neighbourhood
    for i in range(4):
        assert self_cell[i, 1] == pytest.approx(vel[0][corners[i]].mean())
        assert self_cell[i, 2] == pytest.approx(vel[1][corners[i]].mean())
        dx = [p - c for c in pos[0][corners[i]] for p in package[0]]
        dy = [p - c for c in pos[1][corners[i]] for p in package[1]]
        assert rows[i, 27] == pytest.approx(min(dx, key=abs))
        assert rows[i, 28] == pytest.approx(min(dy, key=abs))
    assert rows.shape == (4, 30) and np.all(rows[:, -1] == t % 25)


def test_the_voxel_area_is_the_shoelace_area_or_the_authors_edges():
    body = vbody.parse("00000/00000/00000/00000/30000")
    shoelace, edges = (Observer(body, 28, False, area) for area in ("shoelace", "edges"))
    # One voxel's corners TL, TR, BL, BR (points 0..3): a parallelogram of edges (2, 1) and (1, -1), area 3.
    pos = np.array([[0.0, 2.0, 1.0, 3.0], [1.0, 2.0, 0.0, 1.0]])
    vel = np.zeros((2, 4))
    assert shoelace.observe(pos, vel, None, 0)[0, 12] == pytest.approx(3.0)
    assert edges.observe(pos, vel, None, 0)[0, 12] == pytest.approx(np.hypot(2, 1) * np.hypot(1, -1))
    square = np.array([[0.0, 1.0, 0.0, 1.0], [1.0, 1.0, 0.0, 0.0]])
    assert shoelace.observe(square, vel, None, 0)[0, 12] == edges.observe(square, vel, None, 0)[0, 12] == 1.0
