"""The four tasks (SPEC.md, Tasks): worlds, quality rules, Catch offsets, real episodes."""
import numpy as np
import pytest

from vsr_sim import body as vbody
from vsr_sim.episode import Arena, run_episode
from vsr_sim.tasks import TASKS, make_task, quality

WALKER = vbody.parse("00000/33333/30003/30003/40004")


def positions(xs, ys):
    return np.array([xs, ys], dtype=float)


def test_simple_and_steps_quality_is_the_robots_mean_x_displacement():
    start, end = positions([1, 2, 3], [1, 1, 1]), positions([5, 6, 10], [3, 3, 3])
    assert quality(start, end, None, None) == pytest.approx(7 - 2)


def test_carry_quality_is_the_package_displacement_unless_dropped():
    robot_start, robot_end = positions([1, 2], [1, 1]), positions([20, 22], [1, 1])
    package_start = positions([3, 6], [6, 8])
    carried = positions([13, 16], [1.5, 3])               # lowest point exactly at 1.5: not dropped
    assert quality(robot_start, robot_end, package_start, carried) == pytest.approx(10)
    dropped = positions([13, 16], [1.49, 3])
    assert quality(robot_start, robot_end, package_start, dropped) == pytest.approx(-abs(14.5 - 21))


def test_catch_offsets_follow_the_seed():
    draws = [make_task("catch", rng=np.random.default_rng(seed)).catch_offset for seed in range(400)]
    assert {ox for ox, _ in draws} == set(range(-6, 5))
    assert {oy for _, oy in draws} == set(range(0, 6))
    again = [make_task("catch", rng=np.random.default_rng(seed)).catch_offset for seed in range(400)]
    assert draws == again


def test_catch_offsets_can_be_given():
    assert make_task("catch", offset=[2, 1]).catch_offset == (2, 1)
    assert make_task("carry", offset=(0, 0)).distance_inputs
    with pytest.raises(ValueError, match="catch offset"):
        make_task("simple", offset=(1, 0))


def test_catch_world_places_package_and_pegs_by_offset():
    task = make_task("catch", rng=np.random.default_rng(7))
    ox, oy = task.catch_offset
    sim = Arena(WALKER, task).sim
    package, peg1, peg2 = (sim.object_pos_at_time(0, name) for name in ("package", "peg1", "peg2"))
    assert (package[0].min(), package[1].min()) == pytest.approx((10 + ox, 41 + oy))
    assert (peg1[0].min(), peg1[1].min()) == pytest.approx((6 + ox, 39 + oy))
    assert (peg2[0].min(), peg2[1].min()) == pytest.approx((8 + ox, 25 + oy))
    assert sim.object_pos_at_time(0, "robot")[0].min() == 16


def test_carry_world_has_the_carrier_package_on_the_robot():
    package = Arena(WALKER, make_task("carry")).sim.object_pos_at_time(0, "package")
    assert package.shape[1] == 12
    assert (package[0].min(), package[0].max(), package[1].min(), package[1].max()) == pytest.approx((3, 6, 6, 8))


def test_unknown_task_is_named():
    with pytest.raises(ValueError, match="unknown task 'swim'"):
        make_task("swim")
    with pytest.raises(ValueError, match="needs a random generator"):
        make_task("catch")


@pytest.mark.parametrize("name", TASKS)
def test_real_episode_is_finite_and_repeatable(name):
    task = make_task(name, rng=np.random.default_rng(1))
    x = np.random.default_rng(2).random(task.parameter_count)
    arena = Arena(WALKER, task)
    q = arena.run(x)
    assert np.isfinite(q) and q != 0.0
    assert arena.run(x) == q                     # a reset simulator repeats itself exactly
    trace = []
    assert run_episode(WALKER, x, task, trace) == q
    # One frame after the reset and one per step (fewer if the simulator went unstable).
    assert 100 < len(trace) <= 501 and trace[0][0].shape == (2, 24)
    robot_start, package_start = trace[0]
    robot_end, package_end = trace[-1]
    assert quality(robot_start, robot_end, package_start, package_end) == q
    assert (package_start is None) == (name in ("simple", "steps"))


def test_a_body_that_can_hardly_move_still_gets_a_finite_q():
    lump = vbody.parse("00000/00000/00000/11100/11400")
    q = run_episode(lump, np.full(301, 0.5), make_task("steps"))
    assert np.isfinite(q) and abs(q) < 1.0


def test_episode_rejects_bad_input_by_name():
    task = make_task("steps")
    with pytest.raises(ValueError, match="no actuator"):
        run_episode(np.ones((5, 5), int), np.full(301, 0.5), task)
    with pytest.raises(ValueError, match="length 301"):
        run_episode(WALKER, np.full(321, 0.5), task)


# With the random brain of seed 7 this body folds onto itself: Simple reports it unstable
# after 181 steps (tests/test_simulator.py's UNSTABLE case).
FOLDING = np.array([[2, 0, 0, 0, 0], [3, 4, 2, 3, 0], [2, 3, 1, 4, 0], [4, 0, 4, 0, 0], [3, 0, 0, 0, 0]])


def test_an_episode_goes_on_past_instability_and_recovers_unless_its_rule_stops_it():
    going_on = Arena(FOLDING, make_task("simple"))
    theta = np.random.default_rng(7).random(going_on.task.parameter_count)
    q_on = going_on.run(theta)
    assert going_on.unstable[0] == 181 and len(going_on.unstable) < 500 - 181    # a later call succeeded
    stopping = Arena(FOLDING, make_task("simple", on_instability="stop"))
    q = stopping.run(theta)
    assert stopping.unstable == [181]
    assert np.isfinite(q_on) and q_on != q
    assert stopping.run(theta) == q and going_on.run(theta) == q_on            # a reset gives the same again
    with pytest.raises(ValueError, match="on_instability must be one of go-on, stop, got 'halt'"):
        make_task("simple", on_instability="halt")
