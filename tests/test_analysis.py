"""vsr_evolution.analysis.evolution.analyze on synthetic runs: 2 tasks x 3 strategies x 4 seeds,
best-many clearly best."""
import csv
import warnings
from itertools import combinations

import matplotlib.image
import numpy as np
import pytest
from scipy.stats import kruskal, mannwhitneyu, wilcoxon

from vsr_evolution.analysis.evolution import RunSummary, analyze, median_iqr
from vsr_evolution.analysis.stages import METHODS, Learning, Relearned, best_so_far, bo_effectiveness, potential
from vsr_evolution.core.run import GenerationStats
from vsr_learner.strategies import PAPER_NAMES, STRATEGIES as ALL_STRATEGIES
from vsr_sim.body import active_rate, compactness

TASKS = ("simple", "carry")
STRATEGIES = ("best-many", "individual", "parent")
LEVEL = {"best-many": 100.0, "individual": 50.0, "parent": 52.0}
GENS, POP_EPISODES = 6, 200 * 50


def body(rng):
    """Valid 5 x 5 body: full bottom row, random column stacks on it, one actuator."""
    b = np.zeros((5, 5), dtype=int)
    for col in range(5):
        height = rng.integers(1, 6)
        b[5 - height:, col] = rng.integers(1, 5, size=height)
    b[4, rng.integers(5)] = 3
    return b


def run(task, strategy, seed, gens=GENS):
    rng = np.random.default_rng([TASKS.index(task), STRATEGIES.index(strategy) if strategy in STRATEGIES else 9,
                                 seed])
    best = LEVEL.get(strategy, 60.0) * (1 - np.exp(-np.arange(1, gens + 1) / 2)) \
        + rng.normal(0, 2, gens)
    generations = [GenerationStats(g, float(best[g]), float(best[g] * 0.6), float(10 - g + rng.random()),
                                   POP_EPISODES * (g + 1), 0, None if seed == 3 else seed)   # 3: a bag of before
                   for g in range(gens)]
    return RunSummary(f"{task}_{strategy}_{seed}", task, strategy, seed, float(best.max()), body(rng),
                      generations)


@pytest.fixture(scope="module")
def runs():
    return [run(t, s, seed) for t in TASKS for s in STRATEGIES for seed in range(4)]


@pytest.fixture(scope="module")
def out(runs, tmp_path_factory):
    out = tmp_path_factory.mktemp("analysis")
    analyze(runs, out)
    return out


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def bh(p):
    """Benjamini-Hochberg by its definition, independent of scipy."""
    p = np.asarray(p, dtype=float)
    m, order = len(p), np.argsort(p)
    scaled = p[order] * m / np.arange(1, m + 1)
    adjusted = np.minimum.accumulate(scaled[::-1])[::-1]
    result = np.empty(m)
    result[order] = np.minimum(adjusted, 1)
    return result


def test_writes_every_file(runs, tmp_path):
    paths = analyze(runs, tmp_path)
    expected = {"runs.csv", "generations.csv", "tests.csv", "summary.md"} | {
        f"{kind}_{t}.png" for t in TASKS for kind in ("fitness", "fitness_episodes", "diversity", "qstar",
                                                       "descriptors")}
    assert {p.name for p in paths} == expected
    assert all(p.exists() and p.stat().st_size > 0 for p in paths)


def test_pngs_are_images(out):
    for path in sorted(out.glob("*.png")):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        image = matplotlib.image.imread(path)
        assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100


def test_runs_and_generations_tables(runs, out):
    rows = {r["name"]: r for r in read(out / "runs.csv")}
    assert len(rows) == len(runs)
    for r in runs:
        row = rows[r.name]
        assert float(row["q_star"]) == r.q_star
        assert float(row["active_rate"]) == active_rate(r.best_body)
        assert float(row["compactness"]) == compactness(r.best_body)
        assert int(row["generations"]) == GENS and int(row["episodes"]) == GENS * POP_EPISODES
        assert row["unstable"] == ("" if r.seed == 3 else str(GENS * r.seed))     # not known: empty
    generations = read(out / "generations.csv")
    assert len(generations) == len(runs) * GENS
    first = generations[0]
    source = next(r for r in runs if r.name == first["name"]).generations[int(first["generation"])]
    assert float(first["best_q"]) == source.best_q and float(first["diversity"]) == source.diversity


