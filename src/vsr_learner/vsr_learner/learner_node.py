"""vsr-learner: the learner node. It learns bodies by BO, several at once, and has
their episodes evaluated by the simulation workers it hears from.

It serves the action ~/learn (vsr_msgs/action/Learn) with up to `slots` goals at a
time (more are rejected, so the manager offers them elsewhere). Each goal runs the
core's BO (`job_learning`) as a generator: a sample goes to a free worker, its q comes
back, the generator gives the next sample. GP suggestions (seconds each with the
paper's budget) run one at a time on a thread of their own, so the executor goes on with
the other jobs' episodes meanwhile; the other steps cost nothing and run at once.
Heartbeats go from a thread of their own: a busy learner is never taken for gone.
Social learners first fetch L_0 from the sample archive; a request it does not answer
in ARCHIVE_TIMEOUT is sent again (an archive may be restarted), and a job whose teachers
do not come in --patience seconds is aborted (so a job of a run the archive never heard
of frees its slot). Job feedback goes out once per FEEDBACK_PERIOD at most. Workers are
found by their heartbeats; a learner sends each worker one episode at a time, so faster
workers get more, and an episode held by a worker that falls silent is sent again to
another. Goals, answers and heartbeats must be signed
with the deployment key; goals are never cancelled (a cancel could come from anyone,
and the manager never cancels: a job it no longer needs ends as a duplicate).
"""
import argparse
import os
import time
import zlib
from collections import deque
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.task import Future

from vsr_learner.bo import BOSettings, suggests
from vsr_learner.job import LearningJob, LearningResult, episode_task, job_learning
from vsr_learner.strategies import SOCIAL, check_strategy
from vsr_msgs.action import Learn
from vsr_msgs.srv import EvaluateEpisode, GetTeachers
from vsr_msgs_py import topics
from vsr_msgs_py.convert import (body_to_msg, job_fields, parameters_from_msg, result_to_msg,
                                 task_fields, task_to_msg)
from vsr_msgs_py.heartbeats import Servers, send_heartbeats
from vsr_msgs_py.names import unique_name
from vsr_msgs_py.spin import run
from vsr_msgs_py.trust import Trust
from vsr_sim.body import validate
from vsr_sim.tasks import Task

# Test-only: seconds every BO step sleeps first, on the BO thread (a learner whose steps are slow).
STEP_DELAY = float(os.environ.get("VSR_TEST_STEP_DELAY", "0"))
ARCHIVE_RETRY = 0.2          # seconds between asks while the previous generation completes
ARCHIVE_TIMEOUT = 10.0       # seconds an archive request may go unanswered before it is sent again
REFRESH_PERIOD = 0.25        # seconds between looks for workers that joined, left or became ready
FEEDBACK_PERIOD = 1.0        # seconds between a job's feedback messages (one per episode cost the manager
                             # a wake-up per episode: bench/scale.py)


def job_from_msg(msg) -> LearningJob:
    """The core job of a LearningJob message; ValueError naming what is wrong."""
    fields = job_fields(msg)
    check_strategy(fields["strategy"])
    fields["body"] = validate(fields["body"])
    return LearningJob(task=Task(**task_fields(msg.task)),
                       settings=BOSettings(n_final=msg.n_final, n_0=msg.n_0), **fields)


