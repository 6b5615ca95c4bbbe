"""Signatures, the key file and its command, and the checks of what comes from the wire."""
import math
import os
import stat
import subprocess

import numpy as np
import pytest
from ros_helpers import executable

from vsr_evolution.cli.launch import progress
from vsr_evolution.core.settings import settings
from vsr_learner.shape import RunShape
from vsr_msgs.msg import Heartbeat, LearningJob, LearningResult, Run, RunStatus
from vsr_msgs.srv import EvaluateEpisode
from vsr_msgs_py.convert import result_fields, samples_to_msgs
from vsr_msgs_py.names import server_name
from vsr_msgs_py.signing import Key, key_of, new_key
from vsr_msgs_py.text import seconds
from vsr_msgs_py.trust import QUIET, Trust


@pytest.fixture
def key(tmp_path):
    return Key.load(new_key(tmp_path / "key"))


def result():
    rng = np.random.default_rng(1)
    return LearningResult(run="r1", generation=2, robot=3, teachers=[1, 4],
                          samples=samples_to_msgs(rng.random((5, 301)), [1.5, -0.0, math.inf, 2.0, 3.0]))


@pytest.mark.parametrize("make", [result, lambda: Heartbeat(server="/a/learn", load=2),
                                  lambda: EvaluateEpisode.Request(parameters=[0.5] * 301),
                                  lambda: EvaluateEpisode.Response(success=True, q=-1.25),
                                  lambda: LearningJob(run="r1", seed=2**64 - 1, theta=[0.25], parent=-1),
                                  lambda: RunStatus(run="r1", eta=math.nan)])
def test_a_signature_holds_for_the_same_values_only(key, tmp_path, make):
    msg = key.sign(make())
    assert len(msg.signature) == 32 and key.verify(msg) and key.verify(key.sign(make()))
    assert not Key.load(new_key(tmp_path / "other")).verify(msg)           # another run's key
    unsigned = make()
    assert not key.verify(unsigned)
    fields = [name for name in type(msg).get_fields_and_field_types() if name != "signature"]
    for name in fields:                                                    # any field changed
        changed = make()
        value = getattr(changed, name)
        if isinstance(value, str):
            setattr(changed, name, value + "x")
        elif isinstance(value, bool):
            setattr(changed, name, not value)
        elif isinstance(value, (int, float)):
            setattr(changed, name, value + 1 if math.isfinite(value) else 0.0)
        else:
            continue
        changed.signature = msg.signature
        assert not key.verify(changed), name


def test_an_answer_answers_its_own_request_only(key):
    first, second = (key.sign(EvaluateEpisode.Request(parameters=[x] * 301)) for x in (0.25, 0.75))
    answer = key.sign(EvaluateEpisode.Response(success=True, q=2.0), first)
    assert key.verify(answer, first) and not key.verify(answer, second) and not key.verify(answer)


def test_a_changed_sample_breaks_a_result_signature(key):
    msg = key.sign(result())
    msg.samples[4].parameters[300] = 0.0
    assert not key.verify(msg)
    msg = key.sign(result())
    msg.samples.pop()
    assert not key.verify(msg)


def test_key_files(tmp_path, monkeypatch):
    path = new_key(tmp_path / "k")
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    with pytest.raises(FileExistsError):
        new_key(path)
    (tmp_path / "bad").write_text("not hex\n")
    with pytest.raises(ValueError, match="cannot read a deployment key from .*bad"):
        Key.load(tmp_path / "bad")
    (tmp_path / "short").write_text("abcd\n")
    with pytest.raises(ValueError, match="32 bytes"):
        Key.load(tmp_path / "short")
    monkeypatch.delenv("VSR_KEY")
    with pytest.raises(ValueError, match="vsr-key new"):
        key_of(None)


def test_vsr_key_command(tmp_path):
    made = subprocess.run([executable("vsr-key"), "new", str(tmp_path / "k")], capture_output=True, text=True)
    assert made.returncode == 0 and "a new deployment key" in made.stdout
    again = subprocess.run([executable("vsr-key"), "new", str(tmp_path / "k")], capture_output=True, text=True)
    assert again.returncode == 1 and "never overwritten" in again.stderr
    assert subprocess.run([executable("vsr-key"), "check", str(tmp_path / "k")]).returncode == 0
    assert subprocess.run([executable("vsr-key"), "check", str(tmp_path / "nope")],
                          capture_output=True).returncode == 1