def test_p_values_are_scipys_and_bh_adjusted(runs, out):
    rows = read(out / "tests.csv")
    assert len(rows) == len(TASKS) * 3
    for task in TASKS:
        task_rows = [r for r in rows if r["task"] == task]
        assert [(r["strategy_a"], r["strategy_b"]) for r in task_rows] == list(combinations(STRATEGIES, 2))
        for r in task_rows:
            a = [x.q_star for x in runs if x.task == task and x.strategy == r["strategy_a"]]
            b = [x.q_star for x in runs if x.task == task and x.strategy == r["strategy_b"]]
            direct = mannwhitneyu(a, b, alternative="two-sided")
            assert (int(r["n_a"]), int(r["n_b"])) == (4, 4)
            assert float(r["U"]) == direct.statistic and float(r["p"]) == direct.pvalue
        np.testing.assert_allclose([float(r["p_adjusted"]) for r in task_rows],
                                   bh([float(r["p"]) for r in task_rows]), rtol=1e-12)


def test_clearly_better_strategy_is_significant(out):
    for r in read(out / "tests.csv"):
        if "best-many" in (r["strategy_a"], r["strategy_b"]):
            assert r["significant"] == "True" and float(r["p_adjusted"]) < 0.05
    summary = (out / "summary.md").read_text()
    assert summary.count("- Best-Many > IL") == 2                 # the paper's names
    assert summary.count("- Best-Many > Parent") == 2
    assert "| Best-Many | 4 |" in summary


def test_single_run(tmp_path):
    paths = analyze([run("simple", "parent", 0)], tmp_path)
    assert len(paths) == 9
    assert read(tmp_path / "tests.csv") == []
    assert "nothing to compare" in (tmp_path / "summary.md").read_text()
    assert matplotlib.image.imread(tmp_path / "fitness_simple.png").ndim == 3


def test_too_few_runs_and_identical_values(tmp_path):
    runs = [run("simple", "best-many", seed) for seed in range(4)] + [run("simple", "parent", 0)]
    for seed in range(3):   # three runs with the same q* as each other and as best-many's first
        tied = run("simple", "individual", seed)
        tied.q_star = runs[0].q_star
        runs.append(tied)
    rows = {(r["strategy_a"], r["strategy_b"]): r for r in read(analyze(runs, tmp_path)[2])}
    for pair in [("best-many", "parent"), ("individual", "parent")]:
        assert rows[pair]["note"] == "too few runs" and rows[pair]["p"] == "" \
            and rows[pair]["significant"] == ""
    tested = rows[("best-many", "individual")]
    assert tested["note"] == "" and float(tested["p"]) == float(tested["p_adjusted"])   # family of 1
    summary = (tmp_path / "summary.md").read_text()
    assert "2 pair(s) not tested: too few runs." in summary


def test_identical_q_star_everywhere_gives_p_one(tmp_path):
    runs = [run("simple", s, seed) for s in ("parent", "individual") for seed in range(3)]
    for r in runs:
        r.q_star = 42.0
    row, = read(analyze(runs, tmp_path)[2])
    assert float(row["p"]) == 1.0 and row["significant"] == "False"


