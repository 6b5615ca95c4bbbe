"""GP-UCB Bayesian optimisation of a brain in the box [0, 1]^d (SPEC.md, Learning).

The posterior is scikit-learn's GaussianProcessRegressor with a fixed Matern 5/2 kernel
(never refitted). The acquisition mu + kappa sigma is maximised by L-BFGS-B with its
analytic gradient: at d = 321 numerical gradients cost more than the episode they pick.
"""
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.linalg import cho_solve

from vsr_sim.brain import check_parameters

# scikit-learn and scipy.optimize are imported where BO first needs them: the nodes that
# only pass jobs and results around (manager, archive, launcher) import this module for
# BOSettings and would pay about 0.8 s of CPU each at start-up for nothing.

SQRT5 = np.sqrt(5.0)
MAX_ALPHA = 1e-4


@dataclass(frozen=True)
class BOSettings:
    """Settings of one BO run; the defaults are the paper's."""
    n_final: int = 50           # evaluated samples per body, inherited ones included
    n_0: int = 8                # samples before BO starts suggesting
    length_scale: float = 10.0
    alpha: float = 1e-10
    kappa: float = 3.0
    candidates: int = 1000      # random points scored before the local searches
    restarts: int = 3           # L-BFGS-B runs, from the best candidates and samples

    def __post_init__(self):
        if not 1 <= self.n_0 <= self.n_final:
            raise ValueError(f"need 1 <= n_0 <= n_final, got n_0={self.n_0}, n_final={self.n_final}")
        if self.length_scale <= 0 or self.alpha < 0 or self.kappa < 0:
            raise ValueError("length_scale must be > 0, alpha and kappa >= 0")
        if self.candidates < 1 or self.restarts < 1:
            raise ValueError("candidates and restarts must be >= 1")


class Posterior:
    """GP posterior over [0, 1]^d with the mean and deviation, and their gradients."""

    def __init__(self, X: np.ndarray, y: np.ndarray, settings: BOSettings):
        # A point evaluated twice is one observation (its mean q): with alpha 1e-10 a
        # repeated row would make the kernel matrix singular. Should near-repeats still
        # break the Cholesky factorisation, the noise is raised a hundredfold at a time.
        X, which = np.unique(X, axis=0, return_inverse=True)
        which = which.ravel()
        y = np.bincount(which, weights=y) / np.bincount(which)
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import Matern

        kernel = Matern(length_scale=settings.length_scale, length_scale_bounds="fixed", nu=2.5)
        alpha = settings.alpha
        while True:
            try:
                self.gp = GaussianProcessRegressor(kernel, alpha=alpha, optimizer=None,
                                                   normalize_y=True).fit(X, y)
                break
            except np.linalg.LinAlgError:
                if alpha >= MAX_ALPHA:
                    raise
                alpha = max(alpha * 100.0, 1e-12)
        self.X = self.gp.X_train_
        self.length_scale = settings.length_scale
        self.y_mean = float(np.atleast_1d(self.gp._y_train_mean)[0])
        self.y_std = float(np.atleast_1d(self.gp._y_train_std)[0])
        self.weights = self.gp.alpha_.ravel()        # K^-1 y, normalised y
        self.L = self.gp.L_                          # K = L L^T

    def ucb(self, x: np.ndarray, kappa: float) -> tuple[float, np.ndarray]:
        """mu + kappa sigma at one point, and its gradient."""
        diff = x[None, :] - self.X                              # (n, d)
        r = np.sqrt(np.einsum("ij,ij->i", diff, diff)) / self.length_scale
        decay = np.exp(-SQRT5 * r)
        k = (1.0 + SQRT5 * r + 5.0 / 3.0 * r * r) * decay      # k(x, X_i), unit variance
        dk = -(5.0 / (3.0 * self.length_scale ** 2)) * ((1.0 + SQRT5 * r) * decay)[:, None] * diff
        v = self._solve(k)                                      # K^-1 k
        mu = self.weights @ k
        var = max(1.0 - k @ v, 1e-18)
        sigma = np.sqrt(var)
        grad_mu = self.weights @ dk
        grad_sigma = -(v @ dk) / sigma
        value = self.y_std * (mu + kappa * sigma) + self.y_mean
        return value, self.y_std * (grad_mu + kappa * grad_sigma)

    def ucb_many(self, points: np.ndarray, kappa: float) -> np.ndarray:
        """mu + kappa sigma at many points (no gradient), through scikit-learn."""
        mu, sigma = self.gp.predict(points, return_std=True)
        return mu + kappa * sigma

    def _solve(self, k: np.ndarray) -> np.ndarray:
        return cho_solve((self.L, True), k)


