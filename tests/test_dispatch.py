"""The manager's dispatch rules, without ROS: a fake clock and stand-in jobs."""
import math
from typing import NamedTuple

import numpy as np

from vsr_evolution.core.dispatch import (
    FULL_RETRY,
    MAX_TRIES,
    OFFER_TIMEOUT,
    RESULT_RETRY,
    Change,
    Dispatcher,
    agrees,
)
from vsr_learner.job import LearningResult
from vsr_sim.seeding import stream


class Job(NamedTuple):
    """What the dispatcher reads of a LearningJob."""
    generation: int
    robot: int


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def jobs(generation: int, count: int) -> list[Job]:
    return [Job(generation, robot) for robot in range(count)]


def result(job: Job) -> LearningResult:
    return LearningResult(job.generation, job.robot, np.zeros((1, 3)), np.zeros(1))


def matched(name: str) -> bool:
    return True


def dispatcher(count: int = 3, verify: float = 0.0) -> tuple[Dispatcher, Clock, list[Job]]:
    """A dispatcher at generation 0 of `count` jobs, and its clock."""
    clock = Clock()
    dispatch = Dispatcher(seed=7, verify=verify, clock=clock)
    generation = jobs(0, count)
    dispatch.begin(generation, {})
    return dispatch, clock, generation


def join(dispatch: Dispatcher, *names: str) -> None:
    """The learners join one by one (in this order: the order ties are broken in)."""
    known = set(dispatch.held)
    for name in names:
        known.add(name)
        assert dispatch.heard(set(known), set()) == [Change(name, "joined")]


def take(dispatch: Dispatcher) -> list[tuple[str, Job]]:
    """The offers made now, each accepted."""
    offers = dispatch.offers(matched)
    for name, job in offers:
        dispatch.answered(name, job, True)
    return offers


def test_the_least_loaded_learner_gets_the_next_job():
    dispatch, _, (j0, j1, j2, j3, j4) = dispatcher(5)
    join(dispatch, "a")
    assert take(dispatch) == [("a", j0)]
    assert take(dispatch) == [("a", j1)]
    join(dispatch, "b")
    assert take(dispatch) == [("b", j2), ("a", j3)]       # b holds none, a two; then b has its offer
    assert take(dispatch) == [("b", j4)]                   # b holds one, a three


def test_a_learner_has_one_offer_at_a_time():
    dispatch, clock, (j0, j1, _) = dispatcher()
    join(dispatch, "a")
    assert dispatch.offers(matched) == [("a", j0)]
    assert dispatch.offers(matched) == []                  # the first is not answered
    dispatch.answered("a", j0, True)
    assert dispatch.offers(matched) == [("a", j1)]
    clock.now += OFFER_TIMEOUT - 0.1
    assert dispatch.unanswered() == [] and dispatch.offers(matched) == []


def test_an_offer_not_answered_in_offer_timeout_is_taken_back_and_goes_out_again():
    dispatch, clock, (j0, j1, j2) = dispatcher()
    join(dispatch, "a", "b")
    assert dispatch.offers(matched) == [("a", j0), ("b", j1)]
    dispatch.answered("b", j1, True)
    clock.now += OFFER_TIMEOUT                             # a's answer was lost
    assert dispatch.unanswered() == [("a", j0)] and dispatch.unanswered() == []
    assert dispatch.held == {"a": {}, "b": {(0, 1): j1}} and dispatch.todo[0] == j0
    assert dispatch.offers(matched) == [("a", j0), ("b", j2)]   # a may have it again: it rejects a job it has


def test_an_offer_taken_back_and_accepted_after_all_is_the_learners_again():
    dispatch, clock, (j0, _, _) = dispatcher()
    join(dispatch, "a", "b")
    dispatch.offers(lambda name: name == "a")
    clock.now += OFFER_TIMEOUT
    dispatch.unanswered()
    dispatch.answered("a", j0, True)                       # late, before j0 went out again
    assert dispatch.held["a"] == {(0, 0): j0} and all(job != j0 for job in dispatch.todo)


def test_a_result_of_a_job_taken_back_takes_it_out_of_the_jobs_to_hand_out():
    dispatch, clock, (j0, _, _) = dispatcher()
    join(dispatch, "a")
    dispatch.offers(matched)
    clock.now += OFFER_TIMEOUT
    dispatch.unanswered()
    dispatch.answered("b", j0, True)                       # an answer of a learner not known: ignored
    assert dispatch.wanted("a", j0)
    dispatch.accept(result(j0))                            # a learned it after all
    assert all(job != j0 for job in dispatch.todo)