def test_unfinished_run_and_unknown_strategy(tmp_path):
    """A run stopped after 3 generations beside finished ones, and a strategy the project does not know."""
    parent = [run("simple", "parent", 0), run("simple", "parent", 1), run("simple", "parent", 2, gens=3)]
    mystery = run("simple", "mystery", 0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)   # a generation only some runs reached is no warning
        analyze(parent + [mystery], tmp_path)
    unfinished = {r["name"]: r for r in read(tmp_path / "runs.csv")}["simple_parent_2"]
    assert (unfinished["generations"], unfinished["episodes"]) == ("3", str(3 * POP_EPISODES))
    assert len(read(tmp_path / "generations.csv")) == 3 * GENS + 3
    row, = read(tmp_path / "tests.csv")
    assert (row["strategy_a"], row["strategy_b"], row["note"]) == ("mystery", "parent", "too few runs")
    assert "| mystery | 1 |" in (tmp_path / "summary.md").read_text()

    gens, episodes, median, q1, q3 = median_iqr(parent, "best_q")
    q = [[g.best_q for g in r.generations] for r in parent]
    np.testing.assert_array_equal(gens, np.arange(GENS))
    np.testing.assert_array_equal(episodes, POP_EPISODES * np.arange(1, GENS + 1))
    for n in range(GENS):
        reached = [qs[n] for qs in q if n < len(qs)]       # three runs up to generation 2, then two
        np.testing.assert_allclose([q1[n], median[n], q3[n]], np.percentile(reached, [25, 50, 75]), rtol=1e-12)
    gens, episodes, median, q1, q3 = median_iqr([mystery], "best_q")
    assert median.tolist() == q1.tolist() == q3.tolist() == [g.best_q for g in mystery.generations]


def test_output_is_deterministic(runs, out, tmp_path):
    analyze(list(reversed(runs)), tmp_path)
    for path in sorted(out.iterdir()):
        assert (tmp_path / path.name).read_bytes() == path.read_bytes(), path.name


def test_every_strategy_has_a_paper_name():
    assert set(PAPER_NAMES) == set(ALL_STRATEGIES)


def test_empty_input(tmp_path):
    analyze([], tmp_path)
    assert read(tmp_path / "runs.csv") == [] and "No runs." in (tmp_path / "summary.md").read_text()


def test_the_later_stages_tables_figures_and_sections(tmp_path):
    """potential and bo_effectiveness on known numbers: the medians they report are those
    of the records, and every figure is a PNG."""
    relearned = [Relearned("simple", target, strategy, seed, q, q - 1.0)
                 for target, base in (("simple", 10.0), ("carry", 2.0)) for strategy in ("parent", "best-many")
                 for seed, q in enumerate((base, base + 1.0, base + 5.0))]
    paths, text = potential(relearned, tmp_path)
    rows = list(csv.DictReader(open(tmp_path / "potential.csv")))
    assert len(rows) == 12 and rows[0] == {"source": "simple", "target": "carry", "strategy": "best-many",
                                           "seed": "0", "q_star": "2.0", "evolved_q_star": "1.0"}
    assert "| Parent | 11.00 (3) [10.00] | 3.00 (3) |" in text        # on simple (own task first), on carry
    assert matplotlib.image.imread(tmp_path / "potential.png").ndim == 3

    q = {"No-BO": [1.0, 0.0, 2.0, 1.0], "IL": [0.0, 3.0, 1.0, 5.0], "SL": [4.0, 4.0, 6.0, 5.0]}
    learning = [Learning("simple", method, seed, robot, np.array(values) + robot)
                for method, values in q.items() for seed in (0, 1) for robot in range(2)]
    assert best_so_far(learning[:1]).tolist() == [[1.0, 1.0, 2.0, 2.0]]
    paths, text = bo_effectiveness(learning, 2, tmp_path)
    rows = list(csv.DictReader(open(tmp_path / "bo_effectiveness.csv")))
    assert [(r["method"], r["iteration"], r["median"], r["bodies"]) for r in rows if r["iteration"] in "24"] == [
        ("No-BO", "2", "1.5", "4"), ("No-BO", "4", "2.5", "4"), ("IL", "2", "3.5", "4"), ("IL", "4", "5.5", "4"),
        ("SL", "2", "4.5", "4"), ("SL", "4", "6.5", "4")]
    assert "| SL | 4 | 4.50 | 6.50 (4) |" in text
    assert matplotlib.image.imread(tmp_path / "bo_effectiveness_simple.png").ndim == 3


