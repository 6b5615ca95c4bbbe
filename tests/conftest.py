"""Test-wide set-up: keep ROS traffic of the tests on this machine, every test on a
ROS domain of its own, so that no node or latched message of one test reaches another,
and one deployment key for the nodes every test starts ($VSR_KEY; ros_helpers.key()
signs for the test itself)."""
import itertools
import os
import random
import tempfile
from pathlib import Path

import pytest

from vsr_msgs_py.signing import ENV, new_key

os.environ[ENV] = str(new_key(Path(tempfile.mkdtemp(prefix="vsr-test-key-")) / "key"))

# Nodes started by tests (in subprocesses too) discover only peers on this host.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
_DOMAINS = itertools.cycle(range(1, 101))
for _ in range(random.Random(os.getpid()).randint(0, 99)):
    next(_DOMAINS)


@pytest.fixture(autouse=True)
def ros_domain(monkeypatch):
    """A fresh ROS_DOMAIN_ID for the test and the processes it starts."""
    domain = next(_DOMAINS)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    return domain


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
