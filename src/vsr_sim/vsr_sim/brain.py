"""The modular brain (SPEC.md, Brain): one small MLP shared by every actuator voxel.

Each actuator feeds its own observation row through the same weights, so the whole
body is one matrix product per control step. BO searches the box [0, 1]^d; `Brain`
maps it linearly to the weight ranges. Layout of the vector: hidden weights (input-
major, n_inputs x 10), hidden biases (10), output weights (10), output bias (1).
"""
import numpy as np
from scipy.special import expit

HIDDEN = 10
ACTION_LOW = 0.6            # actions are ACTION_LOW + sigmoid, in [0.6, 1.6]


def parameter_count(n_inputs: int) -> int:
    return HIDDEN * (n_inputs + 1) + HIDDEN + 1


def check_parameters(x, d: int) -> np.ndarray:
    """x as a float vector of length d inside [0, 1]^d; ValueError naming what is wrong."""
    x = np.asarray(x, dtype=float)
    if x.shape != (d,):
        raise ValueError(f"parameter vector must have length {d}, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("parameter vector has NaN or infinite values")
    if x.min() < 0.0 or x.max() > 1.0:
        raise ValueError("parameters must lie in the box [0, 1]")
    return x


class Brain:
    """The MLP of one parameter vector in [0, 1]^d, for n_inputs inputs per actuator."""

    def __init__(self, parameters: np.ndarray, n_inputs: int):
        x = check_parameters(parameters, parameter_count(n_inputs))
        n_w = n_inputs * HIDDEN
        self.w_hidden = (2.0 * x[:n_w] - 1.0).reshape(n_inputs, HIDDEN)      # [-1, 1]
        self.b_hidden = 0.2 * x[n_w:n_w + HIDDEN] - 0.1                      # [-0.1, 0.1]
        self.w_out = 4.0 * x[n_w + HIDDEN:n_w + 2 * HIDDEN] - 2.0             # [-2, 2]
        self.b_out = 2.0 * x[-1] - 1.0                                       # [-1, 1]

    def act(self, observations: np.ndarray) -> np.ndarray:
        """Actions of all actuators from their observation rows (n_actuators x n_inputs)."""
        hidden = np.maximum(observations @ self.w_hidden + self.b_hidden, 0.0)
        return ACTION_LOW + expit(hidden @ self.w_out + self.b_out)
