"""The 5 x 5 voxel body as the simulator and the strategies see it.

Validation, geometry (dissimilarity, descriptors) and nothing that varies a body: the
genetic operators live in vsr_evolution. It sits here, at the bottom of the package
graph, because the simulator (validation), the sample archive (Similar-* strategies)
and the GA (diversity) all need it.
"""
import numpy as np

SIZE = 5
EMPTY, RIGID, SOFT, H_ACT, V_ACT = range(5)
ACTUATORS = (H_ACT, V_ACT)


def problem(body) -> str | None:
    """What makes `body` invalid, or None when it is a body the simulator can run."""
    array = np.asarray(body)
    if array.shape != (SIZE, SIZE):
        return f"body must be {SIZE} x {SIZE}, got shape {array.shape}"
    if not np.issubdtype(array.dtype, np.number) or not np.all(np.isfinite(array)) \
            or not np.all(array == np.round(array)):
        return "body values must be integers 0..4"
    if array.min() < EMPTY or array.max() > V_ACT:
        return f"body values must be in 0..4, got {sorted(set(array.ravel().tolist()))}"
    filled = array != EMPTY
    if not filled.any():
        return "body is empty"
    parts = four_connected_parts(filled)
    if parts != 1:
        return f"body is not 4-connected: {parts} separate parts"
    if not np.isin(array, ACTUATORS).any():
        return "body has no actuator (voxel type 3 or 4)"
    return None


def four_connected_parts(filled: np.ndarray) -> int:
    """The number of 4-connected parts of the True cells (a flood fill: scipy's
    ndimage.label gives the same count, but importing it cost every node 0.3 s)."""
    left = set(zip(*np.nonzero(filled)))
    parts = 0
    while left:
        parts += 1
        stack = [left.pop()]
        while stack:
            row, col = stack.pop()
            for cell in ((row - 1, col), (row + 1, col), (row, col - 1), (row, col + 1)):
                if cell in left:
                    left.remove(cell)
                    stack.append(cell)
    return parts


def validate(body) -> np.ndarray:
    """The body as a 5 x 5 int array; ValueError naming the problem if it is not valid."""
    message = problem(body)
    if message:
        raise ValueError(message)
    return np.asarray(body).astype(np.int64)


def has_diagonal_contact(body: np.ndarray) -> bool:
    """True if two voxels meet only at a corner (both other cells of their 2 x 2 empty): the
    bodies whose point masses the authors' code numbers wrongly (docs/method.md)."""
    f = np.asarray(body) != EMPTY
    return bool(((f[:-1, :-1] & f[1:, 1:] & ~f[:-1, 1:] & ~f[1:, :-1]) |
                 (f[:-1, 1:] & f[1:, :-1] & ~f[:-1, :-1] & ~f[1:, 1:])).any())


def centre_of_mass(body: np.ndarray) -> np.ndarray:
    """Mean (row, column) of the filled cells."""
    return np.argwhere(body != EMPTY).mean(axis=0)


def dissimilarity(a: np.ndarray, b: np.ndarray) -> int:
    """Hamming distance of two bodies after aligning their centres of mass.

    b is shifted by the integer offset nearest to com(a) - com(b) (numpy's round half
    to even, so d(a, b) == d(b, a)); cells shifted out of the 5 x 5 grid count as
    different from the empty cells of a they leave behind.
    """
    shift = np.rint(centre_of_mass(a) - centre_of_mass(b)).astype(int)
    pad = SIZE
    canvas_a = np.zeros((3 * SIZE, 3 * SIZE), dtype=np.int64)
    canvas_b = np.zeros_like(canvas_a)
    canvas_a[pad:pad + SIZE, pad:pad + SIZE] = a
    row, col = pad + shift[0], pad + shift[1]
    canvas_b[row:row + SIZE, col:col + SIZE] = b
    return int(np.count_nonzero(canvas_a != canvas_b))


def active_rate(body: np.ndarray) -> float:
    """Share of the body's voxels that are actuators."""
    return float(np.isin(body, ACTUATORS).sum() / np.count_nonzero(body))


def compactness(body: np.ndarray) -> float:
    """Body area over the area of the convex hull of its voxels (unit squares)."""
    from scipy.spatial import ConvexHull  # here: only the analysis needs it

    cells = np.argwhere(body != EMPTY)
    corners = (cells[:, None, :] + np.array([[0, 0], [0, 1], [1, 0], [1, 1]])).reshape(-1, 2)
    return float(len(cells) / ConvexHull(corners).volume)


def parse(text: str) -> np.ndarray:
    """A body from text: 5 rows of 5 digits, top row first, separated by '/' or ','."""
    rows = text.replace(",", "/").split("/")
    if len(rows) != SIZE or any(len(row) != SIZE or not row.isdigit() for row in rows):
        raise ValueError(f"body {text!r} must be {SIZE} rows of {SIZE} digits separated by '/', "
                         "e.g. 00000/33333/30003/30003/40004")
    return validate([[int(ch) for ch in row] for row in rows])


def to_text(body: np.ndarray) -> str:
    """The text form that parse reads."""
    return "/".join("".join(str(int(v)) for v in row) for row in np.asarray(body))
