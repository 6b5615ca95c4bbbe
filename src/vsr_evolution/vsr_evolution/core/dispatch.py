"""The rules by which the manager hands a generation's learning jobs to learners, without ROS.

A job goes to the least loaded learner, one offer at a time each, and none to a learner
that rejected one until one of its jobs ends or FULL_RETRY passes. An offer not answered
in OFFER_TIMEOUT is taken back (a reply can be lost; if the learner took the job after
all, the first result counts), and a result that has not come RESULT_RETRY after its
learner ended the job is asked for again. A learner that falls silent, starts again or is caught
with a wrong q gives its jobs back; a job that comes back unlearned goes out again,
MAX_TRIES times at most; a result that comes twice, or for a past generation, counts
once or not at all. The caller serialises the calls (one lock) and says what the
learners answer; time comes from `clock`, so tests need not sleep.
"""
import struct
import time
from typing import Callable, NamedTuple

from vsr_learner.job import LearningJob, LearningResult
from vsr_sim.seeding import stream

MAX_TRIES = 5                # times a job may come back without a result before the run fails
FULL_RETRY = 5.0             # seconds after which a learner is offered jobs again though it rejected one
                             # and none of its jobs ended since
OFFER_TIMEOUT = 10.0         # seconds after which an offer not answered is taken back
RESULT_RETRY = 10.0          # seconds after its learner ended a job that a result not come is asked for again


class Change(NamedTuple):
    """A learner that joined (lost is None), or one dropped: why, and how many jobs it held."""
    learner: str
    why: str
    lost: int | None = None


def agrees(claimed: float, evaluated: float) -> bool:
    """True if a learner's q is the one evaluated again, in every bit."""
    return struct.pack("<d", claimed) == struct.pack("<d", evaluated)


