"""Which workers serve which consumer (vsr_sim.serving.assignment), without ROS."""
from vsr_sim.serving.assignment import assign, hamilton, served_by, shares


def workers(n):
    return [f"/w{i:03d}/evaluate_episode" for i in range(n)]


def test_hamilton_splits_exactly_and_in_proportion():
    assert hamilton({"a": 1, "b": 1, "c": 2}, 8) == {"a": 2, "b": 2, "c": 4}
    assert hamilton({"a": 1, "b": 1}, 3) == {"a": 2, "b": 1}          # the remainder to the first name
    assert hamilton({"a": 0, "b": 0}, 3) == {"a": 2, "b": 1}          # no weights: evenly
    assert sum(hamilton({"a": 3, "b": 7, "c": 11}, 100).values()) == 100


def test_shares_follow_demand():
    assert shares({"a": 16, "b": 16}, 128) == {"a": 64, "b": 64}
    assert shares({"a": 30, "b": 10, "verifier": 0}, 20) == {"a": 15, "b": 5, "verifier": 0}
    # Workers to spare: each gets its demand, the rest evenly to those with demand.
    assert shares({"a": 4, "b": 2, "verifier": 0}, 12) == {"a": 7, "b": 5, "verifier": 0}
    assert shares({"a": 0, "b": 0}, 5) == {"a": 3, "b": 2}            # nobody wants: evenly
    assert shares({"learner": 6, "verifier": 1}, 2) == {"learner": 2, "verifier": 0}
    assert shares({}, 4) == {}


def test_a_consumer_without_workers_is_lent_one():
    assigned = assign(workers(2), {"/learner": 6, "/manager": 0}, {})
    got = served_by(assigned, {"/learner", "/manager"})
    assert got == {"/learner": workers(2), "/manager": workers(2)[-1:]}
    # Two such consumers are lent two workers, not the same one.
    got = served_by(assign(workers(3), {"/learner": 6, "/m1": 0, "/m2": 0}, {}), {"/learner", "/m1", "/m2"})
    assert got["/m1"] == workers(3)[-1:] and got["/m2"] == workers(3)[-2:-1]
    assert served_by({}, {"/a"}) == {"/a": []} and served_by({}, set()) == {}


def test_a_worker_stays_with_its_consumer_while_the_shares_allow():
    first = assign(workers(8), {"a": 4, "b": 4}, {})
    assert sorted(first.values()).count("a") == 4
    # A third consumer comes: only the workers it needs move, and none between a and b.
    second = assign(workers(8), {"a": 4, "b": 4, "c": 2}, first)
    moved = {w for w in first if first[w] != second[w]}
    assert all(second[w] == "c" for w in moved) and len(moved) == sorted(second.values()).count("c") == 2
    # A worker dies and one joins: the newcomer takes the dead one's place.
    alive = workers(8)[1:] + ["/w999/evaluate_episode"]
    third = assign(alive, {"a": 4, "b": 4, "c": 2}, second)
    assert all(third[w] == second[w] for w in alive if w in second)
    assert third["/w999/evaluate_episode"] == second[workers(8)[0]]
    # A consumer leaves: its workers go to the others, the others' stay.
    fourth = assign(alive, {"a": 4, "b": 4}, third)
    assert all(fourth[w] == third[w] for w in alive if third[w] != "c")
    assert set(fourth.values()) == {"a", "b"}


def test_every_worker_is_assigned_and_the_answer_does_not_depend_on_order():
    demand = {f"/l{i}/learn": i * 3 for i in range(7)}
    got = assign(workers(50), demand, {})
    assert sorted(got) == sorted(workers(50))
    assert assign(workers(50)[::-1], dict(reversed(list(demand.items()))), {}) == got
    assert assign(workers(50), demand, {}) == got


def test_a_worker_moves_only_where_episodes_wait():
    start = assign(workers(12), {"a": 6, "b": 6}, {})
    # All have more episodes than workers: a change of demand by one moves none.
    assert assign(workers(12), {"a": 7, "b": 6}, start) == start
    assert assign(workers(12), {"a": 8, "b": 10}, start) == start
    # b's jobs end: the workers it does not need go to a's waiting episodes.
    got = assign(workers(12), {"a": 9, "b": 2}, start)
    assert sorted(got.values()).count("a") == 9 and all(got[w] == "a" for w in start if start[w] == "a")
    # Workers to spare: a's demand rises within its workers, and nothing moves.
    spare = assign(workers(12), {"a": 3, "b": 3}, start)
    assert spare == start and assign(workers(12), {"a": 5, "b": 1}, spare) == start
    # A consumer a quarter or more below its share, with episodes waiting, is filled up to it.
    crowded = assign(workers(12), {"a": 12, "b": 0}, {})
    assert sorted(crowded.values()).count("a") == 12
    got = assign(workers(12), {"a": 12, "b": 12}, crowded)
    assert sorted(got.values()).count("b") == 6
    got = assign(workers(12), {"a": 12, "b": 12}, {**crowded, **dict.fromkeys(workers(12)[:5], "b")})
    assert sorted(got.values()).count("b") == 5                         # one below: it stays
