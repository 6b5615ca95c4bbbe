"""Helpers of the tests that run nodes in real processes."""
import os
import signal
import subprocess
import sys
import tempfile
import time

from vsr_msgs_py.signing import ENV, Key


def key() -> Key:
    """The deployment key of the nodes the tests start (conftest makes it)."""
    return Key.load(os.environ[ENV])


def signed(msg):
    """The message signed with the tests' key."""
    return key().sign(msg)


def executable(name: str) -> str:
    """A console script of the venv."""
    return os.path.join(sys.prefix, "bin", name)


def start(args, pipe=False, env=None):
    """A node (or any program) in its own process group, its output kept in a file (a
    pipe nobody reads would block a talkative node) that `output` reads, or with
    `pipe`, in `process.stdout` for a test that reads it as it comes; `env` adds to
    the environment."""
    log = None if pipe else tempfile.TemporaryFile("w+")
    process = subprocess.Popen(args, stdout=log or subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               start_new_session=True, env=os.environ | (env or {}))
    process.log = log
    return process


def output(process) -> str:
    """Everything the process printed (so far, unless it is read from a pipe)."""
    if process.log is None:
        return process.stdout.read()
    process.log.seek(0)
    return process.log.read()


def stop(process):
    """SIGTERM to the process group; the exit code. A process still there after 30 s
    is asked for its stacks (our nodes print them on SIGUSR1), killed, and the test
    fails with what it printed."""
    os.killpg(process.pid, signal.SIGTERM)
    try:
        return process.wait(timeout=30)
    except subprocess.TimeoutExpired:
        os.kill(process.pid, signal.SIGUSR1)
        time.sleep(2)
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
        raise AssertionError(f"{process.args} did not end on SIGTERM:\n{output(process)}") from None


def call(executor, client, req):
    future = client.call_async(req)
    executor.spin_until_future_complete(future, timeout_sec=120)
    assert future.done(), "no answer from the service"
    return future.result()
