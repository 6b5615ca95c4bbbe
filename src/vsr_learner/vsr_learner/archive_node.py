"""vsr-archive: the sample-archive node, a thin ROS shell over `Archive`.

It learns each generation's bodies from /vsr/generation and every learned robot from
/vsr/results (a result may arrive before its generation: it waits), and answers
/vsr/archive/get_teachers for the seven social strategies exactly as the reference run
does, and /vsr/archive/status with what it holds. Everything is kept per run id, so
runs sharing a ROS domain never inherit from each other; of each run it keeps the
generations new robots can still inherit from (the newest two), and forgets a run once
its last generation is learned (it learns the number of generations from /vsr/run).
A run's settings, once heard, are fixed: what contradicts them (another Run of the same
id, a generation beyond its last or of another size, a result of another length) is
dropped, and so is a generation that would skip one. Everything it takes and answers
is signed. A bad request gets success = false and a message, with retry = true if it
may succeed later; a bad message is logged and dropped; the node keeps serving.
"""
import argparse

from rclpy.node import Node

from vsr_learner.archive import Archive, NotYet
from vsr_learner.job import LearningResult
from vsr_learner.shape import RunShape
from vsr_learner.strategies import SOCIAL, Teacher
from vsr_msgs.msg import Generation, LearningResult as ResultMsg, Run
from vsr_msgs.srv import ArchiveStatus, GetTeachers
from vsr_msgs_py import topics
from vsr_msgs_py.convert import body_from_msg, result_fields, samples_to_msgs
from vsr_msgs_py.spin import run
from vsr_msgs_py.trust import Trust
from vsr_sim.body import validate


class RunArchive:
    """One run's archive, with the bodies of its generations and the results that came
    before their generation."""

    def __init__(self):
        self.archive = Archive()
        self.bodies: dict[int, list] = {}
        self.waiting: list[LearningResult] = []
        self.shape: RunShape | None = None

    def open_generation(self, generation: int, bodies: list) -> None:
        if generation < min(self.bodies, default=0):
            raise ValueError(f"generation {generation} is older than the ones kept")
        if self.bodies and generation > max(self.bodies) + 1:
            raise ValueError(f"generation {generation} would skip generation {max(self.bodies) + 1}")
        if self.shape:
            self.shape.check_generation(generation, len(bodies))
        self.archive.open_generation(generation, len(bodies))
        self.bodies.setdefault(generation, bodies)
        self.archive.drop_before(generation - 1)          # generation g inherits from g - 1 only
        self.bodies = {g: b for g, b in self.bodies.items() if g >= generation - 1}
        waiting, self.waiting = self.waiting, []
        for result in waiting:
            self.store(result)

    def store(self, result: LearningResult) -> None:
        if self.shape:
            self.shape.check_result(result.generation, result.robot)
        if result.generation < min(self.bodies, default=0):
            return                                        # a late copy of a result no one inherits from
        bodies = self.bodies.get(result.generation)
        if bodies is None:
            self.waiting.append(result)
            return
        if not 0 <= result.robot < len(bodies):
            raise ValueError(f"robot {result.robot} is outside generation {result.generation}")
        self.archive.add(result.generation, Teacher(result.robot, bodies[result.robot], result.X, result.q))


