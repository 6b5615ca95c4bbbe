"""Campaigns: the file and its checks, the runs it makes in every stage, and vsr-campaign
on a real pool of nodes, killed in a later stage and resumed, against vsr-evolve's files."""
import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from ros_helpers import FILES, executable, key, output, processes_on_domain, start

from vsr_evolution.cli import campaign as campaign_cli
from vsr_evolution.deploy import folder as run_folder
from vsr_evolution.deploy.campaign import strays
from vsr_evolution.campaign.plan import FILE, PRESETS, STAGES, difference, parse, preset, read
from vsr_evolution.core.run import RunConfig
from vsr_msgs.msg import CampaignStatus
from vsr_msgs_py import topics
from vsr_sim.body import to_text

SMOKE = preset("smoke")
GOOD = {"tasks": ["steps", "carry"], "strategies": ["no-bo", "best-many"], "seeds": 2,
        "budget": {"pop": 4, "gens": 2, "evals": 5, "n0": 2}, "stages": ["evolution"], "in_flight": 2}


def campaign(**changes):
    return parse(GOOD | changes, "test.yaml")


def test_presets_parse_and_paper_is_the_papers_experiment():
    for name in PRESETS:
        preset(name)
    paper = preset("paper").runs()
    assert [sum(r.stage == stage for r in paper) for stage in STAGES] == [9 * 4 * 20, 20 * 4, 20 * 4 * 2]
    assert paper[0].config == RunConfig(task="simple", strategy="no-bo", seed=0)   # the paper's budget
    assert paper[720].config == RunConfig(task="simple", strategy="individual", seed=0, pop=36, gens=1, evals=500)
    # Each static task re-learns the bodies of all 4 tasks, Catch only its own: 9 x (3 + 3 + 3 + 4) per seed.
    assert [(r.config.task, r.config.pop) for r in paper[720:724]] == [
        ("simple", 36), ("steps", 36), ("carry", 36), ("catch", 9)]


def test_the_later_stages_learn_on_the_evolved_bodies():
    c = campaign(stages=list(STAGES), potential={"evals": 6}, **{"bo-effectiveness": {"evals": 7, "bodies": "best"}})
    runs = c.runs()
    potential = [r for r in runs if r.stage == "potential"]
    assert [str(r.folder) for r in potential] == [f"potential/{task}/individual/seed{seed}" for seed in (0, 1)
                                                  for task in ("steps", "simple", "carry")]   # own tasks first
    evolved = tuple((Path(f"evolution/{task}/{strategy}/seed1"),) for task in ("steps", "carry")
                    for strategy in ("no-bo", "best-many"))      # robot i: the best body of sources[i]
    assert all(r.sources == evolved for r in potential[3:])
    assert potential[4].config == RunConfig(task="simple", strategy="individual", seed=1, pop=4, gens=1, evals=6,
                                            n0=2)
    only_catch = campaign(tasks=["catch"], stages=list(STAGES), potential={"evals": 6},
                          **{"bo-effectiveness": {"evals": 7, "bodies": "best"}})
    assert [(r.config.task, r.config.pop) for r in only_catch.runs() if r.stage == "potential"][:4] == [
        ("catch", 2), ("simple", 2), ("steps", 2), ("carry", 2)]
    bo = [r for r in runs if r.stage == "bo-effectiveness"]
    assert [str(r.folder) for r in bo[:2]] == ["bo-effectiveness/steps/no-bo/seed0",
                                               "bo-effectiveness/steps/il-sl/seed0"]
    assert [(r.config.strategy, r.config.pop, r.config.gens, r.config.evals, r.config.teacher_samples)
            for r in bo[:2]] == [("no-bo", 2, 1, 7, 0), ("parent", 2, 2, 7, 5)]
    assert bo[0].sources == tuple(tuple(Path(f"evolution/steps/{k}/seed{s}") for s in (0, 1))
                                  for k in ("no-bo", "best-many"))
    bodies = {"evolution/steps/no-bo/seed0": (3.0, "33333/00000/00000/00000/00000"),
              "evolution/steps/no-bo/seed1": (3.5, "00000/33333/00000/00000/00000"),
              "evolution/steps/best-many/seed0": (9.0, "00000/00000/44444/00000/00000"),
              "evolution/steps/best-many/seed1": (9.0, "00000/00000/00000/44444/00000")}
    resolved = bo[1].resolved(lambda folder: bodies[str(folder)])
    assert resolved.config.bodies == "00000/33333/00000/00000/00000 00000/00000/44444/00000/00000"   # first of equals
    assert resolved.folder == bo[1].folder and resolved.jobs == 4
    given = campaign(stages=list(STAGES), potential={"evals": 6},
                     **{"bo-effectiveness": {"evals": 7, "bodies": ["33333,00000,00000,00000,00000"]}})
    fixed = [r for r in given.runs() if r.stage == "bo-effectiveness"][0]
    assert (fixed.sources, fixed.config.bodies, fixed.config.pop) == ((), "33333/00000/00000/00000/00000", 1)


