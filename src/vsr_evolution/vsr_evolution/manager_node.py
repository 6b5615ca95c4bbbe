"""vsr-manager: the population-manager node. It runs the core's evolution loop and
hands each generation's learning jobs to the learners it hears on /vsr/heartbeats/learners.

Settings are ROS parameters named like RunConfig's fields (task, strategy, pop, gens,
evals, n0, seed, ...) plus `out`, the folder of generations.csv, result.json and
run.log (the same files as vsr-evolve's). Each generation's bodies go out on
/vsr/generation, each accepted result on /vsr/results (the archive stores them), the
progress on /vsr/status. A job goes to a learner with a free slot (a full learner
rejects it); the jobs of a learner that falls silent are handed out again, and a
result that comes twice counts once. The node exits when the run is done.
"""
import argparse
import dataclasses
import math
import platform
import threading
import time
from pathlib import Path

from rclpy.action import ActionClient
from rclpy.node import Node

from vsr_evolution.records import write_generations, write_result
from vsr_evolution.run import RunConfig, evolve
from vsr_learner.job import LearningResult
from vsr_msgs.action import Learn
from vsr_msgs.msg import Generation, LearningResult as ResultMsg, RunStatus
from vsr_msgs_py import topics
from vsr_msgs_py.convert import body_to_msg, job_to_msg, result_fields
from vsr_msgs_py.heartbeats import Servers
from vsr_msgs_py.spin import run

class Manager(Node):
    def __init__(self, options):
        super().__init__("manager")
        for field in dataclasses.fields(RunConfig):
            self.declare_parameter(field.name, field.default)
        self.declare_parameter("out", "runs/manager")
        self.config = RunConfig(**{f.name: self.get_parameter(f.name).value for f in dataclasses.fields(RunConfig)})
        self.out = Path(self.get_parameter("out").value)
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
        self.heard = Servers(self, topics.LEARNERS)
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
        self.context.try_shutdown()

    def evaluate(self, jobs):
        self.generation_pub.publish(Generation(
            generation=jobs[0].generation, bodies=[body_to_msg(j.body) for j in jobs],
            parents=[-1 if j.parent is None else j.parent for j in jobs]))
        with self.lock:
            self.generation = jobs[0].generation
            self.results = {}
            self.todo = list(jobs)
            self.done.clear()
        self.done.wait()
        if self.failure:
            raise RuntimeError(self.failure)
        return list(self.results.values())

    def report(self, stats) -> None:
        self.stats = stats
        self.q_star = stats.best_q if math.isnan(self.q_star) else max(self.q_star, stats.best_q)
        self.publish_status()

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
            self.learners[name].send_goal_async(Learn.Goal(job=job_to_msg(job))).add_done_callback(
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
                if (result.generation, result.robot) != key or len(result.q) != self.config.evals:
                    raise ValueError(f"result of robot {result.robot} of generation {result.generation} "
                                     f"with {len(result.q)} samples does not answer the job")
            except ValueError as error:
                self.failure = f"learner {name} failed robot {job.robot} of generation {job.generation}: {error}"
                self.done.set()
                return
            self.results[key] = result
            self.result_pub.publish(answer.result.result)
            self.jobs_done += 1
            self.episodes += len(result.q)
            self.hand_out()
            if len(self.results) == self.config.pop:
                self.done.set()
        self.publish_status()

    def publish_status(self) -> None:
        total = self.config.pop * self.config.gens
        elapsed = time.monotonic() - self.started
        stats = self.stats
        self.status_pub.publish(RunStatus(
            generation=self.jobs_done // self.config.pop, generations=self.config.gens,
            jobs_done=self.jobs_done, jobs_total=total,
            best_q=stats.best_q if stats else math.nan, median_q=stats.median_q if stats else math.nan,
            q_star=self.q_star,
            episodes=self.episodes, elapsed=elapsed,
            eta=elapsed / self.jobs_done * (total - self.jobs_done) if self.jobs_done else math.nan))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="vsr-manager", description="Population manager: runs the GA and hands learning jobs to the "
                                        "learners. Settings are ROS parameters: --ros-args -p task:=carry "
                                        "-p pop:=20 ... or --ros-args --params-file run.yaml.")
    return run(parser, Manager, argv)
