"""vsr-manager: the population-manager node. It runs the core's evolution loop and
hands each generation's learning jobs to the learners it hears on /vsr/heartbeats/learners.

Settings are ROS parameters named like RunConfig's fields (task, strategy, pop, gens,
evals, n0, seed, ...) plus `out`, the folder of generations.csv, result.json and
run.log (the same files as vsr-evolve's), `run_id` (default: a new random UUID), and
`resume`: the bag of a run that was stopped, whose settings, run id and learned robots
it takes and goes on from (the files at the end are those of an uninterrupted run).
The run and its settings go out on /vsr/run, /vsr/run_extras and /vsr/run_rules, each
generation's bodies on /vsr/generation, each accepted result on /vsr/results (the archive
stores them) and which of its episodes reported instability on /vsr/unstable, each
finished generation's figures on /vsr/generation_stats, the progress on /vsr/status;
all carry the run id, so runs that share a ROS domain do not mix. A job goes to a
learner with a free slot (a full learner rejects it); the jobs of a learner that falls
silent are handed out again, and a result that comes twice counts once. A job that comes
back without a result (aborted, unsigned, malformed) is handed out again, up to
MAX_TRIES times. Replies can be lost: an offer not answered in OFFER_TIMEOUT goes out
again, and the result of a job its learner has ended is asked for again every
RESULT_RETRY (core.dispatch) until it comes. Everything it
publishes and sends is signed with the deployment key, and it takes only signed
heartbeats and results (an unsigned result is logged and its job handed out again).
Trust but verify: with `verify` = F, the best sample of a fraction F of the results
(chosen by the run seed) is evaluated again by a worker before the result is accepted;
a q that differs in any bit rejects the result, and its learner gets no more jobs.
A manager process exits when the run is done, once its subscribers have acknowledged
its last messages (ACK_TIMEOUT at most for each of its three last publishers); a hosted
one ends its run at once.
"""
import argparse
import dataclasses
import math
import platform
import threading
import time
import uuid
from pathlib import Path
from typing import Callable

import numpy as np
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter

from vsr_evolution.core.dispatch import MAX_TRIES, OFFER_TIMEOUT, Change, Dispatcher, agrees
from vsr_evolution.core.records import GENERATIONS, RESULT, RUN_LOG, write_generations, write_result
from vsr_evolution.core.run import RunConfig, evolve
from vsr_evolution.core.runlog import RunLog, read_run
from vsr_evolution.core.settings import config_of, settings
from vsr_learner.job import LearningResult, episode_task
from vsr_msgs.action import Learn
from vsr_msgs.msg import (
    Generation,
    GenerationStats,
    LearningResult as ResultMsg,
    Run,
    RunExtras,
    RunRules,
    RunStatus,
    UnstableEpisodes,
)
from vsr_msgs.srv import EvaluateEpisode
from vsr_msgs_py import topics
from vsr_msgs_py.convert import (
    body_to_msg,
    extras_to_msg,
    job_to_msg,
    result_fields,
    result_to_msg,
    rules_to_msg,
    run_to_msg,
    stats_to_msg,
    task_to_msg,
    unstable_of,
    unstable_to_msg,
)
from vsr_msgs_py.heartbeats import Servers
from vsr_msgs_py.logfile import FileLogger
from vsr_msgs_py.spin import run
from vsr_msgs_py.trust import Trust
from vsr_sim.serving.workers import Workers
from vsr_sim.tasks import make_task

ROS_OWN = {"use_sim_time", "start_type_description_service"}      # every rclpy node has them
ACK_TIMEOUT = 1.0            # seconds the finished manager waits for subscribers to take its last messages
TICK_PERIOD = 1.0            # seconds between looks at the learners heard and the replies not come
MATCH_PERIOD = 0.2           # seconds between looks at the action servers of learners that joined
STATUS_PERIOD = 1.0          # seconds between statuses (one goes out at each finished job too)
ENDED = {GoalStatus.STATUS_SUCCEEDED, GoalStatus.STATUS_ABORTED, GoalStatus.STATUS_CANCELED}


def resume_log(bag: str, given: dict) -> RunLog:
    """The run to resume from its bag; ValueError if settings are given besides it."""
    clash = sorted(set(given) & {f.name for f in dataclasses.fields(RunConfig)})
    if clash:
        raise ValueError(f"a resumed run takes its settings from its bag; do not set {', '.join(clash)}")
    return read_run(Path(bag), given.get("run_id") or None, results="resume")


