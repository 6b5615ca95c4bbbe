"""Offline analysis of a campaign's later stages (SPEC.md, Experiments 3-4): the
potential and transfer of the evolved bodies, and the effectiveness of BO as learning.

Pure like vsr_evolution.analysis (whose colours, names and figure style it shares): it
takes plain records, which vsr-analyze reads from the runs' bags, and writes tables,
figures and the markdown of summary.md's sections.
"""
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from matplotlib.ticker import MaxNLocator

from vsr_evolution.analysis import _colours, _name, _save, plt
from vsr_evolution.records import write_csv
from vsr_sim.tasks import TASKS


@dataclass(frozen=True)
class Relearned:
    """A potential run: the best body of the evolution run (source, strategy, seed),
    its brain learned again on `target`."""
    source: str
    target: str
    strategy: str
    seed: int
    q_star: float             # re-learned
    evolved_q_star: float     # the evolution run's own q* (on source)


@dataclass(frozen=True)
class Learning:
    """One body's learning in the bo-effectiveness stage: its q per sample, in order."""
    task: str
    method: str               # METHODS
    seed: int
    robot: int
    q: np.ndarray


METHODS = ("No-BO", "IL", "SL")
POTENTIAL_FIELDS = ("source", "target", "strategy", "seed", "q_star", "evolved_q_star")
CURVE_FIELDS = ("task", "method", "iteration", "median", "q1", "q3", "bodies")


def _order(tasks) -> list[str]:
    return sorted(set(tasks), key=lambda t: (TASKS.index(t) if t in TASKS else len(TASKS), t))


def potential(runs: list[Relearned], out: Path) -> tuple[list[Path], str]:
    """potential.csv, potential.png (a panel per target task: a box per source task and
    strategy) and the summary's section: median q* per strategy and target, by source."""
    runs = sorted(runs, key=lambda r: (r.source, r.target, r.strategy, r.seed))
    paths = [write_csv(out / "potential.csv", POTENTIAL_FIELDS, [vars(r) for r in runs])]
    if not runs:
        return paths, ""
    sources, targets = _order(r.source for r in runs), _order(r.target for r in runs)
    strategies = sorted({r.strategy for r in runs})
    colours = _colours(strategies)
    fig, axes = plt.subplots(len(targets), 1, figsize=(max(6.0, 0.35 * len(sources) * len(strategies) + 2),
                                                        3.2 * len(targets)), squeeze=False)
    width = 0.8 / len(strategies)
    for ax, target in zip(axes[:, 0], targets):
        for j, strategy in enumerate(strategies):
            at = [i + (j - (len(strategies) - 1) / 2) * width for i in range(len(sources))]
            data = [[r.q_star for r in runs if (r.source, r.target, r.strategy) == (s, target, strategy)]
                    for s in sources]
            kept = [(x, d) for x, d in zip(at, data) if d]
            if not kept:
                continue
            boxes = ax.boxplot([d for _, d in kept], positions=[x for x, _ in kept], widths=width * 0.9,
                               patch_artist=True, showfliers=False, medianprops={"color": "black"})
            for box in boxes["boxes"]:
                box.set(facecolor=colours[strategy], alpha=0.6)
            ax.plot([], [], color=colours[strategy], linewidth=6, alpha=0.6, label=_name(strategy))
        ax.set_xticks(range(len(sources)), [f"from {s}" for s in sources])
        ax.set(title=f"re-learned on {target}", ylabel="q*")
        ax.legend(fontsize="small", ncol=3)
    paths.append(_save(fig, out / "potential.png"))
    lines = ["## Potential and transfer", "",
             "The best body of each evolution run, its brain re-learned by IL from a random start. Median "
             "q* re-learned (runs), and in brackets the median q* of the same runs' co-evolution.", ""]
    for source in sources:
        lines += [f"Bodies evolved on {source}:", "", "| strategy | " + " | ".join(f"on {t}" for t in targets) + " |",
                  "| --- |" + " --- |" * len(targets)]
        for strategy in strategies:
            cells = []
            for target in targets:
                mine = [r for r in runs if (r.source, r.target, r.strategy) == (source, target, strategy)]
                cells.append(f"{np.median([r.q_star for r in mine]):.2f} ({len(mine)})"
                             + (f" [{np.median([r.evolved_q_star for r in mine]):.2f}]" if target == source else "")
                             if mine else "")
            lines.append(f"| {_name(strategy)} | " + " | ".join(cells) + " |")
        lines.append("")
    return paths, "\n".join(lines)


def best_so_far(learning: list[Learning]) -> np.ndarray:
    """(bodies, iterations): each body's best q after each of its samples; shorter ones are
    padded with NaN."""
    length = max(len(b.q) for b in learning)
    table = np.full((len(learning), length), np.nan)
    for row, b in enumerate(learning):
        table[row, :len(b.q)] = np.maximum.accumulate(b.q)
    return table


def bo_effectiveness(learning: list[Learning], budget: int, out: Path) -> tuple[list[Path], str]:
    """bo_effectiveness.csv (median and quartiles of the best q so far per iteration),
    bo_effectiveness_<task>.png, and the summary's section. `budget` is the evolution
    stage's evals, marked in the figure: the samples SL takes its L_0 from."""
    rows, paths = [], []
    tasks = _order(b.task for b in learning)
    colours = dict(zip(METHODS, ("grey", "black", "tab:red")))
    for task in tasks:
        fig, ax = plt.subplots(figsize=(6.5, 4.5))
        for method in METHODS:
            mine = [b for b in learning if (b.task, b.method) == (task, method)]
            if not mine:
                continue
            q1, median, q3 = np.nanpercentile(best_so_far(mine), [25, 50, 75], axis=0)
            at = np.arange(1, len(median) + 1)
            rows += [dict(task=task, method=method, iteration=int(i), median=float(m), q1=float(lo), q3=float(hi),
                          bodies=len(mine)) for i, m, lo, hi in zip(at, median, q1, q3)]
            ax.plot(at, median, color=colours[method], label=f"{method} (n={len(mine)})")
            ax.fill_between(at, q1, q3, color=colours[method], alpha=0.2, linewidth=0)
        ax.axvline(budget, color="red", linestyle=":", linewidth=1, label=f"{budget}: the evolution's budget")
        ax.set(title=f"{task}: best q so far on fixed bodies (median, IQR over bodies x seeds)",
               xlabel="learning iteration (samples)", ylabel="best q so far")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.legend(fontsize="small")
        paths.append(_save(fig, out / f"bo_effectiveness_{task}.png"))
    paths.insert(0, write_csv(out / "bo_effectiveness.csv", CURVE_FIELDS, rows))
    if not learning:
        return paths, ""
    lines = ["## BO effectiveness", "",
             f"Fixed bodies, learned by No-BO (random samples), IL (BO from one random sample) and SL (BO from the "
             f"best n0 of the first {budget} samples of IL on the same body). Median best q so far over the bodies "
             f"and seeds (n), after {budget} samples and at the end.", ""]
    for task in tasks:
        lines += [f"{task}:", "", f"| method | n | after {budget} | at the end (iteration) |",
                  "| --- | --- | --- | --- |"]
        for method in METHODS:
            mine = [row for row in rows if (row["task"], row["method"]) == (task, method)]
            if mine:
                early = next((f"{row['median']:.2f}" for row in mine if row["iteration"] == budget), "")
                lines.append(f"| {method} | {mine[-1]['bodies']} | {early} | {mine[-1]['median']:.2f} "
                             f"({mine[-1]['iteration']}) |")
        lines.append("")
    return paths, "\n".join(lines)