def test_runs_seed_first_with_their_folders():
    runs = campaign().runs()
    assert [(r.config.seed, r.config.task, r.config.strategy) for r in runs] == [
        (s, t, k) for s in (0, 1) for t in ("steps", "carry") for k in ("no-bo", "best-many")]
    assert runs[3].folder == Path("evolution/carry/best-many/seed0")
    assert runs[3].config == RunConfig(task="carry", strategy="best-many", seed=0, pop=4, gens=2, evals=5, n0=2)
    assert runs[3].jobs == 8
    assert campaign(seeds=[7, 3]).seeds == (7, 3)


@pytest.mark.parametrize("changes, said", [
    ({"task": ["simple"]}, "unknown key 'task'"),
    ({"tasks": ["simple", "swim"]}, "unknown task 'swim' in tasks"),
    ({"strategies": ["best-all"]}, "unknown strategy 'best-all' in strategies"),
    ({"strategies": []}, "strategies must be a non-empty list"),
    ({"tasks": ["steps", "steps"]}, "tasks names one twice"),
    ({"budget": {"pop": 4, "evals": 5, "n0": 8}}, "budget: n0 = 8 is more than evals = 5"),
    ({"budget": {"pop": 0}}, "budget: pop must be a positive integer"),
    ({"budget": {"pop": "4"}}, "budget: parameter pop must be of type int"),
    ({"budget": {"seed": 3}}, "unknown budget key 'seed' (the campaign sets it per run)"),
    ({"budget": {"popsize": 3}}, "unknown budget key 'popsize'"),
    ({"seeds": 0}, "seeds must be"),
    ({"seeds": [1, 1]}, "seeds must be"),
    ({"seeds": [True]}, "seeds must be"),
    ({"in_flight": 0}, "in_flight must be a positive integer"),
    ({"stages": ["bo"]}, "unknown stage 'bo' in stages"),
    ({"stages": ["evolution", "potential"]}, "stage potential needs the key potential: a mapping of evals"),
    ({"stages": ["potential", "evolution"], "potential": {"evals": 9}}, "stages run in the order evolution, potential"),
    ({"stages": ["potential"], "potential": {"evals": 9}}, "add evolution to stages"),
    ({"potential": {"evals": 9}}, "key 'potential' gives the settings of a stage not in stages"),
    ({"stages": ["evolution", "potential"], "potential": {"evals": 1}}, "potential: evals must be an integer >= n0"),
    ({"stages": ["evolution", "potential"], "potential": {"evals": 9, "n0": 2}}, "a mapping of evals; got"),
    ({"stages": ["bo-effectiveness"], "bo-effectiveness": {"evals": 9, "bodies": "best"}}, "add it to stages"),
    ({"stages": ["evolution", "bo-effectiveness"], "bo-effectiveness": {"evals": 4, "bodies": "best"}},
     "evals = 4 is less than the budget's 5"),
    ({"stages": ["bo-effectiveness"], "bo-effectiveness": {"evals": 9, "bodies": ["00000/00000/00000/00000/00000"]}},
     "bo-effectiveness: body is empty"),
    ({"stages": ["bo-effectiveness"], "bo-effectiveness": {"evals": 9, "bodies": "all"}}, "bodies must be 'best' or"),
])
def test_a_bad_campaign_is_named(changes, said):
    with pytest.raises(ValueError, match="^test.yaml: ") as raised:
        campaign(**changes)
    assert said in str(raised.value)


