"""pytest for render.py: GIF output, frame count, and frame geometry against the sim."""
import json
import shutil
from importlib import resources

import numpy as np
import pytest
from PIL import Image

from vsr_sim import render
from vsr_sim.episode import Arena
from vsr_sim.tasks import make_task

BODY = np.array([[0, 0, 0, 0, 0],
                 [3, 3, 3, 3, 3],
                 [1, 0, 0, 0, 2],
                 [4, 0, 0, 0, 4],
                 [4, 0, 0, 0, 4]])


def episode(name, seed=3):
    rng = np.random.default_rng(seed)
    task = make_task(name, rng=rng)
    trace = []
    Arena(BODY, task).run(rng.uniform(0, 1, task.parameter_count), trace=trace)
    return task, trace


@pytest.fixture(scope="module")
def carry():
    return episode("carry")


@pytest.fixture(scope="module")
def steps():
    return episode("steps")


def test_gif_frames_and_size(carry, tmp_path):
    task, trace = carry
    assert len(trace) == 501
    info = render.render(BODY, task, trace, tmp_path / "e.gif", step_every=5, scale=12)
    path = tmp_path / "e.gif"
    assert path.stat().st_size > 0 and info["bytes"] == path.stat().st_size
    assert info["frames"] == 101                           # steps 0, 5, ..., 500
    with Image.open(path) as gif:
        assert gif.n_frames == 101                         # Pillow kept every frame
        assert gif.size[0] == 20 * 12 and gif.size[1] >= 10 * 12   # 20 units wide, >= 10 high


def test_uneven_subsampling_keeps_last_state(carry, tmp_path):
    task, trace = carry
    got = [i for i, _, _ in render.frames(BODY, task, trace[:23], step_every=5)]
    assert got == [0, 5, 10, 15, 20, 22]


def test_terrain_matches_world_json():
    """EvoWorld's reading of the JSON is index -> (i % width, i // width), y up."""
    for name in ("simple", "steps", "carry"):
        task = make_task(name)
        data = json.loads(resources.files("vsr_sim").joinpath("worlds", task.world_file).read_text())
        width = data["grid_width"]
        expected = {(i % width, i // width) for obj_name, obj in data["objects"].items()
                    if obj_name != "package" for i in obj["indices"]}
        got = {tuple(map(int, xy)) for xy in render.Scene(BODY, task).squares}
        assert got == expected


def test_start_geometry_is_grid_aligned(carry):
    """At reset every robot/package quad is the unit square of its cell in world coordinates."""
    task, trace = carry
    scene = render.Scene(BODY, task)
    quads, pquads = render.frame_geometry(scene, *trace[0])
    x0, y0 = task.start
    cells = np.argwhere(BODY != 0)
    for (r, c), q in zip(cells, quads):
        x, y = x0 + c, y0 + (4 - r)                        # body row 0 is the top
        assert np.allclose(q, [[x, y + 1], [x + 1, y + 1], [x + 1, y], [x, y]], atol=1e-6)
    # carry.json's package: indices 603..605, 703..705 in a 100-wide grid -> x 3..5, y 6..7
    assert pquads is not None and len(pquads) == 6
    assert np.allclose(pquads[:, :, 0].min(), 3) and np.allclose(pquads[:, :, 0].max(), 6)
    assert np.allclose(pquads[:, :, 1].min(), 6) and np.allclose(pquads[:, :, 1].max(), 8)


def test_catch_package_and_pegs():
    task = make_task("catch", rng=np.random.default_rng(0))
    ox, oy = task.catch_offset
    arena = Arena(BODY, task)
    package = arena.sim.object_pos_at_time(0, "package")
    scene = render.Scene(BODY, task)
    _, pquads = render.frame_geometry(scene, arena.sim.object_pos_at_time(0, "robot"), package)
    assert np.isclose(pquads[..., 0].min(), 10 + ox) and np.isclose(pquads[..., 1].min(), 41 + oy)
    pegs = {tuple(map(int, s)) for s in scene.squares if s[1] > 1}
    assert pegs == {(6 + ox + k, 39 + oy) for k in range(5)} | {(8 + ox + k, 25 + oy) for k in range(5)}


def close(a, b, tol=12):
    return max(abs(int(p) - int(q)) for p, q in zip(a, b)) <= tol


def test_pixels_robot_above_terrain(steps):
    """In the drawn frame at reset, cell centres have their voxel colour and the ground
    under the robot is terrain colour; and the robot is never drawn inside the terrain."""
    task, trace = steps
    (i, img, view), = [f for f in render.frames(BODY, task, trace[:1], label=False)]
    x0, y0 = task.start
    for r, c in np.argwhere(BODY != 0):
        u, v = view.pixel(x0 + c + 0.5, y0 + (4 - r) + 0.5)
        assert close(img.getpixel((int(u), int(v))), render.COLOURS[BODY[r, c]])
    u, v = view.pixel(x0 + 2.5, 0.5)                       # ground row y 0..1 under the robot
    assert close(img.getpixel((int(u), int(v))), render.COLOURS[render.FIXED])
    u, v = view.pixel(x0 + 2.5, 2.5)                       # the hole of the arch is background
    assert close(img.getpixel((int(u), int(v))), render.BACKGROUND)
    # Over the whole episode no robot point mass is deep inside a terrain cell.
    squares = render.Scene(BODY, task).squares
    for robot, _ in trace[::5]:
        for x, y in robot.T:
            inside = (squares[:, 0] + 0.2 < x) & (x < squares[:, 0] + 0.8) & \
                     (squares[:, 1] + 0.2 < y) & (y < squares[:, 1] + 0.8)
            assert not inside.any()


def test_camera_follows_robot():
    """In every frame the actuator-coloured pixels (the body is left-right symmetric)
    are centred in the image, while the robot travels far more than the tolerance."""
    task, trace = episode("steps", seed=0)
    travel = trace[-1][0][0].mean() - trace[0][0][0].mean()
    assert abs(travel) > 5                                 # a still camera would lose it
    actuator = np.array([render.COLOURS[render.H_ACT], render.COLOURS[render.V_ACT]])
    for i, img, view in render.frames(BODY, task, trace, step_every=100, label=False):
        rgb = np.asarray(img).astype(int)
        drawn = (np.abs(rgb[:, :, None] - actuator).max(axis=3) <= 12).any(axis=2)
        assert drawn.sum() > 500, f"robot not in frame {i}"
        column = np.argwhere(drawn)[:, 1].mean()
        assert abs(column - img.size[0] / 2) < 0.5 * view.scale, f"frame {i}"


def test_package_of_unknown_structure_raises(carry):
    task, trace = carry
    robot, package = trace[0]
    with pytest.raises(RuntimeError, match="package"):
        render.frame_geometry(render.Scene(BODY, task), robot, package[:, :-1])


@pytest.mark.skipif(shutil.which("ffmpeg") is not None, reason="ffmpeg is installed")
def test_mp4_without_ffmpeg_names_it(carry, tmp_path):
    task, trace = carry
    with pytest.raises(RuntimeError, match="ffmpeg"):
        render.render(BODY, task, trace, tmp_path / "e.mp4")
    assert not (tmp_path / "e.mp4").exists()
