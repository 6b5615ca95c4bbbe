"""The patched Evolution Gym (tools/evogym-fixed-points.patch) computes the same physics as
upstream, bit for bit: whole trajectories of the same episodes, each build in its own
process, compared with == on the float64 arrays; and the reference run's files."""
import filecmp
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vsr_evolution.core.genotype import random_body
from vsr_sim.body import ACTUATORS, EMPTY, has_diagonal_contact
from vsr_sim.tasks import TASKS

ROOT = Path(__file__).resolve().parents[1]
BUILDS = {name: ROOT / ".venv" / "evogym" / name for name in ("upstream", "patched")}
CATCH_OFFSETS = [(-6, 0), (4, 5), (-1, 3), (2, 1)]
PARTS = 2                    # processes of each build
# With the random brain of seed 7 this body folds onto itself: after 181 steps of Simple
# the simulator reports it unstable.
UNSTABLE = {"task": "simple", "seed": 7,
            "body": [[2, 0, 0, 0, 0], [3, 4, 2, 3, 0], [2, 3, 1, 4, 0], [4, 0, 4, 0, 0], [3, 0, 0, 0, 0]]}


def env_for(build: str) -> dict:
    if not (BUILDS[build] / "evogym").is_dir():
        pytest.fail(f"{BUILDS[build]} is missing: run make setup")
    path = filter(None, [str(BUILDS[build]), os.environ.get("PYTHONPATH")])
    return {**os.environ, "PYTHONPATH": os.pathsep.join(path)}


def has_hole(body: np.ndarray) -> bool:
    """An empty cell that no path of empty cells joins to the border."""
    outside = np.pad(body == EMPTY, 1, constant_values=True)
    reached = np.zeros_like(outside)
    reached[0, :] = reached[-1, :] = reached[:, 0] = reached[:, -1] = True
    while True:
        grown = reached.copy()
        grown[1:] |= reached[:-1]
        grown[:-1] |= reached[1:]
        grown[:, 1:] |= reached[:, :-1]
        grown[:, :-1] |= reached[:, 1:]
        grown &= outside
        if np.array_equal(grown, reached):
            return bool((outside & ~reached).any())
        reached = grown


def cases() -> list[dict]:
    """30 random valid bodies over the four tasks (Catch at several offsets), with random
    brains and constant actions; holes, diagonal-only contacts and every voxel type among
    them; two worlds with a part that is fixed at one end only; and a body that goes
    unstable."""
    rng = np.random.default_rng(20261216)
    holes, diagonals, others = [], [], []
    while len(holes) < 4 or len(diagonals) < 4 or len(others) < 22:
        body = random_body(rng)
        # (a diagonal-only contact of a 4-connected body always encloses a hole too)
        kind = diagonals if has_diagonal_contact(body) else holes if has_hole(body) else others
        if len(kind) < (22 if kind is others else 4):
            kind.append(body)
    bodies = others + holes + diagonals
    out = []
    for i, body in enumerate(bodies):
        case = {"task": TASKS[i % 4], "body": body.tolist()}
        if case["task"] == "catch":
            case["catch_offset"] = CATCH_OFFSETS[(i // 4) % len(CATCH_OFFSETS)]
        if i % 3 == 2:
            case["action"] = [0.6, 1.6, 1.0][(i // 3) % 3]
        else:
            case["seed"] = i
        out.append(case)
    # Worlds with edges between fixed and free points (a chain hanging from the sky).
    out.append({"task": "simple", "body": bodies[0].tolist(), "seed": 1, "hanging": [8, 9]})
    out.append({"task": "carry", "body": bodies[1].tolist(), "action": 1.6, "hanging": [14, 12]})
    out.append(UNSTABLE)
    return out


def test_cases_cover_what_they_claim():
    all_bodies = np.array([c["body"] for c in cases()])
    assert sum(has_hole(b) for b in all_bodies) >= 4
    assert sum(has_diagonal_contact(b) for b in all_bodies) >= 4
    assert set(np.unique(all_bodies)) == {0, 1, 2, 3, 4}
    assert all(np.isin(b, ACTUATORS).any() for b in all_bodies)
    assert {tuple(c["catch_offset"]) for c in cases() if c["task"] == "catch"} == set(CATCH_OFFSETS)
    assert has_hole(np.array([[1, 1, 1, 0, 0], [1, 0, 1, 0, 0], [1, 1, 3, 0, 0]] + [[0] * 5] * 2))
    assert not has_hole(np.array([[1, 1, 1, 0, 0], [1, 0, 0, 0, 0], [1, 1, 3, 0, 0]] + [[0] * 5] * 2))


@pytest.mark.slow
def test_patched_trajectories_equal_upstream(tmp_path):
    spec = tmp_path / "cases.json"
    spec.write_text(json.dumps(cases()))
    script = ROOT / "tests" / "trajectories.py"
    # Upstream's episodes cost most of the time: two processes of each build share the cases.
    runs = {(build, k): subprocess.Popen([sys.executable, str(script), str(spec), str(tmp_path / f"{build}{k}.npz"),
                                          str(k), str(PARTS)], env=env_for(build), stderr=subprocess.PIPE, text=True)
            for build in BUILDS for k in range(PARTS)}
    for (build, k), process in runs.items():
        _, err = process.communicate(timeout=900)
        assert process.returncode == 0, f"{build} part {k}: {err[-2000:]}"
    upstream, patched = ({key: part[key] for k in range(PARTS) for part in [np.load(tmp_path / f"{build}{k}.npz")]
                          for key in part.files} for build in BUILDS)
    assert len(upstream) == 4 * len(cases())
    assert sorted(upstream) == sorted(patched)
    for key in upstream:
        assert upstream[key].dtype == patched[key].dtype and upstream[key].shape == patched[key].shape, key
        assert np.array_equal(upstream[key], patched[key]), f"{key} differs"
    times = [int(upstream[f"{i}/time"]) for i in range(len(cases()))]
    assert times[-1] < 500, "the unstable body no longer goes unstable"
    assert times[:-1].count(500) >= len(times) - 3
    # The worlds move (a test of two frozen worlds would pass too); a constant action of 1
    # is no actuation, so a few robots only settle.
    assert all(np.abs(upstream[f"{i}/vel"]).max() > 0 for i in range(len(times)))
    moved = [np.abs(upstream[f"{i}/pos"][-1] - upstream[f"{i}/pos"][0]).max() > 0.1 for i in range(len(times))]
    assert sum(moved) >= 0.75 * len(moved), moved


@pytest.mark.slow
def test_reference_run_is_byte_identical_with_either_build(tmp_path):
    runs = {build: subprocess.Popen([str(Path(sys.executable).parent / "vsr-evolve"), "--task", "carry",
                                     "--strategy", "best-many", "--pop", "2", "--gens", "2", "--evals", "4",
                                     "--n0", "2", "--seed", "5", "--jobs", "2", "--out", str(tmp_path / build)],
                                    env=env_for(build), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            for build in BUILDS}
    for build, process in runs.items():
        _, err = process.communicate(timeout=900)
        assert process.returncode == 0, f"{build}: {err[-2000:]}"
    for build in BUILDS:
        evogym = "evogym 2.0.0+fixedpoints." if build == "patched" else "evogym 2.0.0\n"
        assert evogym in (tmp_path / build / "run.log").read_text(), build
    for name in ("generations.csv", "result.json"):
        assert filecmp.cmp(tmp_path / "upstream" / name, tmp_path / "patched" / name, shallow=False), name
