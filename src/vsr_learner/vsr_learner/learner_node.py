"""vsr-learner: the learner node. It learns bodies by BO, several at once, and has
their episodes evaluated by the simulation workers the assigner gives it.

It serves the action ~/learn (vsr_msgs/action/Learn) with up to `slots` goals at a
time (more are rejected, so the manager offers them elsewhere). Each goal asks the
core's BO (`job_learning`) for a sample, has a free worker evaluate it, and tells the BO
its q. GP suggestions (seconds each with the paper's budget) run one at a time on a
thread of their own, so the executor goes on with the other jobs' episodes meanwhile;
the other samples cost nothing and are asked for at once.
Heartbeats go from a thread of their own: a busy learner is never taken for gone.
Social learners first fetch L_0 from the sample archive; a request it does not answer
in ARCHIVE_TIMEOUT is sent again (an archive may be restarted), and a job whose teachers
do not come in --patience seconds is aborted (so a job of a run the archive never heard
of frees its slot). Job feedback goes out once per FEEDBACK_PERIOD at most. Episodes go
to the workers through vsr_sim's `Workers`. Goals, answers and heartbeats must be signed
with the deployment key; goals are never cancelled (a cancel could come from anyone,
and the manager never cancels: a job it no longer needs ends as a duplicate).
"""
import argparse
import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.task import Future

from vsr_learner.bo import BOSettings, Learning
from vsr_learner.job import LearningJob, LearningResult, episode_task, job_learning
from vsr_learner.strategies import SOCIAL, check_strategy
from vsr_msgs.action import Learn
from vsr_msgs.srv import EvaluateEpisode, GetTeachers
from vsr_msgs_py import topics
from vsr_msgs_py.convert import (
    body_to_msg,
    job_fields,
    parameters_from_msg,
    result_to_msg,
    task_fields,
    task_to_msg,
    unstable_to_msg,
)
from vsr_msgs_py.heartbeats import send_heartbeats
from vsr_msgs_py.names import unique_name
from vsr_msgs_py.spin import run
from vsr_msgs_py.trust import Trust
from vsr_sim.body import validate
from vsr_sim.serving.workers import Workers
from vsr_sim.tasks import Task

# Test-only: seconds every ask of the BO sleeps first, on the BO thread (a learner whose steps are slow).
STEP_DELAY = float(os.environ.get("VSR_TEST_STEP_DELAY", "0"))
ARCHIVE_RETRY = 0.2          # seconds between asks while the previous generation completes
ARCHIVE_TIMEOUT = 10.0       # seconds an archive request may go unanswered before it is sent again
FEEDBACK_PERIOD = 1.0        # seconds between a job's feedback messages (one per episode cost the manager
                             # a wake-up per episode: bench/scale.py)


def job_from_msg(msg) -> LearningJob:
    """The core job of a LearningJob message; ValueError naming what is wrong."""
    fields = job_fields(msg)
    check_strategy(fields["strategy"])
    fields["body"] = validate(fields["body"])
    return LearningJob(task=Task(**task_fields(msg.task)),
                       settings=BOSettings(n_final=msg.n_final, n_0=msg.n_0), **fields)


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
        learning = job_learning(job, initial)
        best, told, unstable = -np.inf, time.monotonic(), []
        while not learning.done:
            index = len(learning.samples.q)
            x = await self._ask(learning)
            request = EvaluateEpisode.Request(body=body_to_msg(job.body), task=task_to_msg(episode_task(job, index)),
                                              parameters=np.asarray(x, dtype=float))
            q, reported = await self.workers.evaluate(request)
            if reported:
                unstable.append(index)
            learning.tell(q)
            best = max(best, q)
            if time.monotonic() - told >= FEEDBACK_PERIOD:
                goal_handle.publish_feedback(Learn.Feedback(samples_done=index + 1, best_q=best))
                told = time.monotonic()
        goal_handle.succeed()
        samples = learning.samples
        result = LearningResult(job.generation, job.robot, np.array(samples.X), np.array(samples.q), tuple(unstable))
        return Learn.Result(result=self.trust.sign(result_to_msg(result, run_id, teachers)),
                            unstable=self.trust.sign(unstable_to_msg(result, run_id)))

    async def _ask(self, learning: Learning) -> np.ndarray:
        """The job's next sample. A GP suggestion is computed on the BO thread while this job
        waits; the others here, at once (a round trip through the thread costs the executor a wake-up)."""
        if not (learning.next_is_suggestion or STEP_DELAY):
            return learning.ask()
        future = Future()

        def on_thread():
            time.sleep(STEP_DELAY)
            try:
                future.set_result(learning.ask())
            except Exception as error:           # raised in the job by the await below
                future.set_exception(error)
            self.wake.trigger()
        self.bo.submit(on_thread)
        return await future

    def destroy_node(self) -> None:
        self.bo.shutdown(wait=False, cancel_futures=True)
        super().destroy_node()

    async def _teachers(self, run_id: str, job: LearningJob):
        """(teachers, samples) from the archive, asked again while it says retry or does
        not answer, for `patience` seconds at most."""
        request = self.trust.sign(GetTeachers.Request(
            run=run_id, seed=job.seed, generation=job.generation, robot=job.robot, strategy=job.strategy,
            body=body_to_msg(job.body), parent=-1 if job.parent is None else job.parent, n_0=job.settings.n_0,
            teacher_samples=job.teacher_samples, similar_ties=job.similar_ties))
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
                                        "episodes evaluated by the simulation workers the assigner gives it.")
    parser.add_argument("--slots", type=int, default=4, help="bodies learned at once (default 4)")
    parser.add_argument("--name", help="node name (default: learner_ and a random suffix)")
    parser.add_argument("--patience", type=float, default=300.0,
                        help="seconds a social job waits for its teachers before it is aborted (default 300)")
    return run(parser, Learner, argv)
