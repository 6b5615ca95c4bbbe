"""Helpers of the tests that run nodes in real processes: starting and stopping them,
finding them by their ROS domain, signing for the test, reading the bags they write,
and the run several test files compare the system with vsr-evolve on."""
import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from vsr_evolution.core.run import RunConfig
from vsr_msgs_py import bag
from vsr_msgs_py.signing import ENV, Key

# The run of test_system, test_hosts and test_hostile's liar, as a RunConfig and as options; conftest's
# `reference` is vsr-evolve's FILES of it.
CONFIG = RunConfig(task="steps", strategy="best-many", pop=4, gens=2, evals=4, n0=2, seed=8)
ARGS = ["--task", "steps", "--strategy", "best-many", "--pop", "4", "--gens", "2", "--evals", "4",
        "--n0", "2", "--seed", "8"]
# The files of a run that must be byte-identical to vsr-evolve's.
FILES = ("generations.csv", "result.json")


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


def stop_all(processes) -> None:
    """Stop every process, then fail if one did not end with 0: one that fails does not
    leave the others running."""
    failures = []
    for process in processes:
        try:
            code = stop(process)
        except AssertionError as error:
            failures.append(str(error))
            continue
        if code != 0:
            failures.append(f"{process.args} exited with {code}:\n{output(process)}")
    assert not failures, "\n".join(failures)


def call(executor, client, req):
    future = client.call_async(req)
    executor.spin_until_future_complete(future, timeout_sec=120)
    assert future.done(), "no answer from the service"
    return future.result()


def processes_on_domain(domain: int) -> dict[int, str]:
    """Command lines by PID of the processes (but this one) started on ROS domain `domain`."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            environ = (entry / "environ").read_bytes().split(b"\0")
            if f"ROS_DOMAIN_ID={domain}".encode() in environ:
                found[int(entry.name)] = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:                     # gone meanwhile, or not ours to read
            continue
    return found


@contextlib.contextmanager
def spinning(domain: int):
    """(context, executor): an rclpy context on the domain and a single-threaded executor
    on it, both shut down after; for a module-scoped fixture, which cannot use the
    function-scoped ros_context and executor."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    executor = SingleThreadedExecutor(context=context)
    try:
        yield context, executor
    finally:
        executor.shutdown()
        context.try_shutdown()


def read_rosbags(directory):
    """(topic, time, message) with types only from the bag's own schemas (no typestore)."""
    with AnyReader([Path(directory)]) as reader:
        return [(c.topic, t, reader.deserialize(raw, c.msgtype))
                for c, t, raw in reader.messages()]


def read_mcap(directory):
    """(topic, time, message) of every file of the bag, by mcap_ros2 from the files' schemas."""
    out = []
    for path in bag.check(directory).files:
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            out += [(ch.topic, m.log_time, decoded)
                    for _, ch, m, decoded in reader.iter_decoded_messages(log_time_order=False)]
    return out
