"""ros2 launch vsr_evolution evolution.launch.py [task:=carry] [learners:=2] [workers:=4] ...

The same system as vsr-launch: the recorder (into out/bag), the sample archive, the
manager with the run's settings as parameters, and the given numbers of learners and
simulation workers, all signing with the deployment key key:= (default: $VSR_KEY, else
a new out/key).
"""
import dataclasses
import os
import uuid
from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler, TimerAction
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from vsr_evolution.cli.launch import BAG, default_slots, the_key
from vsr_evolution.core.run import RunConfig
from vsr_evolution.core.settings import EXTRA, config_of, ros_yaml, settings, typed

END_GRACE = 10.0             # seconds the recorder has, after the manager exits, to record the run's end


def _nodes(context):
    value = lambda name: LaunchConfiguration(name).perform(context)   # noqa: E731
    # The manager's rule for each setting (a bad one is named here, before anything starts).
    parameters = {f.name: typed(f.name, ros_yaml(value(f.name))) for f in dataclasses.fields(RunConfig)}
    config_of(parameters)
    parameters["out"] = value("out")
    parameters["run_id"] = uuid.uuid4().hex
    parameters["verify"] = typed("verify", ros_yaml(value("verify")))
    settings(parameters)
    bag = os.path.join(parameters["out"], BAG)
    if os.path.exists(bag):
        raise RuntimeError(f"{bag} exists: a run was recorded there; choose another out:=")
    os.makedirs(parameters["out"], exist_ok=True)
    key = ["--key", str(the_key(value("key") or None, Path(parameters["out"])))]
    learners, workers = (ros_yaml(value(name)) for name in ("learners", "workers"))
    if not all(type(n) is int and n >= 1 for n in (learners, workers)):
        raise RuntimeError(f"learners:= and workers:= must be integers >= 1, got {learners!r} and {workers!r}")
    slots = default_slots(parameters["pop"], learners, workers)
    manager = Node(package="vsr_evolution", executable="manager", name="manager", parameters=[parameters],
                   arguments=key)
    recorder = Node(package="vsr_evolution", executable="recorder", name="recorder",
                    arguments=key + ["--out", bag, "--run", parameters["run_id"]])
    # As vsr-launch: the run is over when the manager has written its files and the recorder
    # has the run's end, or END_GRACE after the manager exits; a failed node ends it at once.
    exited = set()

    def on_exit(who):
        def handle(event, context):
            exited.add(who)
            if context.is_shutdown:                   # ending already: its exit is no news
                return None
            if event.returncode != 0:                 # as vsr-launch: a failed node ends the run at once
                return [EmitEvent(event=Shutdown(reason=f"the {who} failed (exit {event.returncode})"))]
            if exited == {"manager", "recorder"}:
                return [EmitEvent(event=Shutdown(reason="the run is done and recorded"))]
            if who == "manager":
                return [TimerAction(period=END_GRACE, actions=[EmitEvent(event=Shutdown(
                    reason="the manager exited; the recorder did not see the run's end"))])]
            return None
        return handle
    end = [RegisterEventHandler(OnProcessExit(target_action=node, on_exit=on_exit(who)))
           for who, node in (("manager", manager), ("recorder", recorder))]
    return ([recorder, Node(package="vsr_learner", executable="archive", name="archive", arguments=key), manager,
             *end]
            + [Node(package="vsr_learner", executable="learner", name=f"learner_{i}",
                    arguments=key + ["--name", f"learner_{i}", "--slots", str(slots)]) for i in range(learners)]
            + [Node(package="vsr_sim", executable="worker", name=f"worker_{i}",
                    arguments=key + ["--name", f"worker_{i}"]) for i in range(workers)])


def generate_launch_description():
    arguments = [DeclareLaunchArgument(f.name, default_value=str(f.default)) for f in dataclasses.fields(RunConfig)]
    arguments += [DeclareLaunchArgument("out", default_value="runs/launch"),
                  DeclareLaunchArgument("verify", default_value=str(EXTRA["verify"])),
                  DeclareLaunchArgument("key", default_value=os.environ.get("VSR_KEY", "")),
                  DeclareLaunchArgument("learners", default_value="1"),
                  DeclareLaunchArgument("workers", default_value=str(os.cpu_count()))]
    return LaunchDescription(arguments + [OpaqueFunction(function=_nodes)])