class ArchiveNode(Node):
    def __init__(self, options):
        super().__init__("archive")
        self.trust = Trust(self, options.key)
        self.runs: dict[str, RunArchive] = {}
        self.settings: dict[str, Run] = {}               # run id -> its Run message, the first heard
        self.ended: set[str] = set()                     # runs forgotten at their end, until they go on
        self.trust.subscription(Run, topics.RUN, self.on_run, topics.heard(topics.RUN_QOS))
        self.trust.subscription(Generation, topics.GENERATION, self.on_generation, topics.heard(topics.GENERATION_QOS))
        self.trust.subscription(ResultMsg, topics.RESULTS, self.on_result, topics.RESULTS_QOS)
        self.create_service(GetTeachers, topics.GET_TEACHERS, self.on_get_teachers, qos_profile=topics.SERVICE_QOS)
        self.create_service(ArchiveStatus, topics.ARCHIVE_STATUS, self.on_status, qos_profile=topics.SERVICE_QOS)

    def on_run(self, msg: Run) -> None:
        known = self.settings.get(msg.run)
        if known is not None:
            if known != msg:
                raise ValueError(f"run {msg.run!r} has other settings already: a run's settings do not change")
            return
        shape = RunShape.of(msg)
        self.settings[msg.run] = msg
        self.held(msg.run).shape = shape
        self.forget_if_learned(msg.run)

    def on_generation(self, msg: Generation) -> None:
        try:
            bodies = [validate(body_from_msg(b)) for b in msg.bodies]
            self.held(msg.run).open_generation(msg.generation, bodies)
        except ValueError as error:
            self.trust.reject(f"dropped generation {msg.generation} of run {msg.run!r}: {error}")
            return
        self.ended.discard(msg.run)                      # a resumed run goes on (a robot to learn again)
        self.forget_if_learned(msg.run)

    def on_result(self, msg: ResultMsg) -> None:
        if msg.run in self.ended:
            return                                       # a late copy: no robot inherits from it
        try:
            held = self.held(msg.run)
            shape = held.shape
            held.store(LearningResult(**result_fields(msg, shape and shape.evals, shape and shape.dimension)))
        except ValueError as error:
            self.trust.reject(f"dropped result of robot {msg.robot} of generation {msg.generation} "
                              f"of run {msg.run!r}: {error}")
            return
        self.forget_if_learned(msg.run)

    def held(self, run_id: str) -> RunArchive:
        """The archive of a run, new (with its settings, if they are known) if none is held."""
        if run_id not in self.runs:
            self.runs[run_id] = RunArchive()
            if run_id in self.settings:
                self.runs[run_id].shape = RunShape.of(self.settings[run_id])
        return self.runs[run_id]

    def forget_if_learned(self, run_id: str) -> None:
        """Forget a run whose last generation is learned: no robot will inherit from it
        any more. Its settings, generations and results come on three topics, in any order."""
        held = self.runs.get(run_id)
        if held and held.shape and held.archive.complete(held.shape.gens - 1):
            del self.runs[run_id]
            self.ended.add(run_id)
            self.get_logger().info(f"run {run_id} is learned to its end: forgotten")

    def on_get_teachers(self, request, response):
        if not self.trust.signed(request, "a teacher request"):
            response.success, response.message = False, "not signed with the deployment key"
            return response
        try:
            if request.n_0 < 1:
                raise ValueError(f"n_0 = {request.n_0}: a social learner takes at least one sample")
            if 0 < request.teacher_samples < request.n_0:
                raise ValueError(f"teacher_samples = {request.teacher_samples} is less than n_0 = {request.n_0}: "
                                 f"a teacher could not give n_0 of its first samples")
            if request.strategy not in SOCIAL:
                raise ValueError(f"strategy {request.strategy!r} takes no teachers; "
                                 f"choose one of {', '.join(SOCIAL)}")
            if request.run in self.ended:
                raise ValueError(f"run {request.run!r} has ended: its last generation is learned")
            if request.run not in self.runs:
                raise NotYet(f"generation {request.generation - 1} does not exist yet: "
                             f"nothing is known of run {request.run!r}")
            parent = request.parent if request.parent >= 0 else None
            teachers, samples = self.runs[request.run].archive.initial_samples(
                request.seed, request.strategy, request.generation, request.robot,
                validate(body_from_msg(request.body)), parent, request.n_0, request.teacher_samples,
                request.similar_ties)
            response.success, response.message = True, ""
            response.teachers = teachers
            response.samples = samples_to_msgs(samples, [float("nan")] * len(samples))
        except ValueError as error:
            if not isinstance(error, NotYet):             # a wait at a generation's end is no fault
                self.trust.reject(f"get_teachers for robot {request.robot} of generation "
                                                  f"{request.generation} of run {request.run!r} failed: {error}")
            response.success, response.retry, response.message = False, isinstance(error, NotYet), str(error)
        return self.trust.sign(response, request)

    def on_status(self, request, response):
        for run_id, held in sorted(self.runs.items()):
            for generation, (stored, size) in held.archive.counts().items():
                response.run.append(run_id)
                response.generation.append(generation)
                response.stored.append(stored)
                response.size.append(size)
        return response


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="vsr-archive", description="Sample archive: stores every learned robot's samples by generation "
                                        "and answers teacher requests (/vsr/archive/get_teachers).")
    return run(parser, ArchiveNode, argv)