class Workers:
    """The simulation workers heard on /vsr/heartbeats/workers, each with at most one
    episode from us."""

    def __init__(self, node: Node, trust: Trust, group):
        self.node, self.trust, self.group = node, trust, group
        self.heard = Servers(node, trust, topics.WORKERS, group, on_new=self.refresh)
        self.clients: dict = {}            # service name -> client
        self.ready: list = []              # the names of those whose service was matched once
        self.holding: dict = {}            # service name -> (request, future) or None
        self.queue: deque = deque()
        self.turn = zlib.crc32(node.get_name().encode())
        node.create_timer(REFRESH_PERIOD, self.refresh, callback_group=group)

    def evaluate(self, request) -> Future:
        future = Future()
        self.queue.append((self.trust.sign(request), future))
        self.dispatch()
        return future

    def refresh(self) -> None:
        names, restarted = self.heard.alive(), self.heard.restarted()
        for name in set(self.clients) - (names - restarted):    # gone: its episode goes to another
            held = self.holding.pop(name)
            if held is not None and not held[1].done():
                self.queue.appendleft(held)
            self.node.destroy_client(self.clients.pop(name))
            self.ready = [n for n in self.ready if n != name]
            self.node.get_logger().warning(f"worker {name} {'started again' if name in names else 'fell silent'}; "
                                           f"its episode goes to another")
        for name in names - set(self.clients):
            self.clients[name] = self.node.create_client(EvaluateEpisode, name, qos_profile=topics.SERVICE_QOS,
                                                         callback_group=self.group)
            self.holding[name] = None
            self.node.get_logger().info(f"worker {name} joined")
        self.ready = [name for name, client in self.clients.items()     # a graph query: costly, asked once
                      if name in self.ready or client.service_is_ready()]
        self.dispatch()

    def dispatch(self) -> None:
        """Round robin over the free workers from the one after the last served, starting
        where the node's name says: learners that heard the workers in the same order
        would otherwise all crowd the first ones (bench/scale.py)."""
        names = self.ready
        start = self.turn
        for k in range(len(names)):
            if not self.queue:
                return
            name = names[(start + k) % len(names)]
            if self.holding[name] is None:
                item = self.queue.popleft()
                self.holding[name] = item
                self.turn = start + k + 1
                self.clients[name].call_async(item[0]).add_done_callback(
                    lambda call, n=name, i=item: self.done(n, i, call))

    def done(self, name: str, item, call) -> None:
        if self.holding.get(name) is item:
            self.holding[name] = None
        request, future = item
        response = call.result()
        if response is not None and not self.trust.signed(response, f"an answer of worker {name}", request):
            response = None
        if not future.done():
            if response is None:
                self.queue.appendleft(item)
            elif not response.success:
                future.set_exception(ValueError(f"worker {name} rejected an episode: {response.message}"))
            else:
                future.set_result(response.q)
        self.dispatch()


