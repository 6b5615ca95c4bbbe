"""vsr-worker: the simulation-worker node, a thin ROS shell over `Arena.run`.

It serves ~/evaluate_episode (vsr_msgs/srv/EvaluateEpisode), one episode at a time, on a
single-threaded executor, and says so on /vsr/heartbeats/workers from a thread of its
own, so it is heard during long episodes too (the simulator runs Python between its
steps, which lets the heartbeat thread in). A bad request (invalid body, unknown task,
wrong-length or non-finite parameters) gets success = false and a message naming the
problem, an unsigned one an unsigned refusal; one without parameters is a ping, answered
at once (a consumer's first request over a new client); the node keeps serving, and
signs its answers.
"""
import argparse
import math
import time

from rclpy.node import Node

from vsr_msgs.srv import EvaluateEpisode
from vsr_msgs_py import topics
from vsr_msgs_py.convert import body_from_msg, is_ping, parameters_from_msg, task_fields
from vsr_msgs_py.heartbeats import send_heartbeats
from vsr_msgs_py.names import unique_name
from vsr_msgs_py.spin import run
from vsr_msgs_py.trust import Trust
from vsr_sim.episode import Arena
from vsr_sim.tasks import Task


class Worker(Node):
    def __init__(self, options):
        super().__init__(options.name or unique_name("worker"))
        self.busy = False
        self.trust = Trust(self, options.key)
        self.create_service(EvaluateEpisode, "~/evaluate_episode", self.on_evaluate, qos_profile=topics.SERVICE_QOS)
        send_heartbeats(self, self.trust, topics.WORKERS, self.get_fully_qualified_name() + "/evaluate_episode",
                        lambda: int(self.busy))
        self.episodes = 0

    def destroy_node(self) -> None:
        # printed: the context (and with it /rosout) may be shut down by now
        print(f"[{self.get_name()}]: ran {self.episodes} episodes; {time.process_time():.2f} s of CPU", flush=True)
        super().destroy_node()

    def on_evaluate(self, request, response):
        if not self.trust.signed(request, "an episode request"):
            response.success, response.message, response.q = False, "not signed with the deployment key", math.nan
            return response
        if is_ping(request):
            response.success, response.message, response.q = True, "", math.nan
            return self.trust.sign(response, request)
        self.busy = True
        try:
            task = Task(**task_fields(request.task))
            arena = Arena(body_from_msg(request.body), task)
            response.q = arena.run(parameters_from_msg(request.parameters))
            response.unstable = bool(arena.unstable)
            response.success, response.message = True, ""
            self.episodes += 1
        except ValueError as error:
            self.trust.reject(f"rejected episode request: {error}")
            response.success, response.message, response.q = False, str(error), math.nan
        finally:
            self.busy = False
        return self.trust.sign(response, request)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="vsr-worker", description="Simulation worker: evaluates Evolution Gym episodes on request "
                                       "(service ~/evaluate_episode). ROS arguments follow --ros-args.")
    parser.add_argument("--name", help="node name (default: worker_ and a random suffix)")
    return run(parser, Worker, argv)
