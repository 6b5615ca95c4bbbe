"""Message <-> numpy conversions, with the checks a message allows (no core imports)."""
import numpy as np

from vsr_msgs.msg import Body

BODY_SIDE = 5


def body_to_msg(body) -> Body:
    """A 5 x 5 body array as a Body message (row-major)."""
    array = np.asarray(body)
    if array.shape != (BODY_SIDE, BODY_SIDE):
        raise ValueError(f"body must be {BODY_SIDE} x {BODY_SIDE}, got shape {array.shape}")
    if array.min() < 0 or array.max() > 4:
        raise ValueError("body values must be in 0..4")
    return Body(voxels=array.astype(np.uint8).ravel())


def body_from_msg(msg: Body) -> np.ndarray:
    """The body of a Body message as a 5 x 5 int array; ValueError for symbols above 4."""
    array = np.asarray(msg.voxels, dtype=np.int64).reshape(BODY_SIDE, BODY_SIDE)
    if array.max() > 4:
        raise ValueError(f"body.voxels holds symbol {array.max()}; voxel types are 0..4")
    return array


def parameters_from_msg(values) -> np.ndarray:
    """A parameter vector of a message, finite and in the box [0, 1]."""
    x = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(x)):
        raise ValueError("parameters hold NaN or infinite values")
    if x.size and (x.min() < 0.0 or x.max() > 1.0):
        raise ValueError("parameters must lie in the box [0, 1]")
    return x
