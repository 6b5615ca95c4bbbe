"""Helpers of the tests that run nodes in real processes."""
import os
import signal
import subprocess
import sys


def executable(name: str) -> str:
    """A console script of the venv."""
    return os.path.join(sys.prefix, "bin", name)


def start(args):
    """A node (or any program) in its own process group, output captured."""
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)


def stop(process):
    """SIGTERM to the process group; the exit code."""
    os.killpg(process.pid, signal.SIGTERM)
    return process.wait(timeout=30)


def call(executor, client, req):
    future = client.call_async(req)
    executor.spin_until_future_complete(future, timeout_sec=120)
    assert future.done(), "no answer from the service"
    return future.result()
