"""An episode drawn headless to an animated GIF (or .mp4 with ffmpeg): robot, package,
terrain, and a view that follows the robot. No display or OpenGL is needed.

    trace = []
    Arena(body, task).run(parameters, trace=trace)
    render(body, task, trace, "episode.gif")

Coordinates. Everything is drawn in the units `EvoSim.object_pos_at_time` returns, which
are sim metres / EvoSim.VOXEL_SIZE (0.1), i.e. voxel units. A world-JSON index i is the
cell x = i % grid_width, y = i // grid_width, with y = 0 the *bottom* row (y grows up),
and that cell covers [x, x+1] x [y, y+1]; an object placed with set_pos/add_from_array at
(px, py) shifts its cells by (px, py) (px, py = the lower-left corner of its bounding
box). So the robot (placed at task.start, e.g. (1, 1)) starts with point masses exactly on
integer corners x 1..6, y 1..6. Body arrays are top row first (evogym flips them).

Frames are drawn with Pillow (2x supersampled polygons, then downscaled), which is
several times faster than matplotlib and gives small palette GIFs.
"""
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from evogym import WorldObject
from PIL import Image, ImageDraw

from vsr_sim import episode
from vsr_sim.body import EMPTY, H_ACT, RIGID, SOFT, V_ACT
from vsr_sim.observation import corner_points

FIXED = 5                          # Evolution Gym's voxel type of terrain (no body has it)
FPS = 20
# Close to Evolution Gym's viewer: rigid near-black, soft grey, H orange, V blue.
COLOURS = {
    RIGID: (38, 38, 38),
    SOFT: (191, 191, 191),
    H_ACT: (253, 142, 62),
    V_ACT: (109, 175, 214),
    FIXED: (64, 58, 52),
}
PACKAGE_TINT = (150, 90, 200)      # objects other than the robot get a violet tint
EDGE = (20, 20, 20)
BACKGROUND = (250, 250, 250)


class Scene:
    """Static geometry of a task: terrain squares and the cell structure of moving objects."""

    def __init__(self, body: np.ndarray, task):
        body = np.asarray(body)
        self.body_corners, self.body_points = corner_points(body)
        self.body_types = body[body != EMPTY]               # row-major, like corner_points
        squares, types = [], []

        def add_static(obj: WorldObject):
            for v in obj.voxels:
                x, y = obj.pos.x + v.x, obj.pos.y + v.y
                squares.append((x, y))
                types.append(int(obj.grid[v.y][v.x]))

        self.package_corners = self.package_types = None
        for name, obj in episode.world(task).objects.items():    # the world Arena simulates
            if name == "package":
                self._set_package(obj)
            else:
                add_static(obj)                             # terrain, and Catch's pegs
        self.squares = np.array(squares, dtype=float).reshape(-1, 2)
        self.square_types = np.array(types, dtype=np.int64)
        self.terrain_top = self.squares[:, 1].max() + 1 if len(self.squares) else 0.0

    def _set_package(self, obj: WorldObject):
        structure = np.flipud(np.asarray(obj.grid))        # top row first, like a body
        self.package_corners, self.package_points = corner_points(structure)
        self.package_types = structure[structure != EMPTY]


def _fill(types: np.ndarray, tint=None) -> list[tuple[int, int, int]]:
    out = []
    for t in types:
        c = COLOURS.get(int(t), (255, 0, 255))
        if tint is not None:
            c = tuple(int(0.55 * a + 0.45 * b) for a, b in zip(c, tint))
        out.append(c)
    return out


def frame_geometry(scene: Scene, robot: np.ndarray, package: np.ndarray | None):
    """Quadrilaterals (k x 4 x 2, ring order TL, TR, BR, BL) of the robot and package."""
    ring = [0, 1, 3, 2]
    quads = robot.T[scene.body_corners[:, ring]]
    pquads = None
    if package is not None:
        if scene.package_corners is None or package.shape[1] != scene.package_points:
            raise RuntimeError("Evolution Gym numbers the package's point masses differently "
                               "from vsr_sim.observation (or the task's world has no package)")
        pquads = package.T[scene.package_corners[:, ring]]
    return quads, pquads


def camera_x(trace, i: int) -> float:
    """Robot centre-of-mass x at trace index i (mean of its point masses)."""
    return float(trace[i][0][0].mean())


@dataclass(frozen=True)
class View:
    """The window of one frame: world x at the left edge, world y at the top edge, and
    pixels per voxel unit of the final image."""
    left: float
    top: float
    scale: float

    def pixel(self, x: float, y: float) -> tuple[float, float]:
        """Image (column, row) of world point (x, y); rows grow downwards."""
        return (x - self.left) * self.scale, (self.top - y) * self.scale

    def pixels(self, points) -> list[tuple[float, float]]:
        """pixel of every (x, y) in points, for a Pillow polygon."""
        return [self.pixel(x, y) for x, y in points]