def test_the_later_stages_tests(tmp_path):
    """Kruskal-Wallis of the re-learned q* across strategies per source and target, and
    Mann-Whitney U of the methods' best q so far after the budget and at the end (BH per
    task and iteration): computed on the right groups, said in the summary, untestable
    cases named."""
    low, high = [2.0, 3.0, 7.0], [12.0, 13.0, 17.0]
    relearned = [Relearned("simple", "simple", strategy, seed, q, 20.0)
                 for strategy, values in (("parent", low), ("best-many", high)) for seed, q in enumerate(values)]
    relearned += [Relearned("simple", "steps", "parent", seed, 1.0, 20.0) for seed in range(3)]    # one strategy
    relearned += [Relearned("simple", "carry", strategy, seed, 4.0, 20.0)
                  for strategy in ("parent", "best-many") for seed in range(2)]                      # all equal
    _, text = potential(relearned, tmp_path)
    rows = {r["target"]: r for r in csv.DictReader(open(tmp_path / "potential_tests.csv"))}
    expected = kruskal(low, high)
    assert (rows["simple"]["strategies"], rows["simple"]["runs"]) == ("2", "6")
    assert float(rows["simple"]["H"]) == expected.statistic and float(rows["simple"]["p"]) == expected.pvalue
    assert rows["steps"]["p"] == "" and "fewer than 2 strategies" in rows["steps"]["note"]
    assert rows["carry"]["p"] == "" and "every q* is the same" in rows["carry"]["note"]
    assert f"- on simple: H = {expected.statistic:.3g}, p = {expected.pvalue:.3g} (2 strategies, 6 runs)" in text
    assert "- on simple, its own task: re-learned below its co-evolution's q* in 6 of 6 runs" in text
    paired = list(csv.DictReader(open(tmp_path / "potential_paired.csv")))
    expected = wilcoxon(np.array(low + high) - 20.0)
    assert [(r["source"], r["runs"]) for r in paired] == [("simple", "6")]
    assert float(paired[0]["W"]) == expected.statistic and float(paired[0]["p"]) == expected.pvalue
    assert float(paired[0]["median_difference"]) == np.median(np.array(low + high) - 20.0)

    rng = np.random.default_rng(5)
    level = {"No-BO": 0.0, "IL": 0.0, "SL": 10.0}
    learning = [Learning("simple", method, seed, 0, rng.uniform(0, 1, 6) + level[method])
                for method in METHODS for seed in range(8)]
    learning += [Learning("carry", "IL", 0, 0, np.arange(6.0))]                        # one body: not tested
    _, text = bo_effectiveness(learning, 4, tmp_path)
    tests = list(csv.DictReader(open(tmp_path / "bo_effectiveness_tests.csv")))
    simple = [t for t in tests if t["task"] == "simple"]
    assert [(t["iteration"], t["method_a"], t["method_b"]) for t in simple] == [
        (str(i), a, b) for i in (4, 6) for a, b in combinations(METHODS, 2)]
    curves = {m: best_so_far([b for b in learning if (b.task, b.method) == ("simple", m)]) for m in METHODS}
    for t in simple:
        i = int(t["iteration"]) - 1
        result = mannwhitneyu(curves[t["method_a"]][:, i], curves[t["method_b"]][:, i], alternative="two-sided")
        assert float(t["U"]) == result.statistic and float(t["p"]) == result.pvalue
    assert {(t["method_a"], t["method_b"]) for t in simple if t["significant"] == "True"} == {
        ("No-BO", "SL"), ("IL", "SL")}
    assert "- after 4: SL > No-BO (U = 0" in text and "- after 6: SL > IL" in text
    assert [t["note"] for t in tests if t["task"] == "carry"] == []     # one method: no pair
    paired = [t for t in csv.DictReader(open(tmp_path / "bo_effectiveness_paired.csv")) if t["task"] == "simple"]
    assert [(t["iteration"], t["method_a"], t["method_b"], t["pairs"]) for t in paired] == [
        (str(i), a, b, "8") for i in (4, 6) for a, b in combinations(METHODS, 2)]
    for t in paired:               # pairs are (seed, robot): every method learned the same 8
        i = int(t["iteration"]) - 1
        expected = wilcoxon(curves[t["method_b"]][:, i] - curves[t["method_a"]][:, i])
        assert float(t["W"]) == expected.statistic and float(t["p"]) == expected.pvalue
    assert {(t["method_a"], t["method_b"]) for t in paired if t["significant"] == "True"} == {
        ("No-BO", "SL"), ("IL", "SL")}
    assert "- after 6, SL - IL: median difference" in text and "over 8 pairs" in text
    assert "carry:" in text and "- one method only: nothing to compare" in text