class Learner(Node):
    def __init__(self, options):
        super().__init__(options.name or unique_name("learner"))
        if options.slots < 1 or not options.patience > 0:
            raise ValueError(f"--slots must be >= 1 and --patience > 0, got {options.slots} and {options.patience}")
        self.slots, self.patience = options.slots, options.patience
        self.learning: set[tuple] = set()         # (run, generation, robot) of the jobs it holds
        self.bo = ThreadPoolExecutor(max_workers=1, thread_name_prefix="bo")
        self.wake = self.create_guard_condition(lambda: None)   # a step is done: the executor resumes its job
        self.active = 0
        self.trust = Trust(self, options.key)
        group = ReentrantCallbackGroup()
        self.workers = Workers(self, self.trust, group)
        self.archive = self.create_client(GetTeachers, topics.GET_TEACHERS, qos_profile=topics.SERVICE_QOS,
                                          callback_group=group)
        ActionServer(self, Learn, "~/learn", execute_callback=self.execute, goal_callback=self.on_goal,
                     cancel_callback=self.on_cancel, callback_group=group, **topics.ACTION_QOS)
        send_heartbeats(self, self.trust, topics.LEARNERS, self.get_fully_qualified_name() + "/learn",
                        lambda: self.active)

    def on_goal(self, goal) -> GoalResponse:
        job = (goal.job.run, goal.job.generation, goal.job.robot)
        if not self.trust.signed(goal.job, "a learning job") or self.active >= self.slots or job in self.learning:
            return GoalResponse.REJECT                   # not ours, full, or the same job again (a replay)
        self.active += 1
        self.learning.add(job)
        return GoalResponse.ACCEPT

    def on_cancel(self, goal) -> CancelResponse:
        self.trust.reject("refused to cancel a job: jobs are not cancelled")
        return CancelResponse.REJECT

    async def execute(self, goal_handle):
        try:
            return await self._learn(goal_handle)
        except ValueError as error:
            job = goal_handle.request.job
            self.trust.reject(f"job of robot {job.robot} of generation {job.generation} failed: {error}")
            goal_handle.abort()
            return Learn.Result(message=str(error))
        finally:
            self.active -= 1
            job = goal_handle.request.job
            self.learning.discard((job.run, job.generation, job.robot))

    async def _learn(self, goal_handle):
        job = job_from_msg(goal_handle.request.job)
        run_id = goal_handle.request.job.run
        teachers, initial = (), job.initial
        if job.strategy in SOCIAL and job.generation > 0:
            teachers, initial = await self._teachers(run_id, job)
        run_ = job_learning(job, initial)

        def slow(done: int) -> bool:
            return suggests(done, len(initial), job.settings, job.use_bo)
        _, x = await self._step(lambda: next(run_), slow(0))
        index, best, told = 0, -np.inf, time.monotonic()
        while True:
            request = EvaluateEpisode.Request(body=body_to_msg(job.body), task=task_to_msg(episode_task(job, index)),
                                              parameters=np.asarray(x, dtype=float))
            q = await self.workers.evaluate(request)
            index, best = index + 1, max(best, q)
            if time.monotonic() - told >= FEEDBACK_PERIOD:
                goal_handle.publish_feedback(Learn.Feedback(samples_done=index, best_q=best))
                told = time.monotonic()
            done, x = await self._step(lambda: run_.send(q), slow(index))
            if done:
                samples = x
                break
        goal_handle.succeed()
        result = LearningResult(job.generation, job.robot, np.array(samples.X), np.array(samples.q))
        return Learn.Result(result=self.trust.sign(result_to_msg(result, run_id, teachers)))

    async def _step(self, step, slow: bool) -> tuple[bool, object]:
        """(False, what `step()` gives) or (True, the value it finished with). A slow step
        (a GP suggestion) is computed on the BO thread while this job waits; the others
        here, at once (a round trip through the thread costs the executor a wake-up)."""
        def work():
            try:
                return False, step()
            except StopIteration as finished:
                return True, finished.value
        if not (slow or STEP_DELAY):
            return work()
        future = Future()

        def on_thread():
            time.sleep(STEP_DELAY)
            try:
                future.set_result(work())
            except Exception as error:           # raised in the job, as if it ran here
                future.set_result((None, error))
            self.wake.trigger()
        self.bo.submit(on_thread)
        done, value = await future
        if done is None:
            raise value
        return done, value

    def destroy_node(self) -> None:
        self.bo.shutdown(wait=False, cancel_futures=True)
        super().destroy_node()

    async def _teachers(self, run_id: str, job: LearningJob):
        """(teachers, samples) from the archive, asked again while it says retry or does
        not answer, for `patience` seconds at most."""
        request = self.trust.sign(GetTeachers.Request(
            run=run_id, seed=job.seed, generation=job.generation, robot=job.robot, strategy=job.strategy,
            body=body_to_msg(job.body), parent=-1 if job.parent is None else job.parent, n_0=job.settings.n_0,
            teacher_samples=job.teacher_samples))
        deadline, said = time.monotonic() + self.patience, "no archive answered"
        while time.monotonic() < deadline:
            if self.archive.service_is_ready():
                answer = await self._call(self.archive, request, ARCHIVE_TIMEOUT)
                if answer is not None and self.trust.signed(answer, "an answer of the archive", request):
                    if answer.success:
                        return (tuple(answer.teachers),
                                tuple(parameters_from_msg(s.parameters) for s in answer.samples))
                    if not answer.retry:
                        raise ValueError(f"the archive refused: {answer.message}")
                    said = f"the archive says: {answer.message}"
            await self._call(None, None, ARCHIVE_RETRY)
        raise ValueError(f"no teachers after {self.patience:g} s; {said}")

    async def _call(self, client, request, timeout: float):
        """The answer of `client` to `request`, or None after `timeout` seconds (without a
        client: a pause)."""
        future = Future() if client is None else client.call_async(request)
        timer = self.create_timer(timeout, lambda: future.done() or future.set_result(None))
        answer = await future
        self.destroy_timer(timer)
        if client is not None and answer is None:
            client.remove_pending_request(future)
        return answer


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="vsr-learner", description="Learner: learns bodies' brains by BO (action ~/learn), with "
                                        "episodes evaluated by the simulation workers it hears from.")
    parser.add_argument("--slots", type=int, default=4, help="bodies learned at once (default 4)")
    parser.add_argument("--name", help="node name (default: learner_ and a random suffix)")
    parser.add_argument("--patience", type=float, default=300.0,
                        help="seconds a social job waits for its teachers before it is aborted (default 300)")
    return run(parser, Learner, argv)
