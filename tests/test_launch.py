"""Starting and stopping the system as a user does: a params file, bad settings, Ctrl-C.
(A head host and nodes on other hosts: test_hosts.py.)"""
import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest
import rclpy
from ros_helpers import executable, key, output, processes_on_domain, start

from vsr_evolution.deploy.pool import PoolSettings
from vsr_evolution.deploy.runner import Joining
from vsr_msgs.msg import Heartbeat
from vsr_msgs_py import topics
from vsr_msgs_py.trust import Trust

RUN_YAML = """\
manager:
  ros__parameters:
    task: steps
    strategy: no-bo
    pop: 2
    gens: 1
    evals: 2
    n0: 1
    seed: 3
    il_sigma: 0
"""


def run(*args):
    return subprocess.run([executable(args[0]), *args[1:]], capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_params_file_runs_the_system_like_vsr_evolve(tmp_path):
    params = tmp_path / "run.yaml"
    params.write_text(RUN_YAML)
    launched = run("vsr-launch", "--params-file", str(params), "--out", str(tmp_path / "launch"), "--workers", "1")
    assert launched.returncode == 0, launched.stderr + (tmp_path / "launch" / "nodes.log").read_text()
    evolved = run("vsr-evolve", "--task", "steps", "--strategy", "no-bo", "--pop", "2", "--gens", "1",
                  "--evals", "2", "--n0", "1", "--seed", "3", "--il-sigma", "0", "--out", str(tmp_path / "evolve"))
    assert evolved.returncode == 0, evolved.stderr
    for name in ("generations.csv", "result.json"):
        assert (tmp_path / "launch" / name).read_bytes() == (tmp_path / "evolve" / name).read_bytes()
    # The command line wins over the file.
    overridden = run("vsr-evolve", "--params-file", str(params), "--seed", "4", "--out", str(tmp_path / "seed4"))
    assert overridden.returncode == 0, overridden.stderr
    assert json.loads((tmp_path / "seed4" / "result.json").read_text())["seed"] == 4


@pytest.mark.parametrize("text,problem", [
    (RUN_YAML.replace("pop:", "popp:"), "unknown parameter 'popp'"),
    (RUN_YAML.replace("manager:", "learner:"), "not a parameters file of the manager"),
    (RUN_YAML.replace("pop: 2", "pop: 0"), "pop must be a positive integer"),
    (RUN_YAML.replace("pop: 2", "pop: many"), "parameter pop must be of type int, got 'many'"),
    (RUN_YAML + "    run_id: abc\n", "run_id is the manager's own"),
    ("manager: [", "cannot read the params file"),
])
def test_bad_params_file_is_named(tmp_path, text, problem):
    params = tmp_path / "run.yaml"
    params.write_text(text)
    result = run("vsr-launch", "--params-file", str(params), "--out", str(tmp_path / "out"))
    assert result.returncode == 2 and problem in result.stderr, result.stderr
    assert "Traceback" not in result.stderr


def test_vsr_launch_names_every_error_before_it_starts(tmp_path):
    out = tmp_path / "new"
    result = subprocess.run([executable("vsr-launch"), "--task", "swim", "--evals", "2", "--key",
                             str(tmp_path / "nokey"), "--learners", "-1", "--out", str(out)],
                            capture_output=True, text=True, timeout=120, env=os.environ | {"ROS_DOMAIN_ID": "abc"})
    assert result.returncode == 2 and "5 errors" in result.stderr, result.stderr
    for error in ("unknown task 'swim'", "n0 must be at most evals", "--learners, --workers and --slots must be >= 0",
                  f"cannot read a deployment key from {tmp_path / 'nokey'}", "ROS_DOMAIN_ID must be an integer"):
        assert error in result.stderr, result.stderr
    assert not out.exists() and "Traceback" not in result.stderr


@pytest.mark.parametrize("domain,problem", [("233", "ROS_DOMAIN_ID 233 is above 232"),
                                            ("x1", "ROS_DOMAIN_ID must be an integer")])
@pytest.mark.parametrize("command", [["vsr-launch", "--out", "{out}"], ["vsr-campaign", "smoke", "--out", "{out}"],
                                     ["vsr-worker", "--key", "{key}"]])
def test_a_domain_rclpy_or_fast_dds_would_refuse_is_named_first(tmp_path, domain, problem, command):
    out, key = tmp_path / "out", tmp_path / "key"
    key.write_text("00" * 32)
    args = [executable(command[0])] + [arg.format(out=out, key=key) for arg in command[1:]]
    result = subprocess.run(args, capture_output=True, text=True, timeout=120,
                            env=os.environ | {"ROS_DOMAIN_ID": domain})
    assert result.returncode == 2 and problem in result.stderr and "Traceback" not in result.stderr, result.stderr
    if "{out}" in command:                         # a command that would write a folder leaves none
        assert not out.exists()


def test_vsr_launch_replaces_nothing_unless_told(tmp_path):
    (tmp_path / "generations.csv").write_text("hours of work\n")
    small = ["--pop", "2", "--gens", "1", "--evals", "2", "--n0", "1", "--workers", "1"]   # should it start
    refused = run("vsr-launch", *small, "--out", str(tmp_path))
    assert refused.returncode == 2 and f"--out {tmp_path} is not empty (generations.csv)" in refused.stderr
    assert "go on with its run" not in refused.stderr and "--overwrite" in refused.stderr   # no bag to resume
    (tmp_path / "bag").mkdir()
    assert f"go on with its run (--resume {tmp_path})" in run("vsr-launch", *small, "--out", str(tmp_path)).stderr
    assert (tmp_path / "generations.csv").read_text() == "hours of work\n"


@pytest.mark.slow
def test_vsr_launch_overwrite_replaces_the_run(tmp_path):
    params = tmp_path / "run.yaml"
    params.write_text(RUN_YAML)
    out = tmp_path / "launch"
    first = run("vsr-launch", "--params-file", str(params), "--out", str(out), "--workers", "1")
    assert first.returncode == 0, first.stderr
    (out / "result.json").write_text("edited")
    again = run("vsr-launch", "--params-file", str(params), "--out", str(out), "--workers", "1", "--overwrite")
    assert again.returncode == 0, again.stderr + (out / "nodes.log").read_text()
    assert json.loads((out / "result.json").read_text())["seed"] == 3
    assert "results in" in again.stdout and (out / "finished.json").exists()
    assert "starting the recorder, the archive, the assigner, the manager, 1 learner and 1 worker" in again.stdout
    assert "\n\n" not in again.stdout                      # outside a terminal, no empty lines
    assert "--overwrite: removed bag, nodes.log, result.json, generations.csv, finished.json, run.log" in again.stdout


def test_the_pool_is_said_up_once_each_of_its_learners_and_workers_has_beaten(ros_context):
    node = rclpy.create_node("joining", context=ros_context)
    try:
        settings = PoolSettings(learners=1, workers=2, slots=0, verify=0.0, key=None, discovery=None)
        joining = Joining(node, Trust(node, key()), "t1", settings, time.monotonic())
        for server in ("/worker_t1_0/evaluate_episode", "/worker_t2_1/evaluate_episode", "/learner_t1_0/learn"):
            joining._beat(Heartbeat(server=server))            # another pool's worker does not count
        assert joining.announcement() == ""
        joining._beat(Heartbeat(server="/worker_t1_1/evaluate_episode"))
        assert re.fullmatch(r"1 learner and 2 workers up after \d+\.\d s", joining.announcement())
        assert joining.announcement() == "" and not node.get_subscriptions_info_by_topic(topics.WORKERS)    # said once
    finally:
        node.destroy_node()


def test_string_parameters_are_quoted_for_ros():
    from vsr_evolution.deploy.flight import parameter
    assert parameter("out", Path("2026")) == ["-p", "out:='2026'"]     # else ROS reads an int
    assert parameter("out", "it's") == ["-p", "out:='it''s'"]
    assert parameter("catch_per_episode", True) == ["-p", "catch_per_episode:=true"]


def test_a_shared_node_that_ends_starts_again_until_it_ended_too_often():
    from vsr_evolution.deploy.pool import RESTARTS, DiedTooOften, Pool
    shared = Pool(subprocess.Popen, {"worker 0": ["sleep", "60"], "the archive": ["false"]})
    said = []
    try:
        for restart in range(1, RESTARTS + 1):
            shared.processes["the archive"].wait()
            shared.keep(said.append)
            assert said[-1] == f"the archive ended (exit 1); starting another ({restart} of {RESTARTS})"
        shared.processes["the archive"].wait()
        with pytest.raises(DiedTooOften, match=f"the archive died {RESTARTS + 1} times"):
            shared.keep(said.append)
        assert len(said) == RESTARTS and shared.processes["worker 0"].poll() is None     # the live one is kept
        recorder = subprocess.Popen(["false"])           # one its caller starts again: counted on its own
        recorder.wait()
        shared.ended("the recorder", recorder, said.append)
        assert said[-1] == f"the recorder ended (exit 1); starting another (1 of {RESTARTS})"
    finally:
        shared.processes["worker 0"].kill()


def test_params_files_read_numbers_as_ros_does(tmp_path):
    from vsr_evolution.core.settings import read_params_file
    params = tmp_path / "run.yaml"
    params.write_text(RUN_YAML.replace("il_sigma: 0", "il_sigma: 1e-3"))
    assert read_params_file(params)["il_sigma"] == 0.001
    params.write_text(RUN_YAML.replace("pop: 2", "pop: 2e1"))
    with pytest.raises(ValueError, match="parameter pop must be of type int, got 20.0"):
        read_params_file(params)


@pytest.mark.parametrize("args,problem", [
    (["-p", "pop:=0"], "pop must be a positive integer"),
    (["-p", "popp:=3"], "unknown parameter 'popp'"),
    (["-p", "pop:=many"], "parameter pop must be of type int"),
    (["-p", "strategy:=best-two"], "unknown strategy 'best-two'"),
])
def test_manager_names_bad_parameters(args, problem):
    result = run("vsr-manager", "--ros-args", *args)
    assert result.returncode == 2 and problem in result.stderr, result.stderr
    assert "Traceback" not in result.stderr


def test_manager_reads_its_params_file(tmp_path):
    params = tmp_path / "run.yaml"
    params.write_text(RUN_YAML.replace("gens: 1", "gens: 0"))
    result = run("vsr-manager", "--ros-args", "--params-file", str(params))
    assert result.returncode == 2 and "gens must be a positive integer" in result.stderr, result.stderr


@pytest.mark.slow
def test_ctrl_c_stops_every_node(tmp_path, ros_domain):
    launcher = start([executable("vsr-launch"), "--task", "steps", "--pop", "4", "--gens", "20", "--evals", "4",
                      "--n0", "2", "--out", str(tmp_path), "--learners", "2", "--workers", "2"], pipe=True)
    deadline = time.monotonic() + 300
    for line in launcher.stdout:                   # the first progress line: every node is up and working
        if line.startswith("generation "):
            break
        assert time.monotonic() < deadline, "no progress line"
    assert len(processes_on_domain(ros_domain)) == 9          # launcher, recorder, archive, assigner, manager, 2 + 2
    launcher.send_signal(signal.SIGINT)
    code, said = launcher.wait(timeout=60), output(launcher)
    if code != 130:                       # printed, so the report shows it whole (an assertion's text is cut)
        print(said, (tmp_path / "nodes.log").read_text(), sep="\n")
    assert code == 130 and "interrupted: stopping the nodes" in said
    assert processes_on_domain(ros_domain) == {}
