"""The system across simulated hosts (network namespaces on a bridge, see netns.py), as on
a LAN and on a cluster without multicast: a head host (manager, archive, recorder) and
nodes started by hand on the others give vsr-evolve's files, and a host cut off for 20 s
costs nothing."""
import re
import subprocess
import sys
import time

import pytest
from netns import Hosts
from ros_helpers import ARGS, FILES, executable, output, read_mcap, start, stop

from vsr_msgs_py import topics

SUBNET = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}      # the tests' default is LOCALHOST


@pytest.mark.slow
def test_a_cluster_without_multicast_runs_through_a_discovery_server(reference, tmp_path):
    """Multicast dropped on every host; `vsr-launch --discovery-server` on the head (with
    one worker of its own), a worker and a learner on two other hosts that know only the
    server's address. The bag holds every result."""
    with Hosts(3) as hosts:
        hosts.drop_multicast()
        probe = subprocess.run(hosts.command(1, [sys.executable, "-c", "import socket; socket.socket(socket.AF_INET, "
                                                 "socket.SOCK_DGRAM).sendto(b'hello', ('239.255.0.1', 7400))"]))
        assert probe.returncode == 0 and hosts.multicast_dropped() >= 1      # the filter works
        out = tmp_path / "head"
        launcher = start(hosts.command(0, [executable("vsr-launch"), *ARGS, "--out", str(out), "--learners", "0",
                                           "--workers", "1", "--discovery-server"]), env=SUBNET)
        server = SUBNET | {"ROS_DISCOVERY_SERVER": f"{hosts.address(0)}:11811"}
        remote = [start(hosts.command(1, [executable("vsr-worker"), "--name", "worker_b"]), env=server),
                  start(hosts.command(2, [executable("vsr-learner"), "--name", "learner_c"]), env=server)]
        try:
            assert launcher.wait(timeout=600) == 0, output(launcher) + (out / "nodes.log").read_text()
        finally:
            for process in remote:
                stop(process)
    said, log = output(launcher), (out / "nodes.log").read_text()
    assert "no learners here: the run waits for those of other hosts" in said
    assert [(out / f).read_bytes() for f in FILES] == reference
    assert "Server is running" in log and "learner /learner_c/learn joined" in log, log
    assert re.search(r"\[manager_[0-9a-f]{8}\]", log) and re.search(r"\[recorder_[0-9a-f]{8}\]", log), log
    results = {(m.generation, m.robot) for topic, _, m in read_mcap(out / "bag") if topic == topics.RESULTS}
    assert results == {(g, r) for g in range(2) for r in range(4)}
    learner = output(remote[1])                  # the head's worker and the other host's
    assert "worker /worker_b/evaluate_episode joined" in learner
    assert re.search(r"worker /worker_[0-9a-f]{8}_0/evaluate_episode joined", learner), learner


@pytest.mark.slow
def test_a_host_cut_off_for_20_s_costs_nothing(reference, tmp_path):
    """On a LAN with multicast, the only worker's host loses its link for 20 s mid-run:
    its learner says it left and came back, and the files are vsr-evolve's."""
    with Hosts(3) as hosts:
        out = tmp_path / "head"
        launcher = start(hosts.command(0, [executable("vsr-launch"), *ARGS, "--out", str(out), "--learners", "0",
                                           "--workers", "0"]), pipe=True, env=SUBNET)
        remote = [start(hosts.command(1, [executable("vsr-worker"), "--name", "worker_b"]), env=SUBNET),
                  start(hosts.command(2, [executable("vsr-learner"), "--name", "learner_c"]), env=SUBNET)]
        try:
            deadline = time.monotonic() + 600
            for line in launcher.stdout:            # cut once the first job is done
                if re.match(r"generation 1/2, jobs [1-9]", line):
                    break
                assert time.monotonic() < deadline and launcher.poll() is None, "the run did not start"
            hosts.cut(1)
            time.sleep(20)
            hosts.cut(1, connected=True)
            assert launcher.wait(timeout=600) == 0, output(launcher) + (out / "nodes.log").read_text()
        finally:
            for process in remote:
                stop(process)
    assert [(out / f).read_bytes() for f in FILES] == reference
    said = output(remote[1])
    left = said.index("worker /worker_b/evaluate_episode left")
    assert "worker /worker_b/evaluate_episode joined" in said[left:], said
