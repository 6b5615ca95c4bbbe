"""Test-wide set-up: keep ROS traffic of the tests on this machine, every test on a
ROS domain of its own (and a module's scenario, run once for its tests, on one of the
module's own), so that no node or latched message of one test reaches another, and one
deployment key for the nodes every test starts ($VSR_KEY; ros_helpers.key() signs for
the test itself), and vsr-evolve's files made once per session for each set of run
options the tests compare the system with (`reference`: those of ros_helpers.ARGS)."""
import contextlib
import itertools
import os
import random
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from ros_helpers import ARGS, FILES, processes_on_domain

from vsr_msgs_py.signing import ENV, new_key

os.environ[ENV] = str(new_key(Path(tempfile.mkdtemp(prefix="vsr-test-key-")) / "key"))

# Nodes started by tests (in subprocesses too) discover only peers on this host.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
_DOMAINS = itertools.cycle(range(1, 101))
for _ in range(random.Random(os.getpid()).randint(0, 99)):
    next(_DOMAINS)


@pytest.fixture(autouse=True)
def ros_domain(monkeypatch):
    """A fresh ROS_DOMAIN_ID for the test and the processes it starts. Those still on it
    when the test ends are killed: domains come round again, and a node left by a failed
    test would talk to a later one."""
    domain = next(_DOMAINS)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    yield domain
    for pid in processes_on_domain(domain):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)


@pytest.fixture(scope="module")
def module_domain():
    """A ROS domain of the module's own, ROS_DOMAIN_ID while the module runs, for a
    module-scoped fixture that runs a scenario once for several tests (each test still
    has its own ros_domain, which overrides it while the test runs)."""
    with pytest.MonkeyPatch.context() as patch:
        domain = next(_DOMAINS)
        patch.setenv("ROS_DOMAIN_ID", str(domain))
        yield domain


@pytest.fixture
def ros_context(ros_domain):
    """An initialised rclpy context for the test process on the test's domain."""
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    yield context
    context.try_shutdown()


@pytest.fixture
def executor(ros_context):
    """A single-threaded executor on the test context."""
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=ros_context)
    yield executor
    executor.shutdown()


@pytest.fixture(scope="session")
def evolved(tmp_path_factory):
    """The folder of a `vsr-evolve` run with the given options, run once per session."""
    made = {}

    def run(args: list[str]) -> Path:
        if tuple(args) not in made:
            out = tmp_path_factory.mktemp("evolved")
            subprocess.run([os.path.join(sys.prefix, "bin", "vsr-evolve"), *args, "--out", str(out)], check=True,
                           capture_output=True, timeout=600)
            made[tuple(args)] = out
        return made[tuple(args)]
    return run


@pytest.fixture
def reference(evolved):
    """The bytes of vsr-evolve's FILES for ros_helpers.ARGS, the run the system's are compared with."""
    return [(evolved(ARGS) / f).read_bytes() for f in FILES]
