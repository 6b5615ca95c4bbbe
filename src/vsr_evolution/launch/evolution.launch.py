"""ros2 launch vsr_evolution evolution.launch.py [task:=carry] [learners:=2] [workers:=4] ...

The same system as vsr-launch: the recorder (into out/bag), the sample archive, the
manager with the run's settings as parameters, and the given numbers of learners and
simulation workers.
"""
import dataclasses
import os
import uuid

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler, TimerAction
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from vsr_evolution.launch_cli import default_slots
from vsr_evolution.run import RunConfig

END_GRACE = 10.0             # seconds the recorder has, after the manager exits, to record the run's end


def _nodes(context):
    value = lambda name: LaunchConfiguration(name).perform(context)   # noqa: E731
    parameters = {}
    for field in dataclasses.fields(RunConfig):
        text = value(field.name)
        parameters[field.name] = text.lower() == "true" if field.type in (bool, "bool") else \
            type(field.default)(text)
    parameters["out"] = value("out")
    parameters["run_id"] = uuid.uuid4().hex
    learners, workers = int(value("learners")), int(value("workers"))
    slots = default_slots(parameters["pop"], learners, workers)
    manager = Node(package="vsr_evolution", executable="manager", name="manager", parameters=[parameters])
    recorder = Node(package="vsr_evolution", executable="recorder", name="recorder",
                    arguments=["--out", os.path.join(parameters["out"], "bag"), "--run", parameters["run_id"]])
    # The run is over when the recorder has its end, or a little after the manager exits
    # (done or failed): then the launch ends, and its nodes with it.
    end = [RegisterEventHandler(OnProcessExit(target_action=recorder, on_exit=[
               EmitEvent(event=Shutdown(reason="the run is recorded"))])),
           RegisterEventHandler(OnProcessExit(target_action=manager, on_exit=[TimerAction(period=END_GRACE, actions=[
               EmitEvent(event=Shutdown(reason="the manager exited"))])]))]
    return ([recorder, Node(package="vsr_learner", executable="archive", name="archive"), manager, *end]
            + [Node(package="vsr_learner", executable="learner", name=f"learner_{i}",
                    arguments=["--name", f"learner_{i}", "--slots", str(slots)]) for i in range(learners)]
            + [Node(package="vsr_sim", executable="worker", name=f"worker_{i}",
                    arguments=["--name", f"worker_{i}"]) for i in range(workers)])


def generate_launch_description():
    arguments = [DeclareLaunchArgument(f.name, default_value=str(f.default)) for f in dataclasses.fields(RunConfig)]
    arguments += [DeclareLaunchArgument("out", default_value="runs/launch"),
                  DeclareLaunchArgument("learners", default_value="1"),
                  DeclareLaunchArgument("workers", default_value=str(os.cpu_count()))]
    return LaunchDescription(arguments + [OpaqueFunction(function=_nodes)])
