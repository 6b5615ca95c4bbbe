"""Offline analysis of a campaign's later stages (SPEC.md, Experiments 3-4): the
potential and transfer of the evolved bodies, and the effectiveness of BO as learning.

Pure like vsr_evolution.analysis.evolution (whose figure style, vsr_evolution.analysis.style, it
shares): it takes plain records, which vsr_evolution.analysis.report reads from the runs' bags,
and writes tables, figures and the markdown of summary.md's sections.
"""
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.ticker import MaxNLocator
from scipy.stats import kruskal

from vsr_evolution.analysis.evolution import ALPHA, MIN_RUNS, TOO_FEW, pairwise, signed_rank_pairs
from vsr_evolution.analysis.style import paper_name, plt, save, strategy_colours
from vsr_evolution.core.records import write_csv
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
KRUSKAL_FIELDS = ("source", "target", "strategies", "runs", "H", "p", "note")
PAIR_FIELDS = ("task", "iteration", "method_a", "method_b", "n_a", "n_b", "U", "p", "p_adjusted", "significant",
               "note")
PAIRED_FIELDS = ("task", "iteration", "method_a", "method_b", "pairs", "W", "p", "median_difference", "p_adjusted",
                 "significant", "note")
RELEARNED_FIELDS = ("source", "runs", "W", "p", "median_difference", "note")


def _order(tasks) -> list[str]:
    return sorted(set(tasks), key=lambda t: (TASKS.index(t) if t in TASKS else len(TASKS), t))


def potential(runs: list[Relearned], out: Path) -> tuple[list[Path], str]:
    """potential.csv, potential.png (a panel per target task: a box per source task and
    strategy) and the summary's section: median q* per strategy and target, by source
    (of at least one run)."""
    runs = sorted(runs, key=lambda r: (r.source, r.target, r.strategy, r.seed))
    paths = [write_csv(out / "potential.csv", POTENTIAL_FIELDS, [vars(r) for r in runs])]
    sources, targets = _order(r.source for r in runs), _order(r.target for r in runs)
    strategies = sorted({r.strategy for r in runs})
    colours = strategy_colours(strategies)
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
            ax.plot([], [], color=colours[strategy], linewidth=6, alpha=0.6, label=paper_name(strategy))
        ax.set_xticks(range(len(sources)), [f"from {s}" for s in sources])
        ax.set(title=f"re-learned on {target}", ylabel="q*")
        ax.legend(fontsize="small", ncol=3)
    paths.append(save(fig, out / "potential.png"))
    tests = [_kruskal([r for r in runs if (r.source, r.target) == (source, target)], source, target)
             for source in sources for target in targets]
    tests = [row for row in tests if row]
    paths.append(write_csv(out / "potential_tests.csv", KRUSKAL_FIELDS, tests))
    relearned = [_relearned_row([r for r in runs if r.source == r.target == source], source) for source in sources]
    paths.append(write_csv(out / "potential_paired.csv", RELEARNED_FIELDS, relearned))
    lines = ["## Potential and transfer", "",
             "The best body of each evolution run, its brain re-learned by IL from a random start. Median "
             "q* re-learned (runs), and in brackets the median q* of the same runs' co-evolution. Below each "
             f"table: a Kruskal-Wallis test of the re-learned q* across the strategies with at least {MIN_RUNS} "
             "runs, per task (potential_tests.csv).", ""]
    for source in sources:
        lines += [f"Bodies evolved on {source}:", "", "| strategy | " + " | ".join(f"on {t}" for t in targets) + " |",
                  "| --- |" + " --- |" * len(targets)]
        for strategy in strategies:
            cells = [_cell([r for r in runs if (r.source, r.target, r.strategy) == (source, target, strategy)],
                           target == source) for target in targets]
            lines.append(f"| {paper_name(strategy)} | " + " | ".join(cells) + " |")
        lines += [""] + [f"- on {row['target']}: " + _said(row) for row in tests if row["source"] == source]
        own = [r for r in runs if r.source == r.target == source]
        if own:
            row = next(row for row in relearned if row["source"] == source)
            said = row["note"] if row["p"] is None else \
                (f"Wilcoxon signed-rank W = {row['W']:g}, p = {row['p']:.3g}, median difference "
                 f"{row['median_difference']:.2f}")
            lines.append(f"- on {source}, its own task: re-learned below its co-evolution's q* in "
                         f"{sum(r.q_star < r.evolved_q_star for r in own)} of {len(own)} runs ({said}; "
                         f"potential_paired.csv)")
        lines.append("")
    return paths, "\n".join(lines)


