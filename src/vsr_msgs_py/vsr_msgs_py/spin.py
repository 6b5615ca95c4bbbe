"""Run one node from the command line until Ctrl-C, SIGTERM or shutdown.

Every node executable has the same shell: ROS arguments (--ros-args ...) go to rclpy,
the rest to the node's own argparse parser, so `--help` works without a ROS graph.
"""
import argparse
import sys
from typing import Callable

import rclpy
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node
from rclpy.utilities import remove_ros_args


def run(parser: argparse.ArgumentParser, make_node: Callable[[argparse.Namespace], Node],
        argv: list[str] | None = None, executor: Callable[[], Executor] | None = None) -> int:
    """Spin the node until it or the process is stopped; the exit code is the node's
    `exit_code` attribute if it has one (a node that finishes its work sets it), 2 if
    making the node raised ValueError (bad settings, whose message is printed). The
    executor is single-threaded unless a factory of another is given."""
    argv = sys.argv if argv is None else argv
    options = parser.parse_args(remove_ros_args(argv)[1:])
    rclpy.init(args=argv)
    node = None
    try:
        try:
            node = make_node(options)
        except ValueError as error:                 # bad settings: say which, no traceback
            print(f"{parser.prog}: {error}", file=sys.stderr)
            return 2
        rclpy.spin(node, executor and executor())
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # SIGINT or SIGTERM can shut the context down while spin builds its wait set,
        # which rclpy reports as an RCLError: a stop like any other. Else a real error.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return getattr(node, "exit_code", 0)
