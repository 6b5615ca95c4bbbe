"""vsr-manager: the population-manager node. It runs the core's evolution loop and
hands each generation's learning jobs to the learners it hears on /vsr/heartbeats/learners.

Settings are ROS parameters named like RunConfig's fields (task, strategy, pop, gens,
evals, n0, seed, ...) plus `out`, the folder of generations.csv, result.json and
run.log (the same files as vsr-evolve's), `run_id` (default: a new random UUID), and
`resume`: the bag of a run that was stopped, whose settings, run id and learned robots
it takes and goes on from (the files at the end are those of an uninterrupted run).
The run and its settings go out on /vsr/run and /vsr/run_extras, each generation's bodies on
/vsr/generation, each accepted result on /vsr/results (the archive stores them), each
finished generation's figures on /vsr/generation_stats, the progress on /vsr/status;
all carry the run id, so runs that share a ROS domain do not mix. A job goes to a
learner with a free slot (a full learner rejects it); the jobs of a learner that falls
silent are handed out again, and a result that comes twice counts once. A job that comes
back without a result (aborted, unsigned, malformed) is handed out again, up to
MAX_TRIES times. Everything it
publishes and sends is signed with the deployment key, and it takes only signed
heartbeats and results (an unsigned result is logged and its job handed out again).
Trust but verify: with `verify` = F, the best sample of a fraction F of the results
(chosen by the run seed) is evaluated again by a worker before the result is accepted;
a q that differs in any bit rejects the result, and its learner gets no more jobs.
The node exits when the run is done, once every subscriber (the recorder) has its last
messages.
"""
import argparse
import dataclasses
import math
import platform
import struct
import threading
import time
import uuid
from pathlib import Path

import numpy as np
from rclpy.action import ActionClient
from rclpy.duration import Duration
from rclpy.node import Node

from vsr_evolution.core.records import write_generations, write_result
from vsr_evolution.core.run import RunConfig, evolve
from vsr_evolution.core.runlog import RunLog, read_run
from vsr_evolution.core.settings import config_of, settings
from vsr_learner.job import LearningResult, episode_task
from vsr_learner.learner_node import Workers
from vsr_msgs.action import Learn
from vsr_msgs.msg import Generation, GenerationStats, LearningResult as ResultMsg, Run, RunExtras, RunStatus
from vsr_msgs.srv import EvaluateEpisode
from vsr_msgs_py import topics
from vsr_msgs_py.convert import (body_to_msg, extras_to_msg, job_to_msg, result_fields, result_to_msg, run_to_msg,
                                 stats_to_msg, task_to_msg)
from vsr_msgs_py.heartbeats import Servers
from vsr_msgs_py.spin import run
from vsr_msgs_py.trust import Trust
from vsr_sim.seeding import stream
from vsr_sim.tasks import make_task

ROS_OWN = {"use_sim_time", "start_type_description_service"}      # every rclpy node has them
MAX_TRIES = 5                # times a job may come back without a result before the run fails
FULL_RETRY = 5.0             # seconds after which a learner is offered jobs again though it rejected one
                             # and none of its jobs ended since, or its last offer is not answered
ACK_TIMEOUT = 1.0            # seconds the finished manager waits for subscribers to take its last messages


def resumed(bag: str, given: dict) -> RunLog:
    """The run to resume from its bag; ValueError if settings are given besides it."""
    clash = sorted(set(given) & {f.name for f in dataclasses.fields(RunConfig)})
    if clash:
        raise ValueError(f"a resumed run takes its settings from its bag; do not set {', '.join(clash)}")
    return read_run(Path(bag), given.get("run_id") or None, results="resume")


