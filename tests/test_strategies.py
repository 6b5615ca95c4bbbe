"""Teacher choice of every strategy on a hand-built previous generation (SPEC.md, Social learning)."""
import numpy as np
import pytest

from vsr_learner.strategies import STRATEGIES, Teacher, check_strategy, choose
from vsr_sim import body as vbody

D = 3
BASE = vbody.parse("00000/33333/30003/30003/40004")


def body_with_changes(k):
    """BASE with its first k filled cells turned soft: dissimilarity k from BASE."""
    body = BASE.copy()
    for r, c in np.argwhere(BASE != 0)[:k]:
        body[r, c] = 2
    return body


def teacher(index, fitness_order, k):
    """Robot `index` whose 10 samples have q = fitness_order*10 + 0..9, all distinct."""
    X = np.array([[index / 100, s / 100, 0.5] for s in range(10)])
    q = fitness_order * 10 + np.arange(10.0)
    return Teacher(index, body_with_changes(k), X, q)


# Fitness ranks: robot 3 best, then 7, 0, 9, ... ; dissimilarity to BASE: robot i has k = (i * 3) % 11.
ORDER = {3: 11, 7: 10, 0: 9, 9: 8, 1: 7, 5: 6, 10: 5, 2: 4, 4: 3, 6: 2, 8: 1}
TEACHERS = [teacher(i, ORDER[i], (i * 3) % 11) for i in range(11)]


def best_sample(index, rank=0):
    return TEACHERS[index].X[9 - rank]


def test_parent_takes_its_best_8():
    chosen, samples = choose("parent", TEACHERS, BASE, parent=5, rng=np.random.default_rng(0))
    assert chosen == [5]
    assert np.array_equal(samples, [best_sample(5, r) for r in range(8)])


def test_best_one_takes_the_best_robots_best_8():
    chosen, samples = choose("best-one", TEACHERS, BASE, parent=5, rng=np.random.default_rng(0))
    assert chosen == [3]
    assert np.array_equal(samples, [best_sample(3, r) for r in range(8)])


def test_best_many_takes_the_best_of_the_8_best():
    chosen, samples = choose("best-many", TEACHERS, BASE, parent=5, rng=np.random.default_rng(0))
    assert chosen == [3, 7, 0, 9, 1, 5, 10, 2]
    assert np.array_equal(samples, [best_sample(i) for i in chosen])


def test_similar_one_and_many_rank_by_dissimilarity():
    distances = [vbody.dissimilarity(BASE, t.body) for t in TEACHERS]
    assert distances == [(i * 3) % 11 for i in range(11)]
    chosen, samples = choose("similar-one", TEACHERS, BASE, parent=None, rng=np.random.default_rng(0))
    assert chosen == [0]
    assert np.array_equal(samples, [best_sample(0, r) for r in range(8)])
    chosen, samples = choose("similar-many", TEACHERS, BASE, parent=None, rng=np.random.default_rng(0))
    assert chosen == [0, 4, 8, 1, 5, 9, 2, 6]          # k = 0, 1, 2, 3, ... 7
    assert np.array_equal(samples, [best_sample(i) for i in chosen])


def test_a_tie_in_dissimilarity_goes_to_the_fitter_teacher():
    # Robots 0, 4 and 8 all at dissimilarity 1, fittest the higher index; the others farther.
    fitness = {0: 30, 4: 31, 8: 32}
    tied = [teacher(i, fitness.get(i, ORDER[i]), 1 if i in fitness else 2 + i % 9) for i in range(11)]
    chosen, _ = choose("similar-many", tied, BASE, parent=None, rng=np.random.default_rng(0))
    assert chosen[:3] == [8, 4, 0]
    chosen, samples = choose("similar-one", tied, BASE, parent=None, rng=np.random.default_rng(0))
    assert chosen == [8] and np.array_equal(samples[0], tied[8].X[9])
    # The rule of runs recorded before 2026-12-20: the lower index.
    chosen, _ = choose("similar-many", tied, BASE, parent=None, rng=np.random.default_rng(0), similar_ties="index")
    assert chosen[:3] == [0, 4, 8]
    with pytest.raises(ValueError, match="similar_ties must be one of fitness, index, got 'first'"):
        choose("similar-one", tied, BASE, parent=None, rng=np.random.default_rng(0), similar_ties="first")


def test_random_strategies_follow_the_generator():
    picks = set()
    for seed in range(20):
        chosen, samples = choose("random-one", TEACHERS, BASE, None, np.random.default_rng(seed))
        again, _ = choose("random-one", TEACHERS, BASE, None, np.random.default_rng(seed))
        assert chosen == again and len(samples) == 8
        assert np.array_equal(samples, [best_sample(chosen[0], r) for r in range(8)])
        picks.add(chosen[0])
        many, samples = choose("random-many", TEACHERS, BASE, None, np.random.default_rng(seed))
        assert len(set(many)) == 8
        assert np.array_equal(samples, [best_sample(i) for i in many])
    assert len(picks) > 5


def test_a_repeated_vector_is_replaced_by_the_next_best():
    shared = TEACHERS[3].X[9]
    twin = Teacher(7, TEACHERS[7].body, np.vstack([TEACHERS[7].X[:9], shared]), TEACHERS[7].q)
    teachers = [twin if t.index == 7 else t for t in TEACHERS]
    chosen, samples = choose("best-many", teachers, BASE, None, np.random.default_rng(0))
    assert chosen == [3, 7, 0, 9, 1, 5, 10, 2]
    # The twin's best is robot 3's best, so the list runs on to the second rank.
    assert np.array_equal(samples, [best_sample(i) for i in (3, 0, 9, 1, 5, 10, 2)] + [best_sample(3, 1)])


def test_fewer_teachers_than_n0_give_what_they_have():
    chosen, samples = choose("best-many", TEACHERS[:3], BASE, None, np.random.default_rng(0))
    assert chosen == [0, 1, 2] and len(samples) == 8


def test_bad_requests_are_named():
    with pytest.raises(ValueError, match="unknown strategy 'best-two'"):
        check_strategy("best-two")
    with pytest.raises(ValueError, match="takes no teachers"):
        choose("individual", TEACHERS, BASE, None, np.random.default_rng(0))
    with pytest.raises(ValueError, match="parent 42"):
        choose("parent", TEACHERS, BASE, 42, np.random.default_rng(0))
    with pytest.raises(ValueError, match="no teachers"):
        choose("best-one", [], BASE, None, np.random.default_rng(0))
    assert len(STRATEGIES) == 9