def test_a_missing_key_and_a_file_that_is_not_yaml(tmp_path):
    with pytest.raises(ValueError, match="missing key 'in_flight'"):
        parse({k: v for k, v in GOOD.items() if k != "in_flight"}, "x")
    path = tmp_path / "c.yaml"
    path.write_text("tasks: [simple\n")
    with pytest.raises(ValueError, match="is not YAML"):
        read(path)
    with pytest.raises(ValueError, match="cannot read the campaign file"):
        read(tmp_path / "none.yaml")


def test_difference_names_the_first_setting():
    assert difference(campaign(), campaign()) == ""
    assert difference(campaign(), campaign(in_flight=3)) == "in_flight: 2 against 3"


def vsr_campaign(capsys, *args) -> tuple[int, str]:
    """vsr-campaign in this process, for input it refuses: its exit code and what it said."""
    with pytest.raises(SystemExit) as ended:
        campaign_cli.main(list(args))
    return ended.value.code, capsys.readouterr().err


def test_bad_input_starts_nothing_and_overwrites_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(GOOD | {"tasks": ["swim"]}))
    code, said = vsr_campaign(capsys, str(bad), "--out", str(tmp_path / "new"))
    assert code == 2 and "unknown task 'swim' in tasks" in said
    assert not (tmp_path / "new").exists()

    code, said = vsr_campaign(capsys, "--resume", str(tmp_path))  # not a campaign's folder
    assert code == 2 and f"{tmp_path} is not a campaign's folder: it has no {FILE}" in said

    folder = tmp_path / "campaign"
    folder.mkdir()
    (folder / FILE).write_text(yaml.safe_dump(SMOKE.as_dict()))
    before = (folder / FILE).read_bytes()
    code, said = vsr_campaign(capsys, "smoke", "--out", str(folder))
    assert code == 2 and f"--resume {folder} goes on with it" in said
    good = tmp_path / "good.yaml"
    good.write_text(yaml.safe_dump(GOOD))
    code, said = vsr_campaign(capsys, "--resume", str(folder), str(good))  # another campaign file
    assert code == 2 and "is a campaign of other settings than" in said
    assert "tasks: ['steps'] against ['steps', 'carry']" in said
    code, said = vsr_campaign(capsys, str(good), "--out", str(tmp_path))  # a folder with other things in it
    assert code == 2 and "is not empty" in said
    assert (folder / FILE).read_bytes() == before and sorted(p.name for p in folder.iterdir()) == [FILE]


def test_an_out_that_is_a_file_or_an_unreadable_key_starts_nothing(tmp_path, capsys, monkeypatch):
    (tmp_path / "file").write_text("")
    code, said = vsr_campaign(capsys, "smoke", "--out", str(tmp_path / "file"))
    assert code == 2 and "is a file" in said
    monkeypatch.setenv("VSR_KEY", str(tmp_path / "no-key"))
    code, said = vsr_campaign(capsys, "smoke", "--out", str(tmp_path / "new"))
    assert code == 2 and "cannot read a deployment key" in said and not (tmp_path / "new").exists()


def test_folders_the_plan_does_not_name_are_strays(tmp_path):
    runs = SMOKE.runs()
    for folder in [runs[0].folder, runs[-1].folder, "potential/steps/no-bo/seed1", "evolution/steps/x/seed9"]:
        (tmp_path / folder / run_folder.BAG).mkdir(parents=True)
    (tmp_path / "analysis" / "a" / "b" / "seed1").mkdir(parents=True)          # no bag: not a run
    assert strays(tmp_path, runs) == [tmp_path / "evolution/steps/x/seed9",
                                                   tmp_path / "potential/steps/no-bo/seed1"]


def test_a_campaign_file_reads_numbers_as_ros_does(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(GOOD | {"budget": {}}).replace("budget: {}", "budget: {il_sigma: 1e-3}"))
    assert read(path).budget["il_sigma"] == 0.001       # YAML 1.1 alone would make it a string


