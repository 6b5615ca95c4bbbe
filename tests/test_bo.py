"""GP-UCB Bayesian optimisation (SPEC.md, Learning)."""
import numpy as np
import pytest

from vsr_learner.bo import BOSettings, Learning, Posterior, Samples, learn, suggest
from vsr_sim.brain import check_parameters

SETTINGS = BOSettings()


def data(n=50, d=321, seed=0):
    rng = np.random.default_rng(seed)
    return rng.random((n, d)), rng.normal(3.0, 10.0, n)


def test_ucb_matches_scikit_learn_and_its_gradient_matches_finite_differences():
    X, y = data()
    posterior = Posterior(X, y, SETTINGS)
    rng = np.random.default_rng(1)
    for x in [rng.random(321), X[3] + 1e-3]:
        value, grad = posterior.ucb(x, 3.0)
        mu, sigma = posterior.gp.predict(x[None], return_std=True)
        assert value == pytest.approx(mu[0] + 3.0 * sigma[0], rel=1e-9)
        coords = rng.choice(321, 40, replace=False)
        eps = 1e-6
        numeric = [(posterior.ucb(x + eps * e, 3.0)[0] - posterior.ucb(x - eps * e, 3.0)[0]) / (2 * eps)
                   for e in np.eye(321)[coords]]
        assert np.allclose(grad[coords], numeric, rtol=1e-4, atol=1e-6 * np.abs(grad).max())


def test_kernel_is_fixed_matern_5_2_with_length_scale_10():
    X, y = data(10, 5)
    gp = Posterior(X, y, SETTINGS).gp
    assert gp.kernel_.nu == 2.5 and gp.kernel_.length_scale == 10.0 and gp.alpha == 1e-10
    assert gp.kernel_.get_params() == gp.kernel.get_params()    # never refitted


def test_suggestion_lies_in_the_box_and_beats_random_search():
    X, y = data(20, 30)
    x = suggest(X, y, SETTINGS, np.random.default_rng(2))
    assert x.shape == (30,) and x.min() >= 0.0 and x.max() <= 1.0
    posterior = Posterior(X, y, SETTINGS)
    others = np.random.default_rng(3).random((10 * SETTINGS.candidates, 30))    # ten times its own candidates
    assert posterior.ucb(x, SETTINGS.kappa)[0] > posterior.ucb_many(others, SETTINGS.kappa).max()


def test_repeated_points_do_not_break_the_posterior():
    X, y = data(10, 8)
    X = np.vstack([X, X[:3]])
    y = np.r_[y, y[:3]]
    value, grad = Posterior(X, y, SETTINGS).ucb(X[0], 3.0)
    assert np.isfinite(value) and np.all(np.isfinite(grad))


def test_learn_evaluates_initial_samples_first_and_returns_the_best():
    settings = BOSettings(n_final=12, n_0=8)
    initial = [np.full(6, v) for v in (0.1, 0.9, 0.5)]
    seen = []

    def evaluate(x):
        seen.append(x.copy())
        return -float(np.sum((x - 0.7) ** 2))

    samples = learn(evaluate, Learning(6, initial, settings, np.random.default_rng(3)))
    assert len(samples.q) == 12 and len(seen) == 12
    for i in range(3):
        assert np.array_equal(seen[i], initial[i])
    x, q = samples.best()
    assert q == max(samples.q) and np.array_equal(x, samples.X[int(np.argmax(samples.q))])


def test_without_initial_samples_the_first_n0_are_random():
    settings = BOSettings(n_final=10, n_0=4)
    samples = learn(lambda x: float(x.sum()), Learning(5, [], settings, np.random.default_rng(4)))
    expected = np.random.default_rng(4).random((4, 5))
    assert np.array_equal(np.array(samples.X[:4]), expected)


def test_no_bo_draws_every_sample_at_random():
    settings = BOSettings(n_final=10, n_0=4)
    samples = learn(lambda x: float(x.sum()), Learning(5, [], settings, np.random.default_rng(5), use_bo=False))
    assert np.array_equal(np.array(samples.X), np.random.default_rng(5).random((10, 5)))


def test_bo_beats_random_search_on_a_smooth_function():
    settings = BOSettings(n_final=30, n_0=5, length_scale=0.5)

    def evaluate(x):
        return -float(np.sum((x - 0.3) ** 2))

    bo = [learn(evaluate, Learning(4, [], settings, np.random.default_rng(s))).best()[1] for s in range(3)]
    rs = [learn(evaluate, Learning(4, [], settings, np.random.default_rng(s), use_bo=False)).best()[1]
          for s in range(3)]
    assert np.mean(bo) > np.mean(rs)


def test_ask_and_tell_take_turns_until_the_budget_is_spent():
    learning = Learning(3, [], BOSettings(n_final=3, n_0=2), np.random.default_rng(6))
    with pytest.raises(RuntimeError, match=r"tell\(\) without ask\(\)"):
        learning.tell(0.0)
    x = learning.ask()
    with pytest.raises(RuntimeError, match=r"ask\(\) twice without tell\(\)"):
        learning.ask()
    learning.tell(float(x.sum()))
    while not learning.done:
        learning.tell(float(learning.ask().sum()))
    assert len(learning.samples.q) == 3 and not learning.next_is_suggestion
    with pytest.raises(RuntimeError, match=r"tell\(\) after the budget is spent"):
        learning.tell(0.0)
    with pytest.raises(RuntimeError, match=r"ask\(\) after the budget is spent"):
        learning.ask()


@pytest.mark.parametrize("initial,use_bo,expected", [
    ([], True, [False, False, True, True]),                 # n_0 = 2 random samples first
    ([np.full(3, 0.5)], True, [False, True, True, True]),   # L_0 instead of them
    ([], False, [False] * 4),
    ([np.full(3, 0.5)], False, [False] * 4),
])
def test_samples_after_n0_or_l0_are_suggestions_and_without_bo_none_are(initial, use_bo, expected):
    learning = Learning(3, initial, BOSettings(n_final=4, n_0=2), np.random.default_rng(7), use_bo=use_bo)
    suggestions = []
    while not learning.done:
        suggestions.append(learning.next_is_suggestion)
        learning.tell(float(learning.ask().sum()))
    assert suggestions == expected


@pytest.mark.parametrize("kwargs,message", [
    ({"n_0": 9, "n_final": 8}, "n_0 <= n_final"),
    ({"n_0": 0}, "n_0 <= n_final"),
    ({"length_scale": 0}, "length_scale"),
])
def test_bad_settings_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        BOSettings(**kwargs)


def test_bad_parameters_are_named():
    with pytest.raises(ValueError, match="length 5"):
        check_parameters(np.zeros(4), 5)
    with pytest.raises(ValueError, match="NaN"):
        check_parameters(np.full(5, np.nan), 5)
    with pytest.raises(ValueError, match="box"):
        check_parameters(np.full(5, 2.0), 5)
    with pytest.raises(ValueError, match="exceed n_final"):
        Learning(2, [np.zeros(2)] * 3, BOSettings(n_final=2, n_0=1), np.random.default_rng())


def test_samples_best_takes_the_first_of_equals():
    samples = Samples()
    for x, q in ((np.zeros(2), 1.0), (np.ones(2), 3.0), (np.full(2, 0.5), 3.0)):
        samples.add(x, q)
    assert np.array_equal(samples.best()[0], np.ones(2))
