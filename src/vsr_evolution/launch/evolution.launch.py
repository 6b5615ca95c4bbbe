"""ros2 launch vsr_evolution evolution.launch.py [task:=carry] [learners:=2] [workers:=4] ...

The same system as vsr-launch, which it runs: the recorder (into out/bag), the sample
archive, the manager with the run's settings, and the given numbers of learners and
simulation workers, all signing with the deployment key key:= (default: $VSR_KEY, else a
new out/key); dead nodes are started again, resume:=DIR goes on with a stopped run, and
the launch ends when the run does. `ros2 launch -s` lists every argument.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, ExecuteProcess, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.substitutions import ExecutableInPackage

from vsr_evolution.deploy.launch_arguments import ARGUMENTS, vsr_launch_command


def _run(context):
    command = vsr_launch_command({name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS})
    launcher = ExecuteProcess(cmd=[ExecutableInPackage("launch", "vsr_evolution"), *command], output="screen",
                              sigterm_timeout="15")
    ended = RegisterEventHandler(OnProcessExit(target_action=launcher, on_exit=lambda event, _: [EmitEvent(
        event=Shutdown(reason=f"vsr-launch ended (exit {event.returncode})"))]))
    return [launcher, ended]


def generate_launch_description():
    return LaunchDescription([DeclareLaunchArgument(name, default_value=default, description=description)
                              for name, (default, description) in ARGUMENTS.items()]
                             + [OpaqueFunction(function=_run)])