def _kruskal(runs: list[Relearned], source: str, target: str) -> dict | None:
    """The Kruskal-Wallis row of the re-learned q* of one source and target across the
    strategies with at least MIN_RUNS runs (None if there are no runs)."""
    if not runs:
        return None
    groups = [[r.q_star for r in runs if r.strategy == strategy] for strategy in sorted({r.strategy for r in runs})]
    groups = [group for group in groups if len(group) >= MIN_RUNS]
    row = dict(source=source, target=target, strategies=len(groups), runs=sum(map(len, groups)), H=None, p=None,
               note="")
    if len(groups) < 2:
        row["note"] = f"fewer than 2 strategies with {MIN_RUNS} runs: not tested"
    elif len({q for group in groups for q in group}) == 1:
        row["note"] = "every q* is the same: nothing to test"
    else:
        result = kruskal(*groups)
        row.update(H=float(result.statistic), p=float(result.pvalue))
    return row


def _relearned_row(own: list[Relearned], source: str) -> dict:
    """The re-learned q* of bodies on their own task against their co-evolution's q*:
    a two-sided Wilcoxon signed-rank test, paired by body (potential_paired.csv)."""
    row = signed_rank_pairs({"evolved": {i: r.evolved_q_star for i, r in enumerate(own)},
                             "relearned": {i: r.q_star for i, r in enumerate(own)}})[0]
    return dict(source=source, runs=row["pairs"], W=row["W"], p=row["p"], median_difference=row["median_difference"],
                note=row["note"])


def _said(row: dict) -> str:
    """A Kruskal-Wallis row in words."""
    if row["p"] is None:
        return row["note"]
    return f"H = {row['H']:.3g}, p = {row['p']:.3g} ({row['strategies']} strategies, {row['runs']} runs)"