class Manager(Node):
    def __init__(self, options):
        super().__init__("manager", automatically_declare_parameters_from_overrides=True)
        given = {name: p.value for name, p in self.get_parameters_by_prefix("").items()}
        values = settings({name: value for name, value in given.items() if name not in ROS_OWN})
        self.log = resumed(values["resume"], given) if values["resume"] else None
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
        self.trust = Trust(self, options.key)
        self.create_publisher(Run, topics.RUN, topics.RUN_QOS).publish(
            self.trust.sign(run_to_msg(self.run_id, self.config)))
        self.create_publisher(RunExtras, topics.RUN_EXTRAS, topics.RUN_QOS).publish(
            self.trust.sign(extras_to_msg(self.run_id, self.config)))
        self.stats_pub = self.create_publisher(GenerationStats, topics.GENERATION_STATS, topics.GENERATION_STATS_QOS)
        self.generation_pub = self.create_publisher(Generation, topics.GENERATION, topics.GENERATION_QOS)
        # Every result of the two generations kept is latched: an archive or recorder that
        # starts again (or late) gets them all.
        self.result_pub = self.create_publisher(ResultMsg, topics.RESULTS,
                                                topics.latched(max(topics.RESULTS_QOS.depth, 2 * self.config.pop)))
        self.status_pub = self.create_publisher(RunStatus, topics.STATUS, topics.STATUS_QOS)
        self.lock = threading.Lock()
        self.status_lock = threading.Lock()       # status goes out from two threads, the newest last
        self.todo: list = []                   # jobs not handed out
        self.held: dict = {}                   # learner action name -> {(generation, robot): job}
        self.learners: dict = {}               # learner action name -> ActionClient
        self.full: dict = {}                   # learners that rejected a job -> when (until one of theirs ends)
        self.offered: dict = {}                # learners with an offer not answered yet (one at a time) -> when
        self.ready: set = set()                # learners whose action server was matched once
        self.results: dict = {}
        self.done = threading.Event()
        self.failure: str | None = None
        self.exit_code = 0
        self.started = time.monotonic()
        self.generation, self.jobs_done, self.episodes = -1, 0, 0
        self.stats, self.q_star = None, math.nan
        self.dimension = make_task(self.config.task, self.config.distance_inputs_always, offset=(0, 0)).parameter_count
        self.verify = values["verify"]               # the fraction of results evaluated again
        self.workers = Workers(self, self.trust, None) if self.verify > 0 else None
        self.verified, self.learned_episodes = 0, 0      # episodes of verification, of learning here
        self.distrusted: set[str] = set()            # learners caught with a wrong q
        self.tries: dict[tuple, int] = {}            # (generation, robot) -> times it came back unlearned
        self.heard = Servers(self, self.trust, topics.LEARNERS, on_new=self.tick)
        self.create_timer(0.2, self.tick)
        threading.Thread(target=self.evolve, daemon=True).start()

    # The evolution, in its own thread: it blocks in `evaluate` until a generation is learned.
    def evolve(self) -> None:
        try:
            result = evolve(self.config, self.evaluate, self.report)
            self.out.mkdir(parents=True, exist_ok=True)
            write_generations(self.out / "generations.csv", result.generations)
            write_result(self.out / "result.json", result)
            with open(self.out / "run.log", "a") as log:
                log.write(f"manager on {platform.node()}: finished in {time.monotonic() - self.started:.1f} s; "
                          f"verified {self.verified} results again ({self.verified} episodes, "
                          f"{1000 * self.verified / max(self.learned_episodes, 1):.1f} per 1000 learned)\n")
            self.get_logger().info(f"run finished: q* = {result.q_star:.3f}; results in {self.out}")
        except Exception as error:              # the run cannot go on: say why and exit non-zero
            self.get_logger().error(f"run failed: {error}")
            self.exit_code = 1
        for publisher in (self.result_pub, self.stats_pub, self.status_pub):   # the recorder waits for all three
            publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))
        self.context.try_shutdown()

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
        with self.lock:
            self.generation = generation
            self.results = dict(recorded)
            self.todo = [job for job in jobs if (job.generation, job.robot) not in recorded]
            self.done.clear()
            if not self.todo:
                self.done.set()
        self.done.wait()
        if self.failure:
            raise RuntimeError(self.failure)
        return list(self.results.values())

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
        return {(j.generation, j.robot): self.log.results[j.generation, j.robot] for j in jobs
                if (j.generation, j.robot) in self.log.results}

    def count(self, results, replayed=False) -> None:
        for result in results:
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

    # The dispatcher, in the executor.
    def tick(self) -> None:
        names, restarted = self.heard.alive() - self.distrusted, self.heard.restarted()
        with self.lock:
            for name in restarted & set(self.learners):
                self.drop(name, "started again")     # its jobs died with its old process
            for name in names - set(self.learners):
                self.learners[name] = ActionClient(self, Learn, name, **topics.ACTION_QOS)
                self.held[name] = {}
                self.get_logger().info(f"learner {name} joined")
            for name in set(self.learners) - names:
                self.drop(name, "fell silent")
            now = time.monotonic()
            self.full = {name: when for name, when in self.full.items()
                         if self.held.get(name) and now - when < FULL_RETRY}
            self.offered = {name: when for name, when in self.offered.items() if now - when < FULL_RETRY}
            self.hand_out()

    def drop(self, name: str, why: str) -> None:
        """Forget a learner and hand its jobs to others (caller holds the lock)."""
        lost = self.held.pop(name)
        self.full.pop(name, None)
        self.offered.pop(name, None)
        self.ready.discard(name)
        self.todo.extend(job for key, job in lost.items() if key not in self.results)
        self.learners.pop(name).destroy()
        self.get_logger().warning(f"learner {name} {why}; {len(lost)} of its jobs go to others")

    def hand_out(self) -> None:
        """Offer the next jobs to the learners, the least loaded first, one offer at a time
        each, and none to a learner that rejected one until a job of it ends: offers
        to full learners at every tick made more rejections than episodes (bench/scale.py)
        (caller holds the lock)."""
        self.ready |= {n for n in self.learners if n not in self.ready and self.learners[n].server_is_ready()}
        while self.todo:
            free = [n for n in self.learners if n in self.ready and n not in self.full and n not in self.offered]
            if not free:
                return
            name = min(free, key=lambda n: len(self.held[n]))
            job = self.todo.pop(0)
            self.held[name][(job.generation, job.robot)] = job
            self.offered[name] = time.monotonic()
            goal = Learn.Goal(job=self.trust.sign(job_to_msg(job, self.run_id)))
            self.learners[name].send_goal_async(goal).add_done_callback(
                lambda future, n=name, j=job: self.on_goal(n, j, future))

    def on_goal(self, name: str, job, future) -> None:
        handle = future.result()
        accepted = handle is not None and handle.accepted
        with self.lock:
            self.offered.pop(name, None)
            if not accepted:
                self.held.get(name, {}).pop((job.generation, job.robot), None)
                self.todo.insert(0, job)
                self.full[name] = time.monotonic()
            self.hand_out()                              # its next offer, or another learner's
        if accepted:
            handle.get_result_async().add_done_callback(lambda f, n=name, j=job: self.on_result(n, j, f))

    def on_result(self, name: str, job, future) -> None:
        answer = future.result()
        key = (job.generation, job.robot)
        with self.lock:
            self.held.get(name, {}).pop(key, None)
            self.full.pop(name, None)                    # its job ended: it has a slot again
            if key in self.results or job.generation != self.generation or name in self.distrusted:
                return                                   # a result that came twice, or from a liar
            msg = answer.result.result if answer is not None else None
            try:
                if msg is None or not msg.samples:
                    raise ValueError(answer.result.message if answer else "no answer")
                if not self.trust.signed(msg, f"a result of learner {name}"):
                    raise ValueError("its result is not signed with the deployment key")
                result = LearningResult(**result_fields(msg, self.config.evals, self.dimension))
                if msg.run != self.run_id or (result.generation, result.robot) != key:
                    raise ValueError(f"a result of robot {result.robot} of generation {result.generation} of run "
                                     f"{msg.run!r} does not answer the job")
            except ValueError as error:
                self.again(name, job, str(error))
                return
            if self.verify > 0 and stream(self.config.seed, job.generation, job.robot, "verify").random() < self.verify:
                self.check(name, job, result, answer.result.result)
                return
            self.accept(result, answer.result.result)
        self.publish_status()

    def again(self, name: str, job, why: str) -> None:
        """A job that came back unlearned goes out again, or fails the run after MAX_TRIES
        (caller holds the lock)."""
        key = (job.generation, job.robot)
        self.tries[key] = self.tries.get(key, 0) + 1
        said = f"learner {name} did not learn robot {job.robot} of generation {job.generation}: {why}"
        if self.tries[key] >= MAX_TRIES:
            self.failure = f"{said} (the {MAX_TRIES}th time for this robot)"
            self.done.set()
            return
        self.trust.reject(f"{said}; it goes out again")
        self.todo.insert(0, job)
        self.hand_out()

    def accept(self, result, msg) -> None:
        """Keep a learned robot and publish it (caller holds the lock)."""
        self.results[result.generation, result.robot] = result
        self.result_pub.publish(msg)
        self.count([result])
        self.hand_out()
        if len(self.results) == self.config.pop:
            self.done.set()

    def check(self, name: str, job, result, msg) -> None:
        """Have a worker evaluate the result's best sample again; accept it on the same q."""
        best = int(np.argmax(result.q))
        request = EvaluateEpisode.Request(body=body_to_msg(job.body), task=task_to_msg(episode_task(job, best)),
                                          parameters=result.X[best])
        self.workers.evaluate(request).add_done_callback(
            lambda future: self.on_checked(name, job, result, msg, best, future))

    def on_checked(self, name: str, job, result, msg, best: int, future) -> None:
        with self.lock:
            if (result.generation, result.robot) in self.results or job.generation != self.generation:
                return
            if name in self.distrusted:                  # caught meanwhile: its result is not taken
                self.todo.insert(0, job)
                self.hand_out()
                return
            if future.exception():                       # the worker refused: another one tries
                self.trust.reject(f"a worker could not check a result: {future.exception()}")
                self.check(name, job, result, msg)
                return
            self.verified += 1
            q = future.result()
            if struct.pack("<d", q) == struct.pack("<d", result.q[best]):
                self.accept(result, msg)
            else:
                self.get_logger().error(
                    f"learner {name} gave q {result.q[best]!r} to sample {best} of robot {job.robot} of generation "
                    f"{job.generation}; evaluated again it is {q!r}: result rejected, and the learner gets no more "
                    f"jobs")
                self.distrusted.add(name)
                if name in self.learners:
                    self.drop(name, "is not trusted any more")
                self.todo.insert(0, job)
                self.hand_out()
        self.publish_status()

    def publish_status(self) -> None:
        with self.status_lock:
            total = self.config.pop * self.config.gens
            elapsed = time.monotonic() - self.started
            learned = self.jobs_done - self.replayed
            stats = self.stats
            self.status_pub.publish(self.trust.sign(RunStatus(
                run=self.run_id, generation=self.jobs_done // self.config.pop, generations=self.config.gens,
                jobs_done=self.jobs_done, jobs_total=total,
                best_q=stats.best_q if stats else math.nan, median_q=stats.median_q if stats else math.nan,
                q_star=self.q_star,
                episodes=self.episodes, elapsed=elapsed,
                eta=elapsed / learned * (total - self.jobs_done) if learned else math.nan)))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="vsr-manager", description="Population manager: runs the GA and hands learning jobs to the "
                                        "learners. Settings are ROS parameters: --ros-args -p task:=carry "
                                        "-p pop:=20 ... or --ros-args --params-file run.yaml.")
    return run(parser, Manager, argv)
