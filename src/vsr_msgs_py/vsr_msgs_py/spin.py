"""Run one node from the command line until Ctrl-C, SIGTERM or shutdown.

Every node executable has the same shell: ROS arguments (--ros-args ...) go to rclpy,
the rest to the node's own argparse parser, so `--help` works without a ROS graph.
Every node takes the deployment key (--key FILE, or $VSR_KEY) as `options.key`.
A node always ends: SIGINT and SIGTERM shut its context down from a thread of its own
(with rclpy's own handlers, 3 of 40 stops of an archive here once left it spinning), and
if the stop or the teardown (DDS included) hangs, it prints every thread's stack and
exits after EXIT_GRACE; `kill -USR1` prints the stacks of a running node. A
node started with $VSR_PARENT (vsr-launch sets it to its PID) ends when that process
does, however it dies.
"""
import argparse
import ctypes
import faulthandler
import os
import signal
import sys
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import get_default_context, remove_ros_args

from vsr_msgs_py.signing import ENV, key_of

PARENT = "VSR_PARENT"        # the PID of the process whose death ends the node
PR_SET_PDEATHSIG = 1         # prctl(2): the signal a process gets when its parent dies
EXIT_GRACE = 8.0             # seconds the teardown may take (vsr-launch waits 10 s, then SIGKILLs)


def run(parser: argparse.ArgumentParser, make_node: Callable[[argparse.Namespace], Node],
        argv: list[str] | None = None) -> int:
    """Spin the node until it or the process is stopped; the exit code is the node's
    `exit_code` attribute if it has one (a node that finishes its work sets it), 2 if
    making the node raised ValueError (bad settings, whose message is printed). The
    executor is single-threaded: what must not wait for a node's work (heartbeats) has
    threads of its own."""
    argv = sys.argv if argv is None else argv
    parser.add_argument("--key", type=Path, metavar="FILE",
                        help=f"the deployment key (default: the file ${ENV} names; make one with vsr-key new)")
    options = parser.parse_args(remove_ros_args(argv)[1:])
    try:
        options.key = key_of(options.key)
    except ValueError as error:
        print(f"{parser.prog}: {error}", file=sys.stderr)
        return 2
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    end_with_parent()
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop_on_signals()
    node = None
    try:
        with until_shutdown(get_default_context()):
            try:
                node = make_node(options)
            except ValueError as error:             # bad settings: say which, no traceback
                print(f"{parser.prog}: {error}", file=sys.stderr)
                return 2
            rclpy.spin(node)
    finally:
        faulthandler.dump_traceback_later(EXIT_GRACE, exit=True)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        faulthandler.cancel_dump_traceback_later()
    return getattr(node, "exit_code", 0)


@contextmanager
def until_shutdown(context):
    """Work that ends when `context` is shut down: an error raised once it is shut down
    is a stop like any other (SIGINT or SIGTERM can land while rclpy builds a wait set or
    publishes, which it reports as an RCLError); before, a real error."""
    try:
        yield
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if context.ok():
            raise


def stop_on_signals() -> None:
    """SIGINT and SIGTERM shut rclpy down from a thread that waits for them (Python's
    wakeup fd tells it at once, whatever the main thread is doing), and arm the
    watchdog: a stop that does not end the node in 2 * EXIT_GRACE prints the stacks and
    exits."""
    wake, told = os.pipe()
    os.set_blocking(told, False)
    signal.set_wakeup_fd(told, warn_on_full_buffer=False)
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, lambda *_: None)    # the work is the thread's

    def stop() -> None:
        os.read(wake, 1)
        faulthandler.dump_traceback_later(2 * EXIT_GRACE, exit=True)
        rclpy.try_shutdown()
    threading.Thread(target=stop, name="stop", daemon=True).start()


def end_with_parent() -> None:
    """SIGTERM when the process $VSR_PARENT names dies (at once if it is gone already):
    no node outlives a SIGKILLed vsr-launch."""
    parent = os.environ.get(PARENT)
    if parent:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if str(os.getppid()) != parent:
            os.kill(os.getpid(), signal.SIGTERM)
