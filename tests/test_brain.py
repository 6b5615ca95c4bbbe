"""The modular MLP brain and its parameter space (SPEC.md, Brain)."""
import numpy as np
import pytest

from vsr_sim.brain import Brain, parameter_count
from vsr_sim.tasks import make_task

RNG = np.random.default_rng(0)


def test_parameter_counts():
    assert parameter_count(28) == 301 and parameter_count(30) == 321
    assert make_task("simple").parameter_count == 301
    assert make_task("steps").parameter_count == 301
    assert make_task("carry").parameter_count == 321
    assert make_task("catch", rng=RNG).parameter_count == 321
    assert make_task("simple", distance_inputs_always=True).parameter_count == 321


@pytest.mark.parametrize("fill", [0.0, 1.0, None])
def test_actions_stay_in_range(fill):
    x = RNG.random(301) if fill is None else np.full(301, fill)
    brain = Brain(x, 28)
    observations = np.concatenate([RNG.normal(0, 1e3, (50, 28)), np.zeros((1, 28))])
    actions = brain.act(observations)
    assert actions.shape == (51,)
    assert np.all((actions >= 0.6) & (actions <= 1.6))


def test_box_maps_linearly_to_weight_ranges():
    low, high = Brain(np.zeros(301), 28), Brain(np.ones(301), 28)
    assert low.w_hidden.shape == (28, 10) and np.all(low.w_hidden == -1) and np.all(high.w_hidden == 1)
    assert np.allclose(low.b_hidden, -0.1) and np.allclose(high.b_hidden, 0.1)
    assert np.all(low.w_out == -2) and np.all(high.w_out == 2)
    assert low.b_out == -1 and high.b_out == 1
    middle = Brain(np.full(301, 0.5), 28)
    assert np.all(middle.w_hidden == 0) and np.allclose(middle.b_hidden, 0) and middle.b_out == 0


def test_one_mlp_serves_every_actuator():
    brain = Brain(RNG.random(301), 28)
    rows = RNG.random((4, 28))
    each = [brain.act(row[None])[0] for row in rows]
    assert np.allclose(brain.act(rows), each)
    hidden = np.maximum(rows[0] @ brain.w_hidden + brain.b_hidden, 0)
    assert brain.act(rows[:1])[0] == pytest.approx(0.6 + 1 / (1 + np.exp(-(hidden @ brain.w_out + brain.b_out))))


@pytest.mark.parametrize("x,message", [
    (np.full(300, 0.5), "length 301"),
    (np.full(321, 0.5), "length 301"),
    (np.r_[np.full(300, 0.5), np.nan], "NaN or infinite"),
    (np.r_[np.full(300, 0.5), np.inf], "NaN or infinite"),
    (np.r_[np.full(300, 0.5), 1.5], r"box \[0, 1\]"),
])
def test_bad_parameters_are_named(x, message):
    with pytest.raises(ValueError, match=message):
        Brain(x, 28)