def test_a_result_not_come_after_its_job_ended_is_asked_for_again_every_result_retry():
    dispatch, clock, (j0, j1, _) = dispatcher()
    join(dispatch, "a")
    dispatch.offers(matched)
    dispatch.answered("a", j0, True, "goal 0")
    ended = {"goal 0"}                                     # its learner ended it; goal 1 is still learning
    assert dispatch.overdue(lambda goal: goal in ended) == []          # seen ended now
    clock.now += RESULT_RETRY / 2
    dispatch.offers(matched)
    dispatch.answered("a", j1, True, "goal 1")
    assert dispatch.overdue(lambda goal: goal in ended) == []
    clock.now += RESULT_RETRY / 2
    assert dispatch.overdue(lambda goal: goal in ended) == [("a", j0, "goal 0")]
    assert dispatch.overdue(lambda goal: goal in ended) == []          # once a RESULT_RETRY
    clock.now += RESULT_RETRY
    assert dispatch.overdue(lambda goal: goal in ended) == [("a", j0, "goal 0")]
    dispatch.ended("a", j0)                                # it came
    clock.now += RESULT_RETRY
    assert dispatch.overdue(lambda goal: True) == []       # goal 1 seen ended only now


def test_the_results_a_dropped_learner_owed_are_not_asked_for():
    dispatch, clock, (j0, _, _) = dispatcher()
    join(dispatch, "a")
    dispatch.offers(matched)
    dispatch.answered("a", j0, True, "goal 0")
    dispatch.overdue(lambda goal: True)
    assert dispatch.heard(set(), set()) == [Change("a", "fell silent", 1)]
    join(dispatch, "a")                                    # the same name, a new process
    clock.now += RESULT_RETRY
    assert dispatch.overdue(lambda goal: True) == []


def test_a_learner_gets_no_job_before_its_server_is_matched():
    dispatch, _, (j0, _, _) = dispatcher()
    join(dispatch, "a")
    assert dispatch.offers(lambda name: False) == []
    assert dispatch.unmatched()
    assert dispatch.offers(matched) == [("a", j0)]
    assert not dispatch.unmatched()


def test_a_learner_that_rejected_a_job_gets_none_until_one_of_its_jobs_ends():
    dispatch, clock, (j0, j1, _) = dispatcher()
    join(dispatch, "a")
    take(dispatch)
    [(_, offered)] = dispatch.offers(matched)
    dispatch.answered("a", offered, False)
    assert offered == j1 and dispatch.todo[0] == j1         # the rejected job goes out first
    clock.now += FULL_RETRY - 0.1
    dispatch.heard({"a"}, set())
    assert dispatch.offers(matched) == []
    dispatch.ended("a", j0)
    assert dispatch.offers(matched) == [("a", j1)]


def test_a_learner_that_rejected_a_job_is_offered_one_again_after_full_retry():
    dispatch, clock, (_, j1, _) = dispatcher()
    join(dispatch, "a")
    take(dispatch)
    dispatch.answered("a", dispatch.offers(matched)[0][1], False)
    clock.now += FULL_RETRY
    dispatch.heard({"a"}, set())
    assert dispatch.offers(matched) == [("a", j1)]


def test_a_rejection_of_a_learner_that_holds_no_job_is_forgotten_at_the_next_look():
    dispatch, _, (j0, _, _) = dispatcher()
    join(dispatch, "a")
    dispatch.answered("a", dispatch.offers(matched)[0][1], False)
    assert dispatch.offers(matched) == []
    dispatch.heard({"a"}, set())
    assert dispatch.offers(matched) == [("a", j0)]


def test_a_rejected_job_goes_to_another_learner():
    dispatch, _, (j0, j1, _) = dispatcher()
    join(dispatch, "a")
    take(dispatch)
    dispatch.answered("a", dispatch.offers(matched)[0][1], False)
    join(dispatch, "b")
    assert dispatch.offers(matched) == [("b", j1)]


def test_a_learner_that_falls_silent_gives_its_jobs_back():
    dispatch, _, (j0, j1) = dispatcher(2)
    join(dispatch, "a", "b")
    assert take(dispatch) == [("a", j0), ("b", j1)]
    assert dispatch.heard({"b"}, set()) == [Change("a", "fell silent", 1)]
    assert dispatch.todo == [j0]
    dispatch.ended("b", j1)
    assert take(dispatch) == [("b", j0)]


def test_a_learner_that_started_again_gives_its_jobs_back_and_joins_anew():
    dispatch, _, (j0, j1) = dispatcher(2)
    join(dispatch, "a")
    take(dispatch)
    assert dispatch.heard({"a"}, {"a"}) == [Change("a", "started again", 1), Change("a", "joined")]
    assert dispatch.held == {"a": {}} and dispatch.todo == [j1, j0]
    assert take(dispatch) == [("a", j1)]


