"""Test-wide set-up: keep ROS traffic of the tests on this machine and apart from others."""
import os
import random

import pytest

# Nodes started by tests (in subprocesses too) discover only peers on this host, on a
# domain of their own, so two test runs on one machine do not see each other.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(random.Random(os.getpid()).randint(1, 100)))


@pytest.fixture
def ros_context():
    """An initialised rclpy context for the test process, shut down afterwards."""
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


@pytest.fixture
def executor(ros_context):
    """A single-threaded executor on the test context."""
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=ros_context)
    yield executor
    executor.shutdown()
