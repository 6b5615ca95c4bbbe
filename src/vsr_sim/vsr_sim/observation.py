"""The observation of every actuator voxel (SPEC.md, Brain, inputs), vectorised.

Index arrays are built once per body; a control step is then a few gathers. Per
actuator, for each cell of its 3 x 3 Moore neighbourhood (row by row from the top left):
area, mean x velocity and mean y velocity of the cell's 4 corner point masses (0 where
no voxel; the area is the shoelace area of the corners, or with "edges" the authors'
|TL-TR| x |TL-BL|); then, with distance inputs, the signed x and y distance from the actuator's
corners to the nearest package point mass (per axis); then the time signal step mod 25.
"""
import numpy as np

from vsr_sim.body import ACTUATORS, EMPTY

TIME_PERIOD = 25


def corner_points(body: np.ndarray) -> tuple[np.ndarray, int]:
    """Point-mass indices (TL, TR, BL, BR) of every filled cell, row-major, and their count.

    This is Evolution Gym's own numbering (ObjectCreator::read_object_from_array): cells
    are visited row by row from the top, each cell's corners in the order TL, TR, BL,
    BR, and a corner is shared with the filled cells around it, except where only two
    diagonal cells meet at it: those keep one point mass each. Any shape of array works
    (top row first), so render can number the package's point masses with it too.
    """
    rows, cols = body.shape

    def filled(r, c):
        return 0 <= r < rows and 0 <= c < cols and body[r, c] != EMPTY

    points: dict = {}
    corners = []
    for r, c in np.argwhere(body != EMPTY):
        ids = []
        for vr, vc in ((r, c), (r, c + 1), (r + 1, c), (r + 1, c + 1)):
            around = frozenset(cell for cell in ((vr - 1, vc - 1), (vr - 1, vc), (vr, vc - 1), (vr, vc))
                               if filled(*cell))
            diagonal_only = len(around) == 2 and all(
                abs(a[0] - b[0]) == 1 and abs(a[1] - b[1]) == 1 for a in around for b in around if a != b)
            key = ((vr, vc), frozenset({(r, c)}) if diagonal_only else around)
            ids.append(points.setdefault(key, len(points)))
        corners.append(ids)
    return np.array(corners, dtype=np.intp), len(points)


class Observer:
    """Builds the observation rows of a body's actuators, in Evolution Gym's actuator order."""

    def __init__(self, body: np.ndarray, n_inputs: int, distance_inputs: bool, voxel_area: str = "shoelace"):
        self.corners, self.n_points = corner_points(body)
        self.edges = voxel_area == "edges"
        self._ring = self.corners[:, [0, 1, 3, 2]]
        self._next = self.corners[:, [1, 3, 2, 0]]
        cells = [tuple(cell) for cell in np.argwhere(body != EMPTY)]
        row_of = {cell: i for i, cell in enumerate(cells)}
        sentinel = len(cells)                       # a row of zeros for empty neighbours
        actuators = [cell for cell in cells if body[cell] in ACTUATORS]
        self.neighbours = np.array([[row_of.get((r + dr, c + dc), sentinel)
                                     for dr in (-1, 0, 1) for dc in (-1, 0, 1)]
                                    for r, c in actuators], dtype=np.intp)
        self.actuator_corners = self.corners[[row_of[cell] for cell in actuators]]
        self.distance_inputs = distance_inputs
        self._cells = np.zeros((sentinel + 1, 3))
        self._rows = np.zeros((len(actuators), n_inputs))

    @property
    def n_actuators(self) -> int:
        return len(self.neighbours)

    def observe(self, pos: np.ndarray, vel: np.ndarray, package: np.ndarray | None,
                step: int) -> np.ndarray:
        """Rows for all actuators from 2 x n point-mass positions and velocities."""
        x, y = pos[0], pos[1]
        cells = self._cells
        if self.edges:          # the lengths of the top and left edges, multiplied
            tl, tr, bl = self.corners[:, 0], self.corners[:, 1], self.corners[:, 2]
            cells[:-1, 0] = np.hypot(x[tr] - x[tl], y[tr] - y[tl]) * np.hypot(x[bl] - x[tl], y[bl] - y[tl])
        else:                   # shoelace area over the corners in ring order TL, TR, BR, BL
            cells[:-1, 0] = 0.5 * np.abs((x[self._ring] * y[self._next] - x[self._next] * y[self._ring]).sum(axis=1))
        cells[:-1, 1:] = vel[:, self.corners].sum(axis=2).T * 0.25
        rows = self._rows
        rows[:, :27] = cells[self.neighbours].reshape(len(rows), 27)
        if self.distance_inputs:
            rows[:, 27:29] = 0.0 if package is None else self._package_distance(pos, package)
        rows[:, -1] = step % TIME_PERIOD
        return rows

    def _package_distance(self, pos: np.ndarray, package: np.ndarray) -> np.ndarray:
        """Per actuator, the signed dx and dy of smallest magnitude over corner-package pairs."""
        out = np.empty((self.n_actuators, 2))
        for axis in (0, 1):
            delta = (package[axis][None, None, :] - pos[axis][self.actuator_corners][:, :, None])
            delta = delta.reshape(self.n_actuators, -1)
            out[:, axis] = delta[np.arange(self.n_actuators), np.abs(delta).argmin(axis=1)]
        return out