class Dispatcher:
    """The jobs of the current generation and the learners' state (learners by action name)."""

    def __init__(self, seed: int, verify: float, clock: Callable[[], float] = time.monotonic):
        self.seed, self.verify, self.clock = seed, verify, clock   # verify: the fraction of results checked
        self.generation = -1
        self.size = 0                          # jobs of the generation
        self.todo: list = []                   # jobs not handed out, the next first
        self.results: dict = {}                # (generation, robot) -> LearningResult taken
        self.held: dict = {}                   # learner -> {(generation, robot): job}, in the order they joined
        self.full: dict = {}                   # learners that rejected a job -> when (until one of theirs ends)
        self.offered: dict = {}                # learners with an offer not answered yet (one at a time) ->
                                               # ((generation, robot), when)
        self.ready: set = set()                # learners whose action server was matched once
        self.awaited: dict = {}                # (learner, (generation, robot)) -> [job, its goal, when the
                                               # goal was seen ended (None: not yet)]: results to come
        self.tries: dict = {}                  # (generation, robot) -> times it came back unlearned
        self.distrusted: set = set()           # learners caught with a wrong q

    def begin(self, jobs: list[LearningJob], recorded: dict) -> None:
        """A new generation: its jobs, of which those in `recorded` (key -> result) are learned."""
        self.generation = jobs[0].generation
        self.size = len(jobs)
        self.results = dict(recorded)
        self.todo = [job for job in jobs if (job.generation, job.robot) not in recorded]

    def complete(self) -> bool:
        return len(self.results) == self.size

    def learned(self) -> list[LearningResult]:
        """The generation's results, the recorded ones first, then in the order they came."""
        return list(self.results.values())

    def heard(self, alive: set[str], restarted: set[str]) -> list[Change]:
        """Take the learners heard (alive, and those that started again since the last look):
        a restarted one loses its jobs (they died with its old process) and joins anew, a
        silent one leaves, a distrusted one never joins again. Rejections and offers older
        than FULL_RETRY are forgotten, and so is a rejection of a learner that holds no job."""
        names, changes = alive - self.distrusted, []
        for name in restarted & set(self.held):
            changes.append(Change(name, "started again", self.drop(name)))
        for name in names - set(self.held):
            self.held[name] = {}
            changes.append(Change(name, "joined"))
        for name in set(self.held) - names:
            changes.append(Change(name, "fell silent", self.drop(name)))
        now = self.clock()
        self.full = {name: when for name, when in self.full.items() if self.held.get(name) and now - when < FULL_RETRY}
        return changes

    def unanswered(self) -> list[tuple[str, LearningJob]]:
        """The offers not answered in OFFER_TIMEOUT, with their learners: taken back, their
        jobs go out again first."""
        now, taken = self.clock(), []
        for name, (key, when) in list(self.offered.items()):
            if now - when >= OFFER_TIMEOUT:
                del self.offered[name]
                job = self.held[name].pop(key, None)
                if job is not None and key not in self.results:
                    self.todo.insert(0, job)
                    taken.append((name, job))
        return taken

    def drop(self, name: str) -> int:
        """Forget a learner; its jobs not learned go out again. The number of jobs it held."""
        lost = self.held.pop(name)
        self.awaited = {key: waiting for key, waiting in self.awaited.items() if key[0] != name}
        self.full.pop(name, None)
        self.offered.pop(name, None)
        self.ready.discard(name)
        self.todo.extend(job for key, job in lost.items() if key not in self.results)
        return len(lost)

    def offers(self, server_ready: Callable[[str], bool]) -> list[tuple[str, LearningJob]]:
        """The next jobs to offer, each with its learner: the least loaded first, one offer at a
        time each, and none to a learner that rejected one until a job of it ends (offers to
        full learners at every look made more rejections than episodes, bench/scale.py), nor
        to one whose server is not matched yet (`server_ready(name)`, asked until it is)."""
        self.ready |= {name for name in self.held if name not in self.ready and server_ready(name)}
        offers = []
        while self.todo:
            free = [n for n in self.held if n in self.ready and n not in self.full and n not in self.offered]
            if not free:
                break
            name = min(free, key=lambda n: len(self.held[n]))
            job = self.todo.pop(0)
            self.held[name][job.generation, job.robot] = job
            self.offered[name] = ((job.generation, job.robot), self.clock())
            offers.append((name, job))
        return offers

    def unmatched(self) -> bool:
        """True if a learner joined whose action server was not matched yet (offers wait for it)."""
        return any(name not in self.ready for name in self.held)

    def answered(self, name: str, job: LearningJob, accepted: bool, goal=None) -> None:
        """The learner answered an offer; a job it rejected goes out again first (unless the
        learner was dropped meanwhile, which gave it back already). The result of a job it
        accepted is to come, through `goal` (None: not awaited). A job taken back unanswered
        and accepted after all is the learner's again, if it is still to go out."""
        key = (job.generation, job.robot)
        if self.offered.get(name, (None,))[0] == key:
            del self.offered[name]
        if name not in self.held:
            return
        if accepted:
            if goal is not None:
                self.awaited[name, key] = [job, goal, None]
            if key not in self.held[name] and any((j.generation, j.robot) == key for j in self.todo):
                self.todo = [j for j in self.todo if (j.generation, j.robot) != key]
                self.held[name][key] = job
            return
        if self.held[name].pop(key, None) is not None:
            self.todo.insert(0, job)
        self.full[name] = self.clock()

    def ended(self, name: str, job: LearningJob) -> None:
        """A job of the learner ended, with a result or not: the learner has a slot again."""
        self.held.get(name, {}).pop((job.generation, job.robot), None)
        self.awaited.pop((name, (job.generation, job.robot)), None)
        self.full.pop(name, None)

    def overdue(self, ended: Callable[[object], bool]) -> list[tuple[str, LearningJob, object]]:
        """(learner, job, goal) of the results to ask for again, now: those not come
        RESULT_RETRY after their goal was first seen ended (`ended(goal)`), or after they
        were last asked for again. Each look notes the goals newly seen ended."""
        now, due = self.clock(), []
        for (name, _), waiting in self.awaited.items():
            job, goal, seen = waiting
            if seen is None:
                waiting[2] = now if ended(goal) else None
            elif now - seen >= RESULT_RETRY:
                waiting[2] = now
                due.append((name, job, goal))
        return due

    def wanted(self, name: str, job: LearningJob) -> bool:
        """True if a result of the learner for the job is still to be taken: the job is of this
        generation, not learned yet, and the learner is trusted."""
        return ((job.generation, job.robot) not in self.results and job.generation == self.generation
                and name not in self.distrusted)

    def check_wanted(self, name: str, job: LearningJob) -> bool:
        """True if a result being verified is still wanted; a job whose learner was distrusted
        meanwhile goes out again (that learner no longer holds it, so no drop gave it back)."""
        if self.wanted(name, job):
            return True
        if (job.generation, job.robot) not in self.results and job.generation == self.generation:
            self.todo.insert(0, job)
        return False

    def again(self, job: LearningJob) -> bool:
        """A job came back unlearned: True if it goes out again (first), False if that was the
        MAX_TRIES-th time, which fails the run."""
        key = (job.generation, job.robot)
        self.tries[key] = self.tries.get(key, 0) + 1
        if self.tries[key] >= MAX_TRIES:
            return False
        self.todo.insert(0, job)
        return True

    def to_verify(self, job: LearningJob) -> bool:
        """True if the job's result is to be evaluated again before it is taken: a fraction
        `verify` of the jobs, chosen by the run seed's stream "verify"."""
        return self.verify > 0 and stream(self.seed, job.generation, job.robot, "verify").random() < self.verify

    def accept(self, result: LearningResult) -> None:
        """Take a result; its job, if it went out again meanwhile and is still to go, goes no more."""
        key = (result.generation, result.robot)
        self.results[key] = result
        self.todo = [job for job in self.todo if (job.generation, job.robot) != key]

    def distrust(self, name: str, job: LearningJob) -> Change | None:
        """The learner gave a q that verification does not repeat: it gets no more jobs, and
        is dropped if it is still known (the Change); the job goes out again first."""
        self.distrusted.add(name)
        change = Change(name, "is not trusted any more", self.drop(name)) if name in self.held else None
        self.todo.insert(0, job)
        return change