def suggest(X: np.ndarray, y: np.ndarray, settings: BOSettings, rng: np.random.Generator) -> np.ndarray:
    """The next sample: the UCB maximiser found from random candidates and restarts."""
    from scipy.optimize import minimize

    posterior = Posterior(X, y, settings)
    d = X.shape[1]
    candidates = rng.random((settings.candidates, d))
    scores = posterior.ucb_many(candidates, settings.kappa)
    starts = candidates[np.argsort(scores)[::-1][:settings.restarts]]
    best_x, best_value = starts[0], -np.inf
    for start in starts:
        result = minimize(lambda x: _negated(posterior.ucb(x, settings.kappa)), start,
                          jac=True, method="L-BFGS-B", bounds=[(0.0, 1.0)] * d)
        if -result.fun > best_value:
            best_x, best_value = result.x, -result.fun
    return np.clip(best_x, 0.0, 1.0)


def _negated(value_and_grad):
    value, grad = value_and_grad
    return -value, -grad


@dataclass
class Samples:
    """Every evaluated sample of one BO run, in evaluation order."""
    X: list = field(default_factory=list)
    q: list = field(default_factory=list)

    def add(self, x: np.ndarray, q: float) -> None:
        self.X.append(np.asarray(x, dtype=float))
        self.q.append(float(q))

    def best(self) -> tuple[np.ndarray, float]:
        """The best evaluated sample (the first of equals) and its q."""
        i = int(np.argmax(self.q))
        return self.X[i], self.q[i]


class Learning:
    """One BO run as an ask/tell object: `ask()` gives the next sample to evaluate, `tell(q)`
    its quality, until `done`. A learner node holds many at once, one per body in flight.

    L_0 (`initial`) is evaluated first. Without it (generation 0) the first n_0 samples
    are uniformly random. With use_bo False (the No-BO baseline) every sample after L_0
    is uniformly random.
    """

    def __init__(self, d: int, initial: list[np.ndarray], settings: BOSettings, rng: np.random.Generator,
                 use_bo: bool = True):
        if len(initial) > settings.n_final:
            raise ValueError(f"{len(initial)} initial samples exceed n_final={settings.n_final}")
        self.initial = [check_parameters(x, d) for x in initial]
        self.d, self.settings, self.rng, self.use_bo = d, settings, rng, use_bo
        self.samples = Samples()
        self.asked: np.ndarray | None = None        # the sample asked for and not yet told

    @property
    def done(self) -> bool:
        """True once all n_final samples are evaluated."""
        return len(self.samples.q) >= self.settings.n_final

    @property
    def next_is_suggestion(self) -> bool:
        """True if the next `ask()` is a GP suggestion (seconds of work); the others cost nothing."""
        told = len(self.samples.q)
        return self.use_bo and (len(self.initial) or self.settings.n_0) <= told < self.settings.n_final

    def ask(self) -> np.ndarray:
        """The next sample to evaluate: from L_0, a GP suggestion, or uniformly random."""
        if self.done:
            raise RuntimeError(f"ask() after the budget is spent: all {self.settings.n_final} samples are told")
        if self.asked is not None:
            raise RuntimeError("ask() twice without tell(): tell the q of the sample asked for first")
        told = len(self.samples.q)
        if told < len(self.initial):
            x = self.initial[told]
        elif self.next_is_suggestion:
            x = suggest(np.array(self.samples.X), np.array(self.samples.q), self.settings, self.rng)
        else:
            x = self.rng.random(self.d)
        self.asked = x
        return x

    def tell(self, q: float) -> None:
        """The q of the sample last asked for."""
        if self.done:
            raise RuntimeError(f"tell() after the budget is spent: all {self.settings.n_final} samples are told")
        if self.asked is None:
            raise RuntimeError("tell() without ask(): there is no sample waiting for its q")
        self.samples.add(self.asked, q)
        self.asked = None


def learn(evaluate: Callable[[np.ndarray], float], learning: Learning) -> Samples:
    """The samples of `learning` run to its end, with `evaluate(x) -> q` run here for every sample."""
    while not learning.done:
        learning.tell(evaluate(learning.ask()))
    return learning.samples