def test_a_rejection_from_a_learner_dropped_meanwhile_does_not_queue_its_job_twice():
    dispatch, _, (j0, _) = dispatcher(2)
    join(dispatch, "a")
    [(_, offered)] = dispatch.offers(matched)
    dispatch.heard(set(), set())                           # a falls silent: j0 goes out again
    dispatch.answered("a", offered, False)
    assert dispatch.todo.count(j0) == 1


def test_a_result_that_comes_twice_counts_once():
    dispatch, _, (j0, j1) = dispatcher(2)
    join(dispatch, "a", "b")
    take(dispatch)
    dispatch.heard({"b"}, set())                           # a falls silent: j0 goes to b
    dispatch.ended("b", j1)
    dispatch.accept(result(j1))
    assert not dispatch.complete()
    assert take(dispatch) == [("b", j0)]
    dispatch.ended("a", j0)                                # a's result comes late
    assert dispatch.wanted("a", j0)
    dispatch.accept(result(j0))
    dispatch.ended("b", j0)
    assert not dispatch.wanted("b", j0)
    assert dispatch.held["b"] == {} and dispatch.complete()
    assert [(r.generation, r.robot) for r in dispatch.learned()] == [j1, j0]


def test_an_unlearned_job_goes_out_again_and_the_max_tries_th_time_fails_the_run():
    dispatch, _, (j0, j1, j2) = dispatcher()
    dispatch.todo.remove(j1)                               # each job is handed out, and comes back unlearned
    assert dispatch.again(j1)
    for _ in range(MAX_TRIES - 1):
        dispatch.todo.remove(j0)
        assert dispatch.again(j0) and dispatch.todo[0] == j0
    dispatch.todo.remove(j0)
    assert not dispatch.again(j0)
    assert dispatch.todo == [j1, j2]                       # j1's tries are its own


def test_a_fraction_of_the_results_is_verified_as_the_run_seed_says():
    chosen = [stream(7, 0, robot, "verify").random() < 0.5 for robot in range(40)]
    assert 0 < sum(chosen) < 40
    for verify, expected in ((0.0, [False] * 40), (1.0, [True] * 40), (0.5, chosen)):
        dispatch, _, generation = dispatcher(40, verify)
        assert [dispatch.to_verify(job) for job in generation] == expected


def test_a_q_agrees_only_in_every_bit():
    assert agrees(np.float64(0.25), 0.25) and agrees(math.nan, math.nan)
    assert not agrees(0.0, -0.0)
    assert not agrees(0.25, math.nextafter(0.25, 1.0))


def test_a_disagreement_distrusts_the_learner_and_its_jobs_go_out_again():
    dispatch, _, (j0, j1, j2) = dispatcher()
    join(dispatch, "a")
    take(dispatch)
    take(dispatch)
    dispatch.ended("a", j0)
    assert dispatch.wanted("a", j0)                        # its result is checked, and found wrong
    assert dispatch.distrust("a", j0) == Change("a", "is not trusted any more", 1)
    assert dispatch.todo == [j0, j2, j1]
    assert dispatch.heard({"a", "b"}, set()) == [Change("b", "joined")]
    dispatch.ended("a", j1)
    assert not dispatch.wanted("a", j1)
    assert take(dispatch) == [("b", j0)]


def test_a_result_under_check_of_a_learner_distrusted_meanwhile_goes_out_again():
    dispatch, _, (j0, j1, j2) = dispatcher()
    join(dispatch, "a")
    take(dispatch)
    take(dispatch)
    dispatch.ended("a", j0)
    dispatch.ended("a", j1)                                # both results are checked
    dispatch.distrust("a", j0)
    assert dispatch.todo == [j0, j2]
    assert not dispatch.check_wanted("a", j1)
    assert dispatch.todo == [j1, j0, j2]


def test_results_of_a_past_generation_are_ignored():
    dispatch, _, (j0, j1, _) = dispatcher()
    join(dispatch, "a")
    take(dispatch)
    take(dispatch)
    dispatch.ended("a", j0)                                # j0's result is checked
    next_generation = jobs(1, 3)
    dispatch.begin(next_generation, {})
    dispatch.ended("a", j1)
    assert not dispatch.wanted("a", j1)
    assert not dispatch.check_wanted("a", j0)
    assert dispatch.todo == next_generation and dispatch.held["a"] == {}


def test_a_generation_with_recorded_results_hands_out_the_others():
    dispatch, _, _ = dispatcher()
    generation = jobs(1, 3)
    recorded = {(1, 2): result(generation[2])}
    dispatch.begin(generation, recorded)
    assert dispatch.todo == generation[:2] and not dispatch.complete()
    dispatch.begin(generation, {(job.generation, job.robot): result(job) for job in generation})
    assert dispatch.complete() and dispatch.todo == []