def _cell(runs: list[Relearned], own_task: bool) -> str:
    """'median q* (runs)', and on the bodies' own task ' [their co-evolution's median q*]'."""
    if not runs:
        return ""
    evolved = f" [{np.median([r.evolved_q_star for r in runs]):.2f}]" if own_task else ""
    return f"{np.median([r.q_star for r in runs]):.2f} ({len(runs)}){evolved}"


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
    bo_effectiveness_<task>.png, and the summary's section (of at least one body).
    `budget` is the evolution stage's evals, marked in the figure: the samples SL takes
    its L_0 from."""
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
        paths.append(save(fig, out / f"bo_effectiveness_{task}.png"))
    paths.insert(0, write_csv(out / "bo_effectiveness.csv", CURVE_FIELDS, rows))
    tests = [row for task in tasks for row in _pairs([b for b in learning if b.task == task], task, budget)]
    paths.insert(1, write_csv(out / "bo_effectiveness_tests.csv", PAIR_FIELDS, tests))
    paired = [row for task in tasks for row in _signed_ranks([b for b in learning if b.task == task], task, budget)]
    paths.insert(2, write_csv(out / "bo_effectiveness_paired.csv", PAIRED_FIELDS, paired))
    lines = ["## BO effectiveness", "",
             f"Fixed bodies, learned by No-BO (random samples), IL (BO from one random sample) and SL (BO from the "
             f"best n0 of the first {budget} samples of IL on the same body). Median best q so far over the bodies "
             f"and seeds (n), after {budget} samples and at the end; below each table, the pairs of methods that "
             f"differ there (two-sided Mann-Whitney U of the best q so far, Benjamini-Hochberg per task and "
             f"iteration, alpha = {ALPHA}; bo_effectiveness_tests.csv).", ""]
    for task in tasks:
        lines += [f"{task}:", "", f"| method | n | after {budget} | at the end (iteration) |",
                  "| --- | --- | --- | --- |"]
        for method in METHODS:
            mine = [row for row in rows if (row["task"], row["method"]) == (task, method)]
            if mine:
                early = next((f"{row['median']:.2f}" for row in mine if row["iteration"] == budget), "")
                lines.append(f"| {method} | {mine[-1]['bodies']} | {early} | {mine[-1]['median']:.2f} "
                             f"({mine[-1]['iteration']}) |")
        median = {(row["method"], row["iteration"]): row["median"] for row in rows if row["task"] == task}
        mine = [t for t in tests if t["task"] == task]
        lines.append("")
        for t in mine:
            if t["significant"]:
                hi, lo = sorted((t["method_a"], t["method_b"]), key=lambda m: -median[m, t["iteration"]])
                lines.append(f"- after {t['iteration']}: {hi} > {lo} (U = {t['U']:g}, p = {t['p']:.3g}, "
                             f"adjusted p = {t['p_adjusted']:.3g})")
        if not mine:
            lines.append("- one method only: nothing to compare")
        elif not any(t["p"] is not None for t in mine):
            lines.append(f"- not tested: {TOO_FEW}")
        elif not any(t["significant"] for t in mine):
            lines.append("- no pair differs significantly")
        lines += ["", "Paired by body and seed (two-sided Wilcoxon signed-rank, Benjamini-Hochberg per iteration; "
                      "bo_effectiveness_paired.csv):", ""]
        for t in (t for t in paired if t["task"] == task):
            said = t["note"] if t["p"] is None else \
                (f"median difference {t['median_difference']:.2f} over {t['pairs']} pairs, W = {t['W']:g}, "
                 f"p = {t['p']:.3g}, adjusted p = {t['p_adjusted']:.3g}"
                 + (", significant" if t["significant"] else ""))
            lines.append(f"- after {t['iteration']}, {t['method_b']} - {t['method_a']}: {said}")
        lines.append("")
    return paths, "\n".join(lines)


def _signed_ranks(learning: list[Learning], task: str, budget: int) -> list[dict]:
    """The methods' paired tests of a task's best q so far, after `budget` samples and at
    the end: each body and seed learned by every method is one pair."""
    curves = {method: (mine, best_so_far(mine)) for method in METHODS
              if (mine := [b for b in learning if b.method == method])}
    end = max(curve.shape[1] for _, curve in curves.values())
    rows = []
    for iteration in sorted({min(budget, end), end}):
        at = {m: {(b.seed, b.robot): float(value) for b, value in zip(mine, curve[:, iteration - 1])
                  if not np.isnan(value)}
              for m, (mine, curve) in curves.items() if iteration <= curve.shape[1]}
        rows += [dict(task=task, iteration=iteration, method_a=row.pop("a"), method_b=row.pop("b")) | row
                 for row in signed_rank_pairs(at)]
    return rows


def _pairs(learning: list[Learning], task: str, budget: int) -> list[dict]:
    """The methods' pairwise tests of a task's best q so far, after `budget` samples and at
    the end (vsr_evolution.analysis.evolution.pairwise, BH per task and iteration)."""
    curves = {method: best_so_far(mine) for method in METHODS
              if (mine := [b for b in learning if b.method == method])}
    end = max(curve.shape[1] for curve in curves.values())
    rows = []
    for iteration in sorted({min(budget, end), end}):
        at = {m: curve[:, iteration - 1] for m, curve in curves.items() if iteration <= curve.shape[1]}
        rows += [dict(task=task, iteration=iteration, method_a=row.pop("a"), method_b=row.pop("b")) | row
                 for row in pairwise({m: values[~np.isnan(values)] for m, values in at.items()})]
    return rows
