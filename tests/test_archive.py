"""The sample archive: storing learned robots by generation and answering teacher requests."""
import numpy as np
import pytest

from vsr_learner.archive import Archive, NotYet
from vsr_learner.strategies import Teacher, choose
from vsr_sim import body as vbody
from vsr_sim.seeding import stream

BODY = vbody.parse("00000/33333/30003/30003/40004")


def robot(index, seed=0):
    rng = np.random.default_rng([seed, index])
    return Teacher(index, BODY, rng.random((10, 4)), rng.normal(size=10))


def filled(size=5):
    archive = Archive()
    archive.open_generation(0, size)
    for i in range(size):
        assert archive.add(0, robot(i))
    return archive


def test_counts_and_completeness():
    archive = Archive()
    archive.open_generation(0, 3)
    archive.add(0, robot(2))
    assert archive.counts() == {0: (1, 3)} and not archive.complete(0)
    with pytest.raises(ValueError, match="1 of 3 robots"):
        archive.teachers(0)
    archive.add(0, robot(0))
    archive.add(0, robot(1))
    assert archive.complete(0) and [t.index for t in archive.teachers(0)] == [0, 1, 2]


def test_a_robot_is_stored_once():
    archive = filled()
    again = robot(1, seed=99)
    assert not archive.add(0, again)
    assert archive.teachers(0)[1].q.tolist() == robot(1).q.tolist()
    assert archive.counts() == {0: (5, 5)}


@pytest.mark.parametrize("strategy", ["parent", "best-one", "best-many", "similar-one", "similar-many",
                                      "random-one", "random-many"])
def test_answers_like_the_strategy_core(strategy):
    archive = filled()
    teachers = [robot(i) for i in range(5)]
    expected = choose(strategy, teachers, BODY, 2, stream(3, 1, 4, "teachers"), 8)
    got = archive.initial_samples(3, strategy, generation=1, robot=4, body=BODY, parent=2, n_0=8)
    assert got[0] == expected[0]
    assert np.array_equal(np.array(got[1]), np.array(expected[1]))


def test_bad_requests_are_named():
    archive = filled()
    with pytest.raises(ValueError, match="generation 7 does not exist"):
        archive.add(7, robot(0))
    with pytest.raises(ValueError, match="robot 5 is outside generation 0"):
        archive.add(0, robot(5))
    with pytest.raises(ValueError, match="already has 5 robots"):
        archive.open_generation(0, 6)
    with pytest.raises(ValueError, match="generation 0 has no teachers"):
        archive.initial_samples(3, "best-one", 0, 0, BODY, None, 8)
    with pytest.raises(NotYet, match="generation 1 does not exist yet"):
        archive.initial_samples(3, "best-one", 2, 0, BODY, None, 8)
    archive.open_generation(1, 2)
    with pytest.raises(NotYet, match="generation 1 is not complete: 0 of 2"):
        archive.initial_samples(3, "best-one", 2, 0, BODY, None, 8)
    archive.open_generation(2, 2)
    archive.drop_before(1)
    with pytest.raises(ValueError, match=r"generation 0 does not exist \(any more\)") as raised:
        archive.initial_samples(3, "best-one", 1, 0, BODY, None, 8)
    assert not isinstance(raised.value, NotYet)


def test_drop_before_forgets_old_generations():
    archive = filled()
    archive.open_generation(1, 2)
    archive.drop_before(1)
    assert archive.counts() == {1: (0, 2)}


def test_teachers_seen_through_their_first_samples():
    """teacher_samples: who teaches and what it gives come from its first samples only."""
    archive = filled()
    first = [Teacher(t.index, t.body, t.X[:4], t.q[:4]) for t in (robot(i) for i in range(5))]
    for strategy in ("best-one", "best-many", "parent"):
        expected = choose(strategy, first, BODY, 2, stream(3, 1, 4, "teachers"), 3)
        got = archive.initial_samples(3, strategy, generation=1, robot=4, body=BODY, parent=2, n_0=3, first=4)
        assert got[0] == expected[0] and np.array_equal(np.array(got[1]), np.array(expected[1])), strategy
    whole = archive.initial_samples(3, "best-many", generation=1, robot=4, body=BODY, parent=2, n_0=3)
    cut = archive.initial_samples(3, "best-many", generation=1, robot=4, body=BODY, parent=2, n_0=3, first=4)
    assert not np.array_equal(np.array(whole[1]), np.array(cut[1]))      # the later samples count otherwise