def test_a_node_without_a_key_does_not_start(monkeypatch):
    monkeypatch.delenv("VSR_KEY")
    started = subprocess.run([executable("vsr-archive")], capture_output=True, text=True, timeout=60)
    assert started.returncode == 2 and "no deployment key" in started.stderr


class Log:
    def __init__(self):
        self.lines = []

    def error(self, text):
        self.lines.append(text)


class Node:
    def __init__(self):
        self.log = Log()

    def get_logger(self):
        return self.log


def test_one_line_per_kind_of_rejection(key, monkeypatch):
    node, now = Node(), [100.0]
    monkeypatch.setattr("vsr_msgs_py.trust.time.monotonic", lambda: now[0])
    trust = Trust(node, key)
    for robot in range(50):
        trust.reject(f"dropped result of robot {robot} of run 'r{robot}': NaN")
    trust.reject("dropped generation 3: too big")
    now[0] += QUIET
    trust.reject("dropped result of robot 7 of run 'x': NaN")
    assert node.log.lines == ["dropped result of robot 0 of run 'r0': NaN", "dropped generation 3: too big",
                              "dropped result of robot 7 of run 'x': NaN (49 more like it since the last such line)"]


@pytest.mark.parametrize("name,problem", [("bad name!", "not a fully qualified"), ("", "not a fully qualified"),
                                          ("123abc", "not a fully qualified"), ("/" + "x" * 250, "251 characters")])
def test_server_names(name, problem):
    with pytest.raises(ValueError, match=problem):
        server_name(name)
    assert server_name("/learner_3/learn") == "/learner_3/learn"


def test_durations_and_the_progress_line_print_anything():
    assert seconds(3725.4) == "1:02:05" and seconds(90000) == "1 day, 1:00:00"
    for value in (math.inf, -math.inf, math.nan, -1.0, 1e300):
        assert seconds(value) == "-"
    line = progress(RunStatus(run="r", generation=2**32 - 1, generations=3, eta=math.inf, elapsed=math.nan,
                              best_q=math.nan, median_q=math.inf, q_star=-math.inf))
    assert "ETA -" in line and "elapsed -" in line and "best q -, median q -, q* -," in line and "nan" not in line


def test_results_must_fit_the_run():
    msg = result()
    msg.samples[2].q = 1.0
    with pytest.raises(ValueError, match="5 samples; the run evaluates 4"):
        result_fields(msg, evals=4)
    with pytest.raises(ValueError, match="length 301; the run's brains have 321"):
        result_fields(msg, evals=5, dimension=321)
    assert result_fields(msg, evals=5, dimension=301)["robot"] == 3


def test_run_shapes():
    shape = RunShape.of(Run(run="r", task="carry", pop=4, gens=2, evals=6, n0=2))
    assert shape == RunShape(4, 2, 6, 321)
    shape.check_generation(1, 4)
    for generation, size in [(2, 4), (1, 5), (4294967295, 4)]:
        with pytest.raises(ValueError, match="does not fit"):
            shape.check_generation(generation, size)
    with pytest.raises(ValueError, match="outside"):
        shape.check_result(0, 4)
    for bad in (Run(run="r", task="steps", pop=0, gens=1, evals=1), Run(run="r", task="steps", pop=1, gens=1,
                                                                        evals=2, n0=3)):
        with pytest.raises(ValueError, match="must be >= 1"):
            RunShape.of(bad)
    with pytest.raises(ValueError, match="unknown task"):
        RunShape.of(Run(run="r", task="swim", pop=1, gens=1, evals=1))


def test_verify_is_a_fraction():
    assert settings({"verify": 1.0})["verify"] == 1.0 and settings({})["verify"] == 0.1
    with pytest.raises(ValueError, match="verify is the fraction"):
        settings({"verify": 1.5})
