"""vsr-manager: the population-manager node. It runs the core's evolution loop and
hands each generation's learning jobs to the learners it hears on /vsr/heartbeats/learners.

Settings are ROS parameters named like RunConfig's fields (task, strategy, pop, gens,
evals, n0, seed, ...) plus `out`, the folder of generations.csv, result.json and
run.log (the same files as vsr-evolve's), `run_id` (default: a new random UUID), and
`resume`: the bag of a run that was stopped, whose settings, run id and learned robots
it takes and goes on from (the files at the end are those of an uninterrupted run).
The run and its settings go out on /vsr/run, each generation's bodies on
/vsr/generation, each accepted result on /vsr/results (the archive stores them), each
finished generation's figures on /vsr/generation_stats, the progress on /vsr/status;
all carry the run id, so runs that share a ROS domain do not mix. A job goes to a
learner with a free slot (a full learner rejects it); the jobs of a learner that falls
silent are handed out again, and a result that comes twice counts once. The node exits
when the run is done, once every subscriber (the recorder) has its last messages.
"""
import argparse
import dataclasses
import math
import platform
import threading
import time
import uuid
from pathlib import Path

import numpy as np
from rclpy.action import ActionClient
from rclpy.duration import Duration
from rclpy.node import Node

from vsr_evolution.records import write_generations, write_result
from vsr_evolution.run import RunConfig, evolve
from vsr_evolution.runlog import RunLog, read_run
from vsr_evolution.settings import config_of, settings
from vsr_learner.job import LearningResult
from vsr_msgs.action import Learn
from vsr_msgs.msg import Generation, GenerationStats, LearningResult as ResultMsg, Run, RunStatus
from vsr_msgs_py import topics
from vsr_msgs_py.convert import body_to_msg, job_to_msg, result_fields, result_to_msg, run_to_msg, stats_to_msg
from vsr_msgs_py.heartbeats import Servers
from vsr_msgs_py.spin import run

