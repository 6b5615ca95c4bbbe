"""The console scripts as a user runs them: same command and seed, identical files."""
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import pytest

BIN = os.path.join(sys.prefix, "bin")
RUN = ["--task", "steps", "--strategy", "best-one", "--pop", "3", "--gens", "2", "--evals", "3",
       "--n0", "2", "--seed", "1"]


def run(*args, ok=True):
    result = subprocess.run([os.path.join(BIN, args[0]), *args[1:]], capture_output=True, text=True,
                            timeout=900)
    if ok:
        assert result.returncode == 0, result.stderr
    return result


@pytest.mark.slow
def test_vsr_evolve_repeats_byte_for_byte_with_any_number_of_jobs(tmp_path):
    outputs = []
    with ThreadPoolExecutor(2) as pool:                 # side by side, to save time
        results = list(pool.map(lambda name, jobs: run("vsr-evolve", *RUN, "--out", str(tmp_path / name),
                                                       "--jobs", jobs), "ac", "12"))
    for name, result in zip("ac", results):
        assert "generation 2/2: best q" in result.stdout and "ETA" in result.stdout
        assert "18/18" in result.stderr and "episode/s" in result.stderr   # a bar of episodes
        outputs.append([(tmp_path / name / f).read_bytes() for f in ("generations.csv", "result.json")])
    assert outputs[0] == outputs[1]
    lines = outputs[0][0].decode().splitlines()
    assert lines[0] == "generation,best_q,median_q,diversity,episodes,unstable" and len(lines) == 3
    assert lines[2].split(",")[4] == "18"                 # episodes so far
    assert "host" in (tmp_path / "a" / "run.log").read_text()


def test_vsr_evolve_names_bad_options(tmp_path):
    result = run("vsr-evolve", "--strategy", "best-two", "--out", str(tmp_path), ok=False)
    assert result.returncode == 2 and "unknown strategy 'best-two'" in result.stderr
    result = run("vsr-evolve", "--evals", "2", "--task", "swim", "--out", str(tmp_path), ok=False)
    assert result.returncode == 2 and "n0 must be at most evals" in result.stderr and "unknown task 'swim'" \
        in result.stderr
    result = run("vsr-evolve", "--on-instability", "halt", "--out", str(tmp_path), ok=False)
    assert result.returncode == 2 and "on_instability must be one of go-on, stop, got 'halt'" in result.stderr


def test_vsr_evolve_replaces_nothing_unless_told(tmp_path):
    (tmp_path / "generations.csv").write_text("hours of work\n")
    refused = run("vsr-evolve", *RUN, "--out", str(tmp_path), ok=False)
    assert refused.returncode == 2 and f"--out {tmp_path} is not empty (generations.csv)" in refused.stderr
    assert "--overwrite" in refused.stderr and "--resume" not in refused.stderr
    assert (tmp_path / "generations.csv").read_text() == "hours of work\n"
    run("vsr-evolve", *RUN, "--out", str(tmp_path), "--overwrite")
    assert (tmp_path / "generations.csv").read_text().startswith("generation,best_q")
    (tmp_path / "file").write_text("")
    assert "is a file, not a folder" in run("vsr-evolve", "--out", str(tmp_path / "file"), ok=False).stderr


def test_vsr_episode_prints_q():
    result = run("vsr-episode", "--task", "steps", "--seed", "3")
    assert result.stdout.startswith("q: ")
    assert result.stdout == run("vsr-episode", "--task", "steps", "--seed", "3").stdout
    bad = run("vsr-episode", "--body", "11111/00000/00000/00000/00000", ok=False)
    assert bad.returncode == 2 and "no actuator" in bad.stderr


def test_vsr_learn_writes_every_sample(tmp_path):
    out = tmp_path / "samples.csv"
    result = run("vsr-learn", "--task", "steps", "--body", "00000/33333/30003/30003/40004",
                 "--evals", "3", "--n0", "2", "--out", str(out))
    rows = out.read_text().splitlines()
    assert rows[0] == "sample,q,best_q" and len(rows) == 4
    assert result.stdout.strip() == f"best q: {rows[-1].split(',')[2]}"
