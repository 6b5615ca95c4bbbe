"""Offline analysis of finished runs: the tables, figures and tests of SPEC.md, Experiments 1-2.

Pure: it takes RunSummary objects (vsr_evolution.analysis.report builds them from bags) and only writes
files, so it can be tested on synthetic runs. Everything is sorted (tasks, strategies, runs) and
every strategy keeps one colour, so the same runs give the same files.
"""
import re
from dataclasses import dataclass, field
from itertools import combinations
from pathlib import Path

import numpy as np
from matplotlib.ticker import MaxNLocator
from scipy.stats import false_discovery_control, mannwhitneyu, wilcoxon

from vsr_evolution.analysis.style import paper_name, plt, save, strategy_colours
from vsr_evolution.core.records import write_csv
from vsr_sim.body import active_rate, compactness, validate

ALPHA = 0.05
MIN_RUNS = 2          # per strategy, for a test; see _test_rows
TOO_FEW = "too few runs"


@dataclass
class RunSummary:
    """What the analysis needs of one run."""
    name: str
    task: str
    strategy: str
    seed: int
    q_star: float
    best_body: np.ndarray
    generations: list = field(default_factory=list)   # vsr_evolution.core.run.GenerationStats


def analyze(runs: list[RunSummary], out: Path) -> list[Path]:
    """Write every table, figure and test for `runs` into `out`; return the paths written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runs = sorted(runs, key=lambda r: (r.task, r.strategy, r.seed, r.name))
    by_task = {t: _by_strategy([r for r in runs if r.task == t])
               for t in sorted({r.task for r in runs})}
    colours = strategy_colours({r.strategy for r in runs})
    tests = _test_rows(by_task)
    run_rows = _run_rows(runs)
    paths = [write_csv(out / "runs.csv", RUN_FIELDS, run_rows),
             _write_generations(runs, out / "generations.csv"),
             write_csv(out / "tests.csv", TEST_FIELDS, tests)]
    for task, by_strategy in by_task.items():
        stem = re.sub(r"[^A-Za-z0-9_-]", "_", task)
        paths += [
            _curves_figure(by_strategy, colours, ("best_q", "median_q"), "generation", task,
                           out / f"fitness_{stem}.png"),
            _curves_figure(by_strategy, colours, ("best_q", "median_q"), "episodes", task,
                           out / f"fitness_episodes_{stem}.png"),
            _curves_figure(by_strategy, colours, ("diversity",), "generation", task, out / f"diversity_{stem}.png"),
            _qstar_figure(by_strategy, colours, task, [t for t in tests if t["task"] == task],
                          out / f"qstar_{stem}.png"),
            _descriptor_figure([row for row in run_rows if row["task"] == task], colours, task,
                               out / f"descriptors_{stem}.png"),
        ]
    summary = out / "summary.md"
    summary.write_text(_summary(by_task, tests))
    return paths + [summary]


# --- tables -------------------------------------------------------------------------

RUN_FIELDS = ("name", "task", "strategy", "seed", "q_star", "active_rate", "compactness",
              "generations", "episodes", "unstable")
# not records.GENERATION_FIELDS: the rows of every run, without episodes
RUN_GENERATION_FIELDS = ("name", "task", "strategy", "seed", "generation", "best_q", "median_q",
                         "diversity", "unstable")
TEST_FIELDS = ("task", "strategy_a", "strategy_b", "n_a", "n_b", "U", "p", "p_adjusted",
               "significant", "note")


def _run_rows(runs) -> list[dict]:
    """The rows of runs.csv; the descriptor figures read their points from them too."""
    rows = []
    for r in runs:
        body = validate(r.best_body)   # a clear error rather than a division by zero
        rows.append(dict(name=r.name, task=r.task, strategy=r.strategy, seed=r.seed,
                         q_star=float(r.q_star), active_rate=active_rate(body),
                         compactness=compactness(body), generations=len(r.generations),
                         episodes=max((g.episodes for g in r.generations), default=0),
                         unstable=None if any(g.unstable is None for g in r.generations)
                         else sum(g.unstable for g in r.generations)))
    return rows


def _write_generations(runs, path):
    rows = [dict(name=r.name, task=r.task, strategy=r.strategy, seed=r.seed,
                 generation=g.generation, best_q=float(g.best_q), median_q=float(g.median_q),
                 diversity=float(g.diversity), unstable=g.unstable)
            for r in runs for g in sorted(r.generations, key=lambda g: g.generation)]
    return write_csv(path, RUN_GENERATION_FIELDS, rows)


# --- statistics ---------------------------------------------------------------------

def _by_strategy(runs) -> dict[str, list[RunSummary]]:
    return {s: [r for r in runs if r.strategy == s] for s in sorted({r.strategy for r in runs})}


def _test_rows(by_task) -> list[dict]:
    """Two-sided Mann-Whitney U of q* for every pair of strategies of a task, BH per task."""
    rows = []
    for task, by_strategy in by_task.items():
        groups = {s: np.array([r.q_star for r in rs], dtype=float) for s, rs in by_strategy.items()}
        rows += [dict(task=task, strategy_a=row.pop("a"), strategy_b=row.pop("b")) | row for row in pairwise(groups)]
    return rows


def pairwise(groups: dict) -> list[dict]:
    """Two-sided Mann-Whitney U of every pair of `groups` (name: values), Benjamini-Hochberg
    over the pairs tested: rows of a, b, n_a, n_b, U, p, p_adjusted, significant, note.

    A pair is tested only if both groups have at least MIN_RUNS values: scipy would test
    1 against n, but its p can then never fall below 2 / (n + 1), so the row would only
    look like evidence. Such pairs get note "too few runs", no U or p, and stay out of
    the BH family. Ties, even all values identical, are left to scipy (p = 1).
    """
    rows = []
    for a, b in combinations(groups, 2):
        row = dict(a=a, b=b, n_a=len(groups[a]), n_b=len(groups[b]), U=None, p=None, p_adjusted=None,
                   significant=None, note="")
        if min(row["n_a"], row["n_b"]) < MIN_RUNS:
            row["note"] = TOO_FEW
        else:
            result = mannwhitneyu(groups[a], groups[b], alternative="two-sided")
            row.update(U=float(result.statistic), p=float(result.pvalue))
        rows.append(row)
    return adjusted(rows)


def adjusted(rows: list[dict]) -> list[dict]:
    """The rows with p_adjusted (Benjamini-Hochberg over the rows tested) and significant."""
    tested = [row for row in rows if row["p"] is not None]
    if tested:
        for row, p_adjusted in zip(tested, false_discovery_control([row["p"] for row in tested], method="bh")):
            row.update(p_adjusted=float(p_adjusted), significant=bool(p_adjusted < ALPHA))
    return rows


def signed_rank_pairs(groups: dict) -> list[dict]:
    """Two-sided Wilcoxon signed-rank test of every pair of `groups` (name: {unit: value}),
    paired over the units both have, Benjamini-Hochberg over the pairs tested: rows of a,
    b, pairs, W, p, median_difference (b - a), p_adjusted, significant, note. A pair of
    fewer than MIN_RUNS units, or whose every difference is 0, is not tested."""
    rows = []
    for a, b in combinations(groups, 2):
        units = sorted(groups[a].keys() & groups[b].keys())
        difference = np.array([groups[b][u] - groups[a][u] for u in units])
        row = dict(a=a, b=b, pairs=len(units), W=None, p=None,
                   median_difference=float(np.median(difference)) if units else None, p_adjusted=None,
                   significant=None, note="")
        if len(units) < MIN_RUNS:
            row["note"] = TOO_FEW
        elif not difference.any():
            row["note"] = "every pair is equal: nothing to test"
        else:
            result = wilcoxon(difference, alternative="two-sided")
            row.update(W=float(result.statistic), p=float(result.pvalue))
        rows.append(row)
    return adjusted(rows)


def _summary(by_task, tests) -> str:
    """Per task: q* per strategy (runs, median, IQR) and the pairs that differ."""
    lines = ["# Run analysis", ""]
    if not by_task:
        return "\n".join(lines + ["No runs.", ""])
    lines += [f"q*: best quality of a run. Pairwise two-sided Mann-Whitney U, Benjamini-Hochberg "
              f"per task, alpha = {ALPHA}; strategies with fewer than {MIN_RUNS} runs are not "
              f"tested.", ""]
    for task, by_strategy in by_task.items():
        medians = {s: float(np.median([r.q_star for r in rs])) for s, rs in by_strategy.items()}
        lines += [f"## {task}", "", "| strategy | runs | median q* | IQR (Q1 - Q3) |",
                  "| --- | --- | --- | --- |"]
        for s, rs in by_strategy.items():
            q1, q3 = np.percentile([r.q_star for r in rs], [25, 75])
            lines.append(f"| {paper_name(s)} | {len(rs)} | {medians[s]:.2f} | {q3 - q1:.2f} "
                         f"({q1:.2f} - {q3:.2f}) |")
        rows = [t for t in tests if t["task"] == task]
        significant = [t for t in rows if t["significant"]]
        lines.append("")
        if not rows:
            lines.append("Only one strategy: nothing to compare.")
        elif not any(t["p"] is not None for t in rows):
            lines.append("No pair has enough runs to test.")
        elif not significant:
            lines.append("No significant differences.")
        else:
            lines.append("Significant differences (higher median first):")
            for t in significant:
                hi, lo = sorted((t["strategy_a"], t["strategy_b"]), key=lambda s: -medians[s])
                lines.append(f"- {paper_name(hi)} > {paper_name(lo)} (U = {t['U']:g}, p = {t['p']:.3g}, "
                             f"adjusted p = {t['p_adjusted']:.3g})")
        untested = sum(t["note"] == TOO_FEW for t in rows)
        if untested:
            lines.append(f"\n{untested} pair(s) not tested: {TOO_FEW}.")
        lines.append("")
    return "\n".join(lines)


# --- figures ------------------------------------------------------------------------

def median_iqr(rs, attribute):
    """Per generation number: the median over the runs that reached it of `attribute`, of
    their episodes by then, and the quartiles of `attribute` (runs may differ in length:
    padded with NaN, which numpy's nan-functions leave out)."""
    gens = sorted({g.generation for r in rs for g in r.generations})
    column = {n: i for i, n in enumerate(gens)}
    values, episodes = np.full((2, len(rs), len(gens)), np.nan)
    for row, r in enumerate(rs):
        for g in r.generations:
            values[row, column[g.generation]] = getattr(g, attribute)
            episodes[row, column[g.generation]] = g.episodes
    q1, median, q3 = np.nanpercentile(values, [25, 50, 75], axis=0)
    return np.array(gens), np.nanmedian(episodes, axis=0), median, q1, q3


LABELS = {"best_q": "best q", "median_q": "median q", "diversity": "diversity (mean pairwise dissimilarity)"}


def _curves_figure(by_strategy, colours, attributes, x, task, path):
    """One panel per attribute: the median over runs per strategy against generation or
    episodes, with the interquartile band."""
    fig, axes = plt.subplots(1, len(attributes), figsize=(6.5 * len(attributes), 4.5), squeeze=False)
    for ax, attribute in zip(axes[0], attributes):
        for s, rs in by_strategy.items():
            gens, episodes, median, q1, q3 = median_iqr(rs, attribute)
            at = gens if x == "generation" else episodes
            ax.plot(at, median, color=colours[s], label=f"{paper_name(s)} (n={len(rs)})")
            ax.fill_between(at, q1, q3, color=colours[s], alpha=0.2, linewidth=0)
        ax.set(title=f"{task}: {LABELS[attribute]} per {x.rstrip('s')}", xlabel=x, ylabel=LABELS[attribute])
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.legend(fontsize="small")
    return save(fig, path)


def _qstar_figure(by_strategy, colours, task, tests, path):
    """Boxplots of q* with each run drawn on top (small n makes boxes alone misleading),
    and a bracket over each pair that differs significantly (tests.csv)."""
    fig, ax = plt.subplots(figsize=(max(4.0, 1.1 * len(by_strategy) + 2), 4.5))
    names = list(by_strategy)
    data = [[r.q_star for r in by_strategy[s]] for s in names]
    boxes = ax.boxplot(data, patch_artist=True, showfliers=False, medianprops={"color": "black"})
    ax.set_xticks(range(1, len(names) + 1), [paper_name(s) for s in names], rotation=30, ha="right")
    for i, (s, values) in enumerate(zip(names, data), start=1):
        boxes["boxes"][i - 1].set(facecolor=colours[s], alpha=0.5)
        ax.scatter(np.full(len(values), i), values, color=colours[s], edgecolor="black",
                   zorder=3, s=18)
    significant = [t for t in tests if t["significant"]]
    if significant:
        top = max(max(values) for values in data)
        step = (top - min(min(values) for values in data) or 1.0) * 0.08
        for level, t in enumerate(significant, start=1):
            a, b = sorted((names.index(t["strategy_a"]) + 1, names.index(t["strategy_b"]) + 1))
            y = top + level * step
            ax.plot([a, a, b, b], [y - step / 3, y, y, y - step / 3], color="black", linewidth=0.8)
            ax.text((a + b) / 2, y, "*", ha="center", va="bottom")
    ax.set(title=f"{task}: q* per run" + (" (* significant pairs)" if significant else ""), ylabel="q*")
    return save(fig, path)


def _descriptor_figure(rows, colours, task, path):
    """The best body of every run (its row of runs.csv) in descriptor space."""
    fig, ax = plt.subplots(figsize=(6, 5))
    for s in sorted({row["strategy"] for row in rows}):
        mine = [row for row in rows if row["strategy"] == s]
        ax.scatter([row["active_rate"] for row in mine], [row["compactness"] for row in mine],
                   color=colours[s], label=paper_name(s), edgecolor="black", s=30)
    ax.set(title=f"{task}: best bodies", xlabel="rate of active voxels", ylabel="compactness",
           xlim=(-0.05, 1.05), ylim=(0, 1.05))
    ax.legend(fontsize="small")
    return save(fig, path)