def frames(body, task, trace, step_every: int = 5, width: float = 20.0,
           height: float | None = None, scale: int = 16, label: bool = True):
    """Yield (trace index, RGB PIL image, View) of every `step_every`-th trace entry (and the last).

    The window is `width` voxel units wide and follows the robot's mean x; its y range is
    fixed for the whole episode, from just below the ground to above the highest point
    the robot or package reaches (or `height` units when given)."""
    scene = Scene(body, task)
    index = list(range(0, len(trace), step_every))
    if index[-1] != len(trace) - 1:
        index.append(len(trace) - 1)
    y_low = -0.5
    top = max(float(np.max(r[1])) for r, _ in trace)
    if trace[0][1] is not None:
        top = max(top, max(float(np.max(p[1])) for _, p in trace if p is not None))
    if height is None:
        height = max(width * 0.5, top + 1.5 - y_low)
    ss = 2                                              # supersampling factor
    w_px, h_px = int(round(width * scale)), int(round(height * scale))
    robot_fill = _fill(scene.body_types)
    pkg_fill = None if scene.package_types is None else _fill(scene.package_types, PACKAGE_TINT)
    terrain_fill = _fill(scene.square_types)
    unit = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], dtype=float)     # TL TR BR BL
    for i in index:
        robot, package = trace[i]
        left = camera_x(trace, i) - width / 2
        view = View(left, y_low + height, float(scale))
        fine = View(view.left, view.top, view.scale * ss)   # the supersampled canvas
        img = Image.new("RGB", (w_px * ss, h_px * ss), BACKGROUND)
        draw = ImageDraw.Draw(img)
        # Evolution Gym also has an implicit, infinite floor at y = 0 (bodies that walk
        # off the end of the terrain rest on it): a thin line.
        _, floor_v = fine.pixel(0.0, 0.0)
        draw.line([(0, floor_v), (w_px * ss, floor_v)], fill=(170, 160, 150), width=ss)
        visible = (scene.squares[:, 0] >= left - 1) & (scene.squares[:, 0] <= left + width)
        for (x, y), colour in zip(scene.squares[visible], np.array(terrain_fill)[visible] if len(terrain_fill) else []):
            draw.polygon(fine.pixels(unit + (x, y)), fill=tuple(int(c) for c in colour),
                         outline=(90, 84, 78), width=1)
        quads, pquads = frame_geometry(scene, robot, package)
        if pquads is not None:
            for q, colour in zip(pquads, pkg_fill):
                draw.polygon(fine.pixels(q), fill=colour, outline=EDGE, width=ss)
        for q, colour in zip(quads, robot_fill):
            draw.polygon(fine.pixels(q), fill=colour, outline=EDGE, width=ss)
        img = img.resize((w_px, h_px), Image.LANCZOS)
        if label:
            ImageDraw.Draw(img).text((4, 2), f"{task.name}  step {i}  x {camera_x(trace, i):.2f}",
                                     fill=(0, 0, 0))
        yield i, img, view


def render(body, task, trace, path, step_every: int = 5, scale: int = 16) -> dict:
    """Draw an episode trace (from Arena.run(..., trace=list)) to `path` (.gif or .mp4).

    One frame per `step_every` sim steps (plus the last), at FPS; returns
    {"path", "frames", "bytes"}."""
    if not trace:
        raise ValueError("empty trace: pass the list Arena.run(parameters, trace=...) filled")
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"unsupported output {path.suffix!r}: use .gif or .mp4")
    ffmpeg = shutil.which("ffmpeg")
    if suffix == ".mp4" and ffmpeg is None:
        raise RuntimeError("writing .mp4 needs the ffmpeg executable on PATH (not found); "
                           "install ffmpeg (e.g. apt-get install ffmpeg) or write a .gif")
    images = [img for _, img, _ in frames(body, task, trace, step_every, scale=scale)]
    if suffix == ".gif":
        # One shared adaptive palette keeps GIFs small and stops colours flickering.
        # Built from every (n // 8)-th frame (8 to 15 of them, or all n when n < 8), so an
        # object visible only in some frames (a thrown package) still gets its own colours.
        sample = images[::max(1, len(images) // 8)]
        w, h = images[0].size
        montage = Image.new("RGB", (w, h * len(sample)))
        for k, im in enumerate(sample):
            montage.paste(im, (0, k * h))
        palette = montage.quantize(colors=48, method=Image.Quantize.MEDIANCUT)
        quant = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
        quant[0].save(path, save_all=True, append_images=quant[1:], duration=int(round(1000 / FPS)),
                      loop=0, optimize=False, disposal=1)
    else:
        w, h = images[0].size
        w2, h2 = w - w % 2, h - h % 2                   # yuv420p needs even sizes
        cmd = [ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
               "-s", f"{w2}x{h2}", "-r", str(FPS), "-i", "-", "-pix_fmt", "yuv420p",
               "-vcodec", "libx264", str(path)]
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE)
        for im in images:
            proc.stdin.write(np.asarray(im)[:h2, :w2].tobytes())
        proc.stdin.close()
        if proc.wait() != 0:
            raise RuntimeError(f"ffmpeg failed writing {path}")
    return {"path": str(path), "frames": len(images), "bytes": path.stat().st_size}