class Manager(Node):
    """The manager of one run. As a process (vsr-manager) it takes its settings from the
    command line and shuts its context down when the run ends; hosted in a process of
    many runs (vsr-campaign) it is given its name, settings (`parameters`), the file its
    log lines go to too, `on_end`, called with the exit code when the run ends, and the
    log of the bag it resumes (read with results="resume"), which it then does not read."""

    def __init__(self, options, name: str = "manager", parameters: tuple[Parameter, ...] = (), log_file=None,
                 on_end: Callable[[int], None] | None = None, resumed: RunLog | None = None):
        self.file_logger, self.gone = None, False
        super().__init__(name, parameter_overrides=list(parameters),
                         automatically_declare_parameters_from_overrides=True)
        self.file_logger = FileLogger(super().get_logger(), log_file) if log_file else None
        self.on_end = on_end or self.exit_process
        given = {name: p.value for name, p in self.get_parameters_by_prefix("").items()}
        values = settings({name: value for name, value in given.items() if name not in ROS_OWN})
        self.log = resumed or (resume_log(values["resume"], given) if values["resume"] else None)
        if self.log:
            values |= self.log.config.as_dict() | {"run_id": self.log.run}
        for name, value in values.items():
            if not self.has_parameter(name):
                self.declare_parameter(name, value)
        self.config = config_of(values)
        self.out = Path(values["out"])
        self.run_id = values["run_id"] or uuid.uuid4().hex
        self.replayed = 0                      # jobs taken from the bag of a resumed run
        # Generations before it are replayed silently from the bag: no one inherits from them.
        self.silent_below = self.log.last_complete() if self.log else 0
        if self.log and not self.log.flagged:    # a bag of before /vsr/unstable: see `recorded`
            self.silent_below = max(self.silent_below - 1, 0)
        self.trust = Trust(self, options.key)
        self.create_publisher(Run, topics.RUN, topics.RUN_QOS).publish(
            self.trust.sign(run_to_msg(self.run_id, self.config)))
        self.create_publisher(RunExtras, topics.RUN_EXTRAS, topics.RUN_QOS).publish(
            self.trust.sign(extras_to_msg(self.run_id, self.config)))
        self.create_publisher(RunRules, topics.RUN_RULES, topics.RUN_QOS).publish(
            self.trust.sign(rules_to_msg(self.run_id, self.config)))
        self.stats_pub = self.create_publisher(GenerationStats, topics.GENERATION_STATS, topics.GENERATION_STATS_QOS)
        self.generation_pub = self.create_publisher(Generation, topics.GENERATION, topics.GENERATION_QOS)
        # Every result of the two generations kept is latched: an archive or recorder that
        # starts again (or late) gets them all.
        results_qos = topics.latched(max(topics.RESULTS_QOS.depth, 2 * self.config.pop))
        self.result_pub = self.create_publisher(ResultMsg, topics.RESULTS, results_qos)
        self.unstable_pub = self.create_publisher(UnstableEpisodes, topics.UNSTABLE, results_qos)
        self.status_pub = self.create_publisher(RunStatus, topics.STATUS, topics.STATUS_QOS)
        self.lock = threading.Lock()              # the dispatcher's, taken by the executor and the evolution
        self.status_lock = threading.Lock()       # status goes out from two threads, the newest last
        self.dispatcher = Dispatcher(self.config.seed, values["verify"])
        self.learners: dict = {}               # learner action name -> ActionClient
        self.done = threading.Event()             # the generation is learned, or the run failed
        self.failure: str | None = None
        self.exit_code = 0
        self.started = time.monotonic()
        self.jobs_done, self.episodes = 0, 0
        # Samples done in the jobs still learning, from the learners' feedback: for the
        # progress only (feedback is not signed), so each counts at most evals.
        self.learning: dict[tuple[int, int], int] = {}
        self.first_offer: float | None = None     # when this session's first job went out, for the ETA
        self.stats, self.q_star = None, math.nan
        self.dimension = make_task(self.config.task, self.config.distance_inputs_always, offset=(0, 0)).parameter_count
        self.workers = Workers(self, self.trust, None) if values["verify"] > 0 else None
        self.verified, self.learned_episodes = 0, 0      # episodes of verification, of learning here
        self.heard = Servers(self, self.trust, topics.LEARNERS, on_new=self.tick)
        self.begun = self.create_guard_condition(self.tick)    # a generation begins: its jobs go out at once
        self.create_timer(TICK_PERIOD, self.tick)
        self.create_timer(STATUS_PERIOD, self.publish_status)
        self.matching = self.create_timer(MATCH_PERIOD, self.tick)   # runs while a learner's server is unmatched
        threading.Thread(target=self.evolve, daemon=True).start()

    # The evolution, in its own thread: it blocks in `evaluate` until a generation is learned.
    def evolve(self) -> None:
        try:
            result = evolve(self.config, self.evaluate, self.report)
            self.out.mkdir(parents=True, exist_ok=True)
            write_generations(self.out / GENERATIONS, result.generations)
            write_result(self.out / RESULT, result)
            with open(self.out / RUN_LOG, "a") as log:
                log.write(f"manager on {platform.node()}: finished in {time.monotonic() - self.started:.1f} s; "
                          f"verified {self.verified} results again ({self.verified} episodes, "
                          f"{1000 * self.verified / max(self.learned_episodes, 1):.1f} per 1000 learned)\n")
            self.get_logger().info(f"run finished: q* = {result.q_star:.3f}; results in {self.out}")
        except Exception as error:              # the run cannot go on: say why and exit non-zero
            self.get_logger().error(f"run failed: {error}")
            self.exit_code = 1
        self.on_end(self.exit_code)

    def exit_process(self, code: int) -> None:
        """End a manager process, once its subscribers (a recorder of its own) have its last
        messages or ACK_TIMEOUT has passed. A hosted manager does not wait: the wait holds
        the GIL, which would stop every run of its process, and its runner waits for the
        run's recorder itself."""
        for publisher in (self.result_pub, self.stats_pub, self.status_pub):   # the recorder waits for all three
            publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))
        self.context.try_shutdown()

    def get_logger(self):
        return self.file_logger or super().get_logger()

    def destroy_node(self) -> None:
        self.gone = True                       # answers that come after are not ours to take
        self.heard.close()
        super().destroy_node()

    def evaluate(self, jobs):
        generation = jobs[0].generation
        recorded = self.recorded(jobs)
        self.count(recorded.values(), replayed=True)
        if generation < self.silent_below:
            return list(recorded.values())
        self.generation_pub.publish(self.trust.sign(Generation(
            run=self.run_id, generation=generation, bodies=[body_to_msg(j.body) for j in jobs],
            parents=[-1 if j.parent is None else j.parent for j in jobs])))
        for key, result in recorded.items():                  # the archive needs them again
            self.result_pub.publish(self.trust.sign(result_to_msg(result, self.run_id, self.log.teachers[key])))
            if result.unstable is not None:
                self.unstable_pub.publish(self.trust.sign(unstable_to_msg(result, self.run_id)))
        with self.lock:
            self.dispatcher.begin(jobs, recorded)
            self.done.clear()
            if self.dispatcher.complete():
                self.done.set()
        self.begun.trigger()
        self.done.wait()
        if self.failure:
            raise RuntimeError(self.failure)
        return self.dispatcher.learned()

    def recorded(self, jobs) -> dict:
        """The results the bag of a resumed run holds for these jobs, after checking that
        its generation has their bodies (else the bag is of another run)."""
        if self.log is None:
            return {}
        generation = jobs[0].generation
        bodies = self.log.bodies.get(generation)
        if bodies is not None and not all(np.array_equal(b, j.body) for b, j in zip(bodies, jobs)):
            raise RuntimeError(f"generation {generation} of the bag has other bodies than this run's settings "
                               f"and seed give")
        if not self.log.flagged and generation == self.config.gens - 1:
            return {}       # a bag of before /vsr/unstable: the last generation is learned again (the same
                            # results) for the flags the recorder awaits; its teachers' generation goes out again
        return {(j.generation, j.robot): self.log.results[j.generation, j.robot] for j in jobs
                if (j.generation, j.robot) in self.log.results}

    def count(self, results, replayed=False) -> None:
        with self.status_lock:                 # a status is never of a half-counted result
            for result in results:
                self.learning.pop((result.generation, result.robot), None)
                self.jobs_done += 1
                self.episodes += len(result.q)
                self.replayed += replayed
                self.learned_episodes += 0 if replayed else len(result.q)

    def report(self, stats) -> None:
        """The figures of a finished generation, after the status (a resumed run publishes
        again those its bag holds: a reader counts a copy once)."""
        self.stats = stats
        self.q_star = stats.best_q if math.isnan(self.q_star) else max(self.q_star, stats.best_q)
        self.publish_status()
        if self.log and stats.generation in self.log.stats and self.log.stats[stats.generation] != stats:
            raise RuntimeError(f"generation {stats.generation} does not give the figures the bag holds")
        self.stats_pub.publish(self.trust.sign(stats_to_msg(self.run_id, stats)))

    # Calls into the dispatcher, in the executor (the caller of each helper holds the lock).
    def tick(self) -> None:
        alive, restarted = self.heard.alive(), self.heard.restarted()
        with self.lock:
            for change in self.dispatcher.heard(alive, restarted):
                self.changed(change)
            for name, job in self.dispatcher.unanswered():
                self.get_logger().warning(f"learner {name} did not answer the offer of robot {job.robot} of "
                                          f"generation {job.generation} in {OFFER_TIMEOUT:g} s; it goes out again")
            self.ask_again()
            self.hand_out()
            if self.dispatcher.unmatched():
                self.matching.reset()
            else:
                self.matching.cancel()

    def ask_again(self) -> None:
        """Ask again for the results of jobs whose learners ended them RESULT_RETRY ago."""
        for name, job, handle in self.dispatcher.overdue(lambda handle: handle.status in ENDED):
            self.get_logger().warning(f"the result of robot {job.robot} of generation {job.generation} from "
                                      f"learner {name} did not come; asked for again")
            self.ask_result(name, job, handle)

    def ask_result(self, name: str, job, handle) -> None:
        handle.get_result_async().add_done_callback(lambda f, n=name, j=job: self.on_result(n, j, f))

    def changed(self, change: Change) -> None:
        """Make the action client of a learner that joined, or end that of one dropped, and say so."""
        if change.lost is None:
            self.learners[change.learner] = ActionClient(self, Learn, change.learner, **topics.ACTION_QOS)
            self.get_logger().info(f"learner {change.learner} joined")
        else:
            self.learners.pop(change.learner).destroy()
            self.get_logger().warning(f"learner {change.learner} {change.why}; {change.lost} of its jobs go to others")

    def hand_out(self) -> None:
        """Send the dispatcher's offers."""
        for name, job in self.dispatcher.offers(lambda n: self.learners[n].server_is_ready()):
            goal = Learn.Goal(job=self.trust.sign(job_to_msg(job, self.run_id)))
            self.first_offer = self.first_offer or time.monotonic()
            sent = self.learners[name].send_goal_async(
                goal, lambda feedback, n=name, j=job: self.on_feedback(n, j, feedback))
            sent.add_done_callback(lambda future, n=name, j=job: self.on_goal(n, j, future))

    def on_goal(self, name: str, job, future) -> None:
        if self.gone:
            return
        handle = future.result()
        accepted = handle is not None and handle.accepted
        with self.lock:
            self.dispatcher.answered(name, job, accepted, handle)
            if accepted:
                self.ask_result(name, job, handle)
            self.hand_out()                              # its next offer, or another learner's

    def on_feedback(self, name: str, job, feedback) -> None:
        """The samples a learner has done of a job it holds (a job counted, or taken from it, no longer counts)."""
        with self.lock, self.status_lock:
            if self.dispatcher.wanted(name, job):
                self.learning[job.generation, job.robot] = min(feedback.feedback.samples_done, self.config.evals)

    def on_result(self, name: str, job, future) -> None:
        if self.gone:
            return
        answer = future.result()
        with self.lock:
            self.dispatcher.ended(name, job)
            if not self.dispatcher.wanted(name, job):
                self.hand_out()                          # a result that came twice, or from a liar: its
                return                                   # learner has a slot again
            msg = answer.result.result if answer is not None else None
            try:
                if msg is None or not msg.samples:
                    raise ValueError(answer.result.message if answer else "no answer")
                unstable = answer.result.unstable
                if not (self.trust.signed(msg, f"a result of learner {name}")
                        and self.trust.signed(unstable, f"the unstable episodes of learner {name}")):
                    raise ValueError("its result is not signed with the deployment key")
                result = LearningResult(**result_fields(msg, self.config.evals, self.dimension),
                                        unstable=unstable_of(unstable, self.config.evals))
                answers = (self.run_id, job.generation, job.robot)
                if (msg.run, msg.generation, msg.robot) != answers \
                        or (unstable.run, unstable.generation, unstable.robot) != answers:
                    raise ValueError(f"a result of robot {result.robot} of generation {result.generation} of run "
                                     f"{msg.run!r} does not answer the job")
            except ValueError as error:
                self.again(name, job, str(error))
                return
            if self.dispatcher.to_verify(job):
                self.check(name, job, result, msg)
                return
            self.accept(result, msg)
        self.publish_status()

    def again(self, name: str, job, why: str) -> None:
        """A job that came back unlearned goes out again, or fails the run after MAX_TRIES."""
        said = f"learner {name} did not learn robot {job.robot} of generation {job.generation}: {why}"
        if not self.dispatcher.again(job):
            self.failure = f"{said} (the {MAX_TRIES}th time for this robot)"
            self.done.set()
            return
        self.trust.reject(f"{said}; it goes out again")
        self.hand_out()

    def accept(self, result, msg) -> None:
        """Keep a learned robot and publish it."""
        self.dispatcher.accept(result)
        self.result_pub.publish(msg)
        self.unstable_pub.publish(self.trust.sign(unstable_to_msg(result, self.run_id)))
        self.count([result])
        self.hand_out()
        if self.dispatcher.complete():
            self.done.set()

    def check(self, name: str, job, result, msg) -> None:
        """Have a worker evaluate the result's best sample again; accept it on the same q."""
        best = int(np.argmax(result.q))
        request = EvaluateEpisode.Request(body=body_to_msg(job.body), task=task_to_msg(episode_task(job, best)),
                                          parameters=result.X[best])
        self.workers.evaluate(request).add_done_callback(
            lambda future: self.on_checked(name, job, result, msg, best, future))

    def on_checked(self, name: str, job, result, msg, best: int, future) -> None:
        if self.gone:
            return
        with self.lock:
            if not self.dispatcher.check_wanted(name, job):
                self.hand_out()                          # a job of a learner caught meanwhile goes out again
                return
            if future.exception():                       # the worker refused: another one tries
                self.trust.reject(f"a worker could not check a result: {future.exception()}")
                self.check(name, job, result, msg)
                return
            self.verified += 1
            q, _ = future.result()
            if agrees(result.q[best], q):
                self.accept(result, msg)
            else:
                self.get_logger().error(
                    f"learner {name} gave q {result.q[best]!r} to sample {best} of robot {job.robot} of generation "
                    f"{job.generation}; evaluated again it is {q!r}: result rejected, and the learner gets no more "
                    f"jobs")
                change = self.dispatcher.distrust(name, job)
                if change:
                    self.changed(change)
                self.hand_out()
        self.publish_status()

    def publish_status(self) -> None:
        """The run's progress; its ETA is the episodes left at the rate of this session's
        learning since its first job went out (a resumed run's replayed ones excluded)."""
        with self.status_lock:
            total = self.config.pop * self.config.gens
            now = time.monotonic()
            learning = sum(self.learning.values())
            learned = self.learned_episodes + learning
            left = total * self.config.evals - self.episodes - learning
            stats = self.stats
            self.status_pub.publish(self.trust.sign(RunStatus(
                run=self.run_id, generation=self.jobs_done // self.config.pop, generations=self.config.gens,
                jobs_done=self.jobs_done, jobs_total=total,
                best_q=stats.best_q if stats else math.nan, median_q=stats.median_q if stats else math.nan,
                q_star=self.q_star, episodes=self.episodes + learning, elapsed=now - self.started,
                eta=(now - self.first_offer) / learned * left if learned and self.first_offer else math.nan)))

def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="vsr-manager", description="Population manager: runs the GA and hands learning jobs to the "
                                        "learners. Settings are ROS parameters: --ros-args -p task:=carry "
                                        "-p pop:=20 ... or --ros-args --params-file run.yaml.")
    return run(parser, Manager, argv)