def smoke_args(run) -> list[str]:
    c = run.config
    return ["--task", c.task, "--strategy", c.strategy, "--pop", str(c.pop), "--gens", str(c.gens),
            "--evals", str(c.evals), "--n0", str(c.n0), "--seed", str(c.seed), "--bodies", c.bodies,
            "--teacher-samples", str(c.teacher_samples)]


@pytest.fixture(scope="module")
def references(tmp_path_factory) -> dict:
    """vsr-evolve's folder for each run of the smoke campaign, evolved side by side: the
    evolution stage's first, then the later stages' on the bodies they give."""
    folders = {}

    def evolve(runs):
        evolving = [subprocess.Popen([executable("vsr-evolve"), *smoke_args(run), "--out", str(folders[run.folder])],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for run in runs]
        assert [process.wait(timeout=600) for process in evolving] == [0] * len(evolving)
    for stage in STAGES[:2]:
        runs = [run for run in SMOKE.runs() if (run.stage == "evolution") == (stage == "evolution")]
        runs = [run.resolved(lambda source: best_of(folders[source])) for run in runs]
        folders |= {run.folder: tmp_path_factory.mktemp("evolved") for run in runs}
        evolve(runs)
    return folders


def best_of(folder: Path) -> tuple[float, str]:
    result = json.loads((folder / "result.json").read_text())
    return result["q_star"], to_text(np.array(result["body"]))


def same_as_evolve(folder: Path, references: dict) -> None:
    assert len(references) == len(SMOKE.runs())
    for run, reference in references.items():
        assert [(folder / run / f).read_bytes() for f in FILES] == [(reference / f).read_bytes() for f in FILES], run


@pytest.mark.slow
def test_the_smoke_campaign_killed_and_resumed_gives_vsr_evolves_files_its_analysis_and_progress(
        tmp_path, references, ros_context, executor, ros_domain, monkeypatch):
    """All three stages, two runs at once, on one pool of 1 learner and 2 workers. SIGKILL
    once the evolution stage is done and a later stage's run is in flight; --resume keeps
    the finished runs as they are and ends with vsr-evolve's files, and the analysis of
    every stage, though its learner and a worker are killed while it learns (the campaign
    starts them again, and the managers take the new learner for new). A watcher hears
    the campaign's progress on /vsr/campaign, signed. A finished run's bag is read again
    only once its files change."""
    node = rclpy.create_node("watcher", context=ros_context)
    heard = []
    node.create_subscription(CampaignStatus, topics.CAMPAIGN, heard.append, topics.CAMPAIGN_QOS)
    executor.add_node(node)
    folder = tmp_path / "c"
    process = start([executable("vsr-campaign"), "smoke", "--out", str(folder), "--workers", "2"])
    runs = SMOKE.runs()
    evolved = [folder / run.folder / "result.json" for run in runs if run.stage == "evolution"]

    def in_flight() -> list:
        """The later stages' runs with a bag and no files yet."""
        return [run.folder for run in runs if run.stage != "evolution" and (folder / run.folder / "bag").exists()
                and not (folder / run.folder / "result.json").exists()]
    deadline = time.monotonic() + 600
    while not (all(map(Path.exists, evolved)) and in_flight()) and process.poll() is None \
            and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    assert process.poll() is None, output(process)
    kept = [path.stat().st_mtime_ns for path in evolved]
    os.kill(process.pid, signal.SIGKILL)            # its nodes run in sessions of their own and end with it
    process.wait()
    going = in_flight()
    while processes_on_domain(ros_domain) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    assert processes_on_domain(ros_domain) == {}
    assert max(msg.runs_in_flight for msg in heard) == 2
    def joined() -> int:
        """The learners the runs' managers heard join, in this session and the first (their
        action is <learner>/learn; the managers hear workers join too)."""
        return sum(log.read_text().count("/learn joined") for log in folder.glob("*/*/*/seed*/nodes.log"))
    resumed, before, killed = start([executable("vsr-campaign"), "--resume", str(folder), "--workers", "2"]), \
        joined(), []
    while resumed.poll() is None and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
        if not killed and joined() > before:        # a manager with jobs to give knows the learner
            nodes = processes_on_domain(ros_domain)
            killed = [pid for pid, command in sorted(nodes.items()) if "vsr-learner" in command][:1] + \
                [pid for pid, command in sorted(nodes.items()) if "vsr-worker" in command][:1]
            for pid in killed:
                os.kill(pid, signal.SIGKILL)
    assert resumed.wait(timeout=60) == 0, output(resumed) + (folder / "nodes.log").read_text()
    assert len(killed) == 2
    for _ in range(20):                             # the last status, if it is still on its way
        executor.spin_once(timeout_sec=0.05)
    said = output(resumed)
    done = int(re.search(rf"campaign {folder}: 7 runs, (\d+) finished, \d+ to run", said).group(1))
    assert "learner 0 ended (exit -9); starting another (1 of 5)" in said and \
        re.search(r"worker \d ended \(exit -9\); starting another \(1 of 5\)", said), said
    managers = "".join((folder / run.folder / "nodes.log").read_text() for run in runs
                       if (folder / run.folder / "nodes.log").exists())
    assert re.search(r"learner \S+ started again; \d+ of its jobs go to others", managers), managers
    assert 2 <= done < 7 and [path.stat().st_mtime_ns for path in evolved] == kept
    assert going                                    # each went on from its bag, in a second file of it (or,
    for run in going:                               # killed before its run was in its bag, started afresh)
        assert (folder / run / "bag" / "bag_1.mcap").exists() or f"{folder / run / 'bag'} held no run" in said, said
    same_as_evolve(folder, references)
    assert yaml.safe_load((folder / FILE).read_text()) == SMOKE.as_dict()

    analysis = folder / "analysis"
    rows = (analysis / "runs.csv").read_text().splitlines()
    assert len(rows) == 3 and "evolution/steps/best-one/seed1" in rows[1]
    potential = (analysis / "potential.csv").read_text().splitlines()
    assert len(potential) == 7 and potential[1].startswith("steps,carry,best-one,1,")
    for row in potential[1:]:                       # each robot's source: its strategy's evolution run
        strategy, evolved_q_star = row.split(",")[2], float(row.split(",")[-1])
        assert evolved_q_star == json.loads((folder / f"evolution/steps/{strategy}/seed1/result.json").read_text())[
            "q_star"], row
    curves = (analysis / "bo_effectiveness.csv").read_text().splitlines()
    assert len(curves) == 1 + 3 * 4 and {row.split(",")[1] for row in curves[1:]} == {"No-BO", "IL", "SL"}
    for png in ("qstar_steps.png", "potential.png", "bo_effectiveness_steps.png"):
        assert (analysis / png).read_bytes()[:4] == b"\x89PNG"
    summary = (analysis / "summary.md").read_text()
    assert "## Potential and transfer" in summary and "## BO effectiveness" in summary
    assert "runs 7/7 (0 in flight), jobs 20/20, episodes 66" in said
    assert heard and all(key().verify(msg) for msg in heard)
    last = heard[-1]
    assert (last.runs_done, last.runs_in_flight, last.runs_total, last.jobs_done, last.jobs_total, last.episodes) == \
        (7, 0, 7, 20, 20, 66)
    assert last.campaign == str(folder.resolve()) and last.episodes_per_s > 0 and last.eta == 0.0

    first = runs[0]
    out = run_folder.RunFolder(folder / first.folder)
    assert all((folder / run.folder / run_folder.FINISHED).exists() for run in runs)
    with monkeypatch.context() as patched:
        patched.setattr(run_folder, "read_run", lambda *_, **__: pytest.fail("a marked bag was read"))
        assert out.finished(first.config) == out.episodes()
        bag_file = next(out.bag.glob("*.mcap"))
        os.utime(bag_file, ns=(bag_file.stat().st_atime_ns, bag_file.stat().st_mtime_ns + 1))
        with pytest.raises(pytest.fail.Exception, match="a marked bag was read"):
            out.finished(first.config)      # changed: read again
    assert out.finished(first.config) == out.episodes()
    assert out.marked(first.config)      # marked again, as its files are now
