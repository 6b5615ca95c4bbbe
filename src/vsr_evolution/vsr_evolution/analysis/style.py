"""The figures' style, shared by every analysis so that a strategy looks the same in all of them:
pyplot on the Agg backend (files only, no display), each strategy's colour and paper name, and
how a figure is saved.
"""
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)

from vsr_learner.strategies import PAPER_NAMES, STRATEGIES  # noqa: E402


def strategy_colours(strategies) -> dict[str, tuple]:
    """The project's strategies keep their tab10 colour in every figure and every analysis;
    unknown names take the remaining colours in sorted order."""
    palette = plt.get_cmap("tab10").colors + plt.get_cmap("Dark2").colors
    names = list(STRATEGIES) + sorted(set(strategies) - set(STRATEGIES))
    return {s: palette[i % len(palette)] for i, s in enumerate(names)}


def paper_name(strategy: str) -> str:
    """The strategy's name in the paper; an unknown strategy keeps its own."""
    return PAPER_NAMES.get(strategy, strategy)


def save(fig, path: Path) -> Path:
    """Write `fig` to `path` at the analyses' resolution and close it; return `path`."""
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
