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
DDS_DOMAINS = 233            # RTPS ports, 7400 + 250 * domain + 11 and up, pass 65535 from domain 233 on


def domain_error() -> str:
    """What is wrong with $ROS_DOMAIN_ID ('' if nothing), to be told before rclpy starts:
    rcl refuses a non-integer only inside rclpy.init, with a traceback, and DDS one above
    232 only as each node opens its ports, after every node has started."""
    given = os.environ.get("ROS_DOMAIN_ID", "")
    if not given:
        return ""
    if not (given.isascii() and given.isdigit()):
        return f"ROS_DOMAIN_ID must be an integer, 0 to {DDS_DOMAINS - 1}; got {given!r}"
    if int(given) >= DDS_DOMAINS:
        return f"ROS_DOMAIN_ID {given} is above {DDS_DOMAINS - 1}, the largest domain whose DDS ports fit"
    return ""


def run(parser: argparse.ArgumentParser, make_node: Callable[[argparse.Namespace], Node],
        argv: list[str] | None = None) -> int:
    """Spin the node until it or the process is stopped; the exit code is the node's
    `exit_code` attribute if it has one (a node that finishes its work sets it), 2 for an
    unreadable key, a bad ROS_DOMAIN_ID, or a ValueError from making the node (bad
    settings), whose message is printed. The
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
    domain = domain_error()
    if domain:
        print(f"{parser.prog}: {domain}", file=sys.stderr)
        return 2
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    end_with_parent()
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    with signals_shut_down(watchdog=True):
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


@contextmanager
def signals_shut_down(watchdog: bool):
    """Within it, SIGINT and SIGTERM shut rclpy down from a thread that waits for them
    (Python's wakeup fd tells it at once, whatever the main thread is doing), so no
    KeyboardInterrupt lands in the middle of an rclpy call; with `watchdog`, a stop that
    does not end the process in 2 * EXIT_GRACE prints the stacks and exits. The signal
    handlers from before come back at its end."""
    numbers = (signal.SIGINT, signal.SIGTERM)
    wake, told = os.pipe()
    os.set_blocking(told, False)
    handlers = {number: signal.getsignal(number) for number in numbers}
    wakeup = signal.set_wakeup_fd(told, warn_on_full_buffer=False)
    for number in numbers:
        signal.signal(number, lambda *_: None)    # the work is the thread's
    ended = threading.Event()

    def stop() -> None:
        os.read(wake, 1)                          # a signal, or b"" once `told` is closed
        if ended.is_set():
            return
        if watchdog:
            faulthandler.dump_traceback_later(2 * EXIT_GRACE, exit=True)
        rclpy.try_shutdown()
    thread = threading.Thread(target=stop, name="stop", daemon=True)
    thread.start()
    try:
        yield
    finally:
        ended.set()
        signal.set_wakeup_fd(wakeup)
        for number, handler in handlers.items():
            signal.signal(number, handler)
        os.close(told)
        thread.join()
        os.close(wake)


def end_with_parent() -> None:
    """SIGTERM when the process $VSR_PARENT names dies (at once if it is gone already):
    no node outlives a SIGKILLed vsr-launch."""
    parent = os.environ.get(PARENT)
    if parent:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if str(os.getppid()) != parent:
            os.kill(os.getpid(), signal.SIGTERM)
