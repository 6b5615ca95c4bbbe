"""Starting and stopping the system as a user does: a params file, bad settings, Ctrl-C.
(A head host and nodes on other hosts: test_hosts.py.)"""
import json
import signal
import subprocess
import time
from pathlib import Path

import pytest
from ros_helpers import executable, output, processes_on_domain, start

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
    assert len(processes_on_domain(ros_domain)) == 8          # launcher, recorder, archive, manager, 2 + 2
    launcher.send_signal(signal.SIGINT)
    code, said = launcher.wait(timeout=60), output(launcher)
    if code != 130:                       # printed, so the report shows it whole (an assertion's text is cut)
        print(said, (tmp_path / "nodes.log").read_text(), sep="\n")
    assert code == 130 and "interrupted: stopping the nodes" in said
    assert processes_on_domain(ros_domain) == {}
