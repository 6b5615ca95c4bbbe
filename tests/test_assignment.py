"""Which workers serve which consumer (vsr_sim.assignment), without ROS."""
from vsr_sim.assignment import DEMAND_WINDOW, Demand, assign, hamilton, served_by, shares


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


def test_demand_is_the_highest_of_the_window():
    now = [0.0]
    demand = Demand(clock=lambda: now[0])
    demand.hear("a", 5)
    now[0] = 1.0
    demand.hear("a", 1)
    demand.hear("b", 2)
    assert demand.of({"a", "b", "c"}) == {"a": 5, "b": 2, "c": 0}
    now[0] = 1.0 + DEMAND_WINDOW + 0.5
    assert demand.of({"a", "b"}) == {"a": 1, "b": 2}              # the newest beat counts, however old
    assert demand.of({"b"}) == {"b": 2} and "a" not in demand.heard   # a consumer gone is forgotten
    for second in range(100):                                          # heard without being asked:
        now[0] += 1.0                                                  # only the window is kept
        demand.hear("b", second)
    assert len(demand.heard["b"]) <= DEMAND_WINDOW + 1