ROS_OWN = {"use_sim_time", "start_type_description_service"}      # every rclpy node has them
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
        self.create_publisher(Run, topics.RUN, topics.RUN_QOS).publish(run_to_msg(self.run_id, self.config))
        self.stats_pub = self.create_publisher(GenerationStats, topics.GENERATION_STATS, topics.GENERATION_STATS_QOS)
        self.generation_pub = self.create_publisher(Generation, topics.GENERATION, topics.GENERATION_QOS)
        self.result_pub = self.create_publisher(ResultMsg, topics.RESULTS, topics.RESULTS_QOS)
        self.status_pub = self.create_publisher(RunStatus, topics.STATUS, topics.STATUS_QOS)
        self.lock = threading.Lock()
        self.todo: list = []                   # jobs not handed out
        self.held: dict = {}                   # learner action name -> {(generation, robot): job}
        self.learners: dict = {}               # learner action name -> ActionClient
        self.full: set = set()                 # learners that rejected a job since the last tick
        self.results: dict = {}
        self.done = threading.Event()
        self.failure: str | None = None
        self.exit_code = 0
        self.started = time.monotonic()
        self.generation, self.jobs_done, self.episodes = -1, 0, 0
        self.stats, self.q_star = None, math.nan
        self.heard = Servers(self, topics.LEARNERS, on_new=self.tick)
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
                log.write(f"manager on {platform.node()}: finished in {time.monotonic() - self.started:.1f} s\n")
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
        self.generation_pub.publish(Generation(
            run=self.run_id, generation=generation, bodies=[body_to_msg(j.body) for j in jobs],
            parents=[-1 if j.parent is None else j.parent for j in jobs]))
        for key, result in recorded.items():                  # the archive needs them again
            self.result_pub.publish(result_to_msg(result, self.run_id, self.log.teachers[key]))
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

    def report(self, stats) -> None:
        """The figures of a finished generation, after the status (a resumed run publishes
        again those its bag holds: a reader counts a copy once)."""
        self.stats = stats
        self.q_star = stats.best_q if math.isnan(self.q_star) else max(self.q_star, stats.best_q)
        self.publish_status()
        if self.log and stats.generation in self.log.stats and self.log.stats[stats.generation] != stats:
            raise RuntimeError(f"generation {stats.generation} does not give the figures the bag holds")
        self.stats_pub.publish(stats_to_msg(self.run_id, stats))

    # The dispatcher, in the executor.
    def tick(self) -> None:
        names = self.heard.alive()
        with self.lock:
            for name in names - set(self.learners):
                self.learners[name] = ActionClient(self, Learn, name, **topics.ACTION_QOS)
                self.held[name] = {}
                self.get_logger().info(f"learner {name} joined")
            for name in set(self.learners) - names:
                lost = self.held.pop(name)
                self.todo.extend(job for key, job in lost.items() if key not in self.results)
                self.learners.pop(name).destroy()
                self.get_logger().warning(f"learner {name} fell silent; {len(lost)} of its jobs go to others")
            self.full.clear()
            self.hand_out()

    def hand_out(self) -> None:
        """Offer the next jobs to the learners, the least loaded first (caller holds the lock)."""
        while self.todo:
            free = [n for n in self.learners if n not in self.full and self.learners[n].server_is_ready()]
            if not free:
                return
            name = min(free, key=lambda n: len(self.held[n]))
            job = self.todo.pop(0)
            self.held[name][(job.generation, job.robot)] = job
            self.learners[name].send_goal_async(Learn.Goal(job=job_to_msg(job, self.run_id))).add_done_callback(
                lambda future, n=name, j=job: self.on_goal(n, j, future))

    def on_goal(self, name: str, job, future) -> None:
        handle = future.result()
        with self.lock:
            if handle is None or not handle.accepted:
                self.held.get(name, {}).pop((job.generation, job.robot), None)
                self.todo.insert(0, job)
                self.full.add(name)
                return
        handle.get_result_async().add_done_callback(lambda f, n=name, j=job: self.on_result(n, j, f))

    def on_result(self, name: str, job, future) -> None:
        answer = future.result()
        key = (job.generation, job.robot)
        with self.lock:
            self.held.get(name, {}).pop(key, None)
            if key in self.results or job.generation != self.generation:
                return                                   # a result that came twice
            try:
                if answer is None or not answer.result.result.samples:
                    raise ValueError(answer.result.message if answer else "no answer")
                result = LearningResult(**result_fields(answer.result.result))
                if answer.result.result.run != self.run_id:
                    raise ValueError(f"result of run {answer.result.result.run!r} answers a job of this run")
                if (result.generation, result.robot) != key or len(result.q) != self.config.evals:
                    raise ValueError(f"result of robot {result.robot} of generation {result.generation} "
                                     f"with {len(result.q)} samples does not answer the job")
            except ValueError as error:
                self.failure = f"learner {name} failed robot {job.robot} of generation {job.generation}: {error}"
                self.done.set()
                return
            self.results[key] = result
            self.result_pub.publish(answer.result.result)
            self.count([result])
            self.hand_out()
            if len(self.results) == self.config.pop:
                self.done.set()
        self.publish_status()

    def publish_status(self) -> None:
        total = self.config.pop * self.config.gens
        elapsed = time.monotonic() - self.started
        learned = self.jobs_done - self.replayed
        stats = self.stats
        self.status_pub.publish(RunStatus(
            run=self.run_id, generation=self.jobs_done // self.config.pop, generations=self.config.gens,
            jobs_done=self.jobs_done, jobs_total=total,
            best_q=stats.best_q if stats else math.nan, median_q=stats.median_q if stats else math.nan,
            q_star=self.q_star,
            episodes=self.episodes, elapsed=elapsed,
            eta=elapsed / learned * (total - self.jobs_done) if learned else math.nan))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="vsr-manager", description="Population manager: runs the GA and hands learning jobs to the "
                                        "learners. Settings are ROS parameters: --ros-args -p task:=carry "
                                        "-p pop:=20 ... or --ros-args --params-file run.yaml.")
    return run(parser, Manager, argv)
