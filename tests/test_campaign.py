"""Campaigns: the file and its checks, the runs it makes in every stage, and vsr-campaign
on a real pool of nodes, killed in a later stage and resumed, against vsr-evolve's files."""
import contextlib
import json
import os
import pty
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from ros_helpers import FILES, executable, key, output, processes_on_domain, spinning, start

from vsr_evolution.campaign.plan import FILE, PRESETS, STAGES, Campaign, parse, preset
from vsr_evolution.cli import campaign as campaign_cli
from vsr_evolution.core.run import RunConfig
from vsr_evolution.deploy import folder as run_folder
from vsr_evolution.deploy.campaign import strays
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
    authors = campaign(budget={"pop": 4, "gens": 2, "evals": 5, "n0": 2, "profile": "authors",
                               "on_instability": "stop"}).runs()
    assert {(r.config.profile, r.config.on_instability, r.config.similar_ties) for r in authors} == {
        ("authors", "stop", "fitness")}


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
    ({"budget": {"profile": "gecco"}}, "budget: unknown profile 'gecco'; choose one of paper, authors"),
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
        Campaign.load(path)
    with pytest.raises(ValueError, match="cannot read the campaign file"):
        Campaign.load(tmp_path / "none.yaml")


def test_difference_names_the_first_setting():
    assert campaign().diff(campaign()) == ""
    assert campaign().diff(campaign(in_flight=3)) == "in_flight: 2 against 3"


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


def test_a_folder_written_before_the_rules_keeps_the_rules_of_its_time(tmp_path):
    campaign = preset("smoke")
    campaign.save(tmp_path)
    assert Campaign.saved(tmp_path) == campaign and campaign.budget["on_instability"] == "go-on"
    old = campaign.as_dict()
    old["budget"] = {k: v for k, v in old["budget"].items() if k not in ("profile", "on_instability", "similar_ties")}
    (tmp_path / FILE).write_text(yaml.safe_dump(old, sort_keys=False))
    resumed = Campaign.saved(tmp_path)
    assert {k: resumed.budget[k] for k in ("profile", "on_instability", "similar_ties")} == {
        "profile": "paper", "on_instability": "stop", "similar_ties": "index"}
    assert all(r.config.on_instability == "stop" for r in resumed.runs())


def test_a_campaign_file_reads_numbers_as_ros_does(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(GOOD | {"budget": {}}).replace("budget: {}", "budget: {il_sigma: 1e-3}"))
    assert Campaign.load(path).budget["il_sigma"] == 0.001       # YAML 1.1 alone would make it a string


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

BOTH_SESSIONS = 420             # seconds; the tests' timeout is 600


@dataclass
class KilledAndResumed:
    """What the smoke campaign, killed and resumed, left and said (see `killed_and_resumed`)."""
    folder: Path
    heard_first: list       # CampaignStatus messages on /vsr/campaign before the SIGKILL
    heard: list             # and all of them, of both sessions
    left: dict              # processes on the domain once the SIGKILLed session's nodes had time to end
    going: list             # the later stages' runs in flight at the SIGKILL
    evolved: list           # the evolution stage's result.json files, all there at the SIGKILL
    kept: list              # and their mtimes then
    killed: list            # command lines of the nodes SIGKILLed while the resumed session learned
    said: str               # what the resumed session printed


@pytest.fixture(scope="module")
def killed_and_resumed(tmp_path_factory, module_domain) -> KilledAndResumed:
    """The smoke campaign, run once for the tests below: all three stages, two runs at once,
    on one pool of 1 learner and 2 workers. SIGKILLed once the evolution stage is done and a
    later stage's run is in flight, then --resume'd; its learner and a worker are SIGKILLed
    while it learns. A watcher hears the progress on /vsr/campaign. The fixture fails (its
    tests error) if the first session ends or stalls before the SIGKILL, or the resumed one
    does not end with 0 within the BOTH_SESSIONS seconds both sessions have (about 50 here;
    a stalled one's processes print their stacks into the failure, with the runs' logs)."""
    folder = tmp_path_factory.mktemp("campaign") / "c"
    runs = SMOKE.runs()
    evolved = [folder / run.folder / "result.json" for run in runs if run.stage == "evolution"]

    def in_flight() -> list:
        """The later stages' runs with a bag and no files yet."""
        return [run.folder for run in runs if run.stage != "evolution" and (folder / run.folder / "bag").exists()
                and not (folder / run.folder / "result.json").exists()]

    def joined() -> int:
        """The learners the runs' managers heard join, in this session and the first (their
        action is <learner>/learn; the managers hear workers join too)."""
        return sum(log.read_text().count("/learn joined") for log in folder.glob("*/*/*/seed*/nodes.log"))
    started = []
    with spinning(module_domain) as (context, executor):
        node = rclpy.create_node("watcher", context=context)
        heard = []
        node.create_subscription(CampaignStatus, topics.CAMPAIGN, heard.append, topics.CAMPAIGN_QOS)
        executor.add_node(node)
        try:
            process = start([executable("vsr-campaign"), "smoke", "--out", str(folder), "--workers", "2"])
            started.append(process)
            deadline = time.monotonic() + BOTH_SESSIONS
            while not (all(map(Path.exists, evolved)) and in_flight()):
                assert process.poll() is None, "the campaign ended before the kill:\n" + output(process)
                assert time.monotonic() < deadline, "no later stage's run in flight in time:\n" + \
                    stalled(process, folder, module_domain)
                executor.spin_once(timeout_sec=0.1)
            kept = [path.stat().st_mtime_ns for path in evolved]
            os.kill(process.pid, signal.SIGKILL)        # its nodes run in sessions of their own and end with it
            process.wait()
            going = in_flight()
            while processes_on_domain(module_domain) and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
            left, heard_first = processes_on_domain(module_domain), list(heard)
            for pid in left:                            # for test_a_sigkilled_campaign_takes_its_nodes_with_it
                with contextlib.suppress(ProcessLookupError):   # to fail alone, the resumed session runs without them
                    os.kill(pid, signal.SIGKILL)
            resumed, before, killed = start([executable("vsr-campaign"), "--resume", str(folder), "--workers", "2"]), \
                joined(), []
            started.append(resumed)
            while resumed.poll() is None and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
                if not killed and joined() > before:    # a manager with jobs to give knows the learner
                    nodes = sorted(processes_on_domain(module_domain).items())
                    killed = [(pid, command) for pid, command in nodes if "vsr-learner" in command][:1] + \
                        [(pid, command) for pid, command in nodes if "vsr-worker" in command][:1]
                    for pid, _ in killed:
                        os.kill(pid, signal.SIGKILL)
            if resumed.poll() is None:
                raise AssertionError("the resumed campaign did not end in time:\n" +
                                     stalled(resumed, folder, module_domain))
            assert resumed.returncode == 0, f"the resumed campaign's exit: {resumed.returncode}\n" + \
                output(resumed) + (folder / "nodes.log").read_text()
            for _ in range(20):                         # the last status, if it is still on its way
                executor.spin_once(timeout_sec=0.05)
        finally:
            for process in started:
                if process.poll() is None:
                    os.killpg(process.pid, signal.SIGKILL)
                    process.wait()
    return KilledAndResumed(folder=folder, heard_first=heard_first, heard=heard, left=left, going=going,
                            evolved=evolved, kept=kept, killed=[command for _, command in killed], said=output(resumed))


def stalled(campaign, folder: Path, domain: int) -> str:
    """What a campaign that stalled says: the stacks of its threads and of its nodes' (SIGUSR1
    has each print them), its output and the last lines of every log in its folder."""
    for pid in [campaign.pid, *processes_on_domain(domain)]:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGUSR1)
    time.sleep(3)
    logs = "".join(f"\n== {log.relative_to(folder)}:\n" + "\n".join(log.read_text().splitlines()[-40:])
                   for log in sorted(folder.rglob("*.log")))
    return output(campaign) + logs


def finished_runs(folder: Path, said: str) -> int:
    """How many runs the resumed session found finished, by its first line."""
    found = re.search(rf"campaign {re.escape(str(folder))}: 7 runs, (\d+) finished, \d+ to run", said)
    assert found, said
    return int(found[1])


@pytest.mark.slow
def test_the_resumed_smoke_campaign_gives_vsr_evolves_files(references, killed_and_resumed):
    """Every run of all three stages ends with vsr-evolve's files, though the campaign was
    killed in a later stage and its learner and a worker while it went on."""
    same_as_evolve(killed_and_resumed.folder, references)


@pytest.mark.slow
def test_a_sigkilled_campaign_takes_its_nodes_with_it(killed_and_resumed):
    """Its nodes run in sessions of their own, yet none outlives it."""
    assert killed_and_resumed.left == {}


@pytest.mark.slow
def test_the_campaign_runs_two_runs_at_once(killed_and_resumed):
    """in_flight: 2 of the smoke campaign, as its first session said on /vsr/campaign."""
    assert max((msg.runs_in_flight for msg in killed_and_resumed.heard_first), default=0) == 2


@pytest.mark.slow
def test_the_resume_finds_the_runs_finished_before_the_kill(killed_and_resumed):
    """Killed after the evolution stage: its two runs at least are finished, not all seven."""
    assert 2 <= finished_runs(killed_and_resumed.folder, killed_and_resumed.said) < 7


@pytest.mark.slow
def test_the_resume_leaves_the_finished_runs_files_as_they_are(killed_and_resumed):
    """The evolution stage's result.json files are not written again."""
    assert [path.stat().st_mtime_ns for path in killed_and_resumed.evolved] == killed_and_resumed.kept


@pytest.mark.slow
def test_the_runs_in_flight_at_the_kill_go_on_from_their_bags(killed_and_resumed):
    """Each went on from its bag, in a second file of it (or, killed before its run was in
    its bag, started afresh)."""
    folder, said = killed_and_resumed.folder, killed_and_resumed.said
    assert killed_and_resumed.going
    for run in killed_and_resumed.going:
        assert (folder / run / "bag" / "bag_1.mcap").exists() or f"{folder / run / 'bag'} held no run" in said, said


@pytest.mark.slow
def test_the_campaign_starts_a_killed_learner_again(killed_and_resumed):
    """SIGKILLed while the resumed session learns: its pool starts another (1 of 5 restarts)."""
    assert any("vsr-learner" in command for command in killed_and_resumed.killed), "no learner was killed"
    said = killed_and_resumed.said
    assert "learner 0 ended (killed by SIGKILL); starting another (1 of 5)" in said, said


@pytest.mark.slow
def test_the_campaign_starts_a_killed_worker_again(killed_and_resumed):
    """SIGKILLed while the resumed session learns: its pool starts another (1 of 5 restarts)."""
    assert any("vsr-worker" in command for command in killed_and_resumed.killed), "no worker was killed"
    assert re.search(r"worker \d ended \(killed by SIGKILL\); starting another \(1 of 5\)", killed_and_resumed.said), \
        killed_and_resumed.said


@pytest.mark.slow
def test_the_managers_take_the_started_again_learner_for_new(killed_and_resumed):
    """A manager that knew the killed learner sees that the one of its name is new, and
    gives the jobs the old one had to others."""
    folder = killed_and_resumed.folder
    managers = "".join((folder / run.folder / "nodes.log").read_text() for run in SMOKE.runs()
                       if (folder / run.folder / "nodes.log").exists())
    assert re.search(r"learner \S+ started again; \d+ of its jobs go to others", managers), managers


@pytest.mark.slow
def test_the_resume_keeps_the_campaign_file(killed_and_resumed):
    """--resume goes on with the campaign's own settings, and writes them as they were."""
    assert yaml.safe_load((killed_and_resumed.folder / FILE).read_text()) == SMOKE.as_dict()


@pytest.mark.slow
def test_the_analysis_has_a_row_per_evolution_run(killed_and_resumed):
    """The campaign analyses its runs when they are done: runs.csv, a header and two runs."""
    rows = (killed_and_resumed.folder / "analysis" / "runs.csv").read_text().splitlines()
    assert len(rows) == 3 and "evolution/steps/best-one/seed1" in rows[1]


@pytest.mark.slow
def test_the_potential_analysis_has_a_row_per_robot(killed_and_resumed):
    """Each evolution run's best body re-learned on each of the 3 tasks: 6 rows, own task last."""
    potential = (killed_and_resumed.folder / "analysis" / "potential.csv").read_text().splitlines()
    assert len(potential) == 7 and potential[1].startswith("steps,carry,best-one,1,")


@pytest.mark.slow
def test_each_robots_evolved_q_star_is_its_sources(killed_and_resumed):
    """A robot's source is its strategy's evolution run: its row gives that run's q*."""
    folder = killed_and_resumed.folder
    rows = (folder / "analysis" / "potential.csv").read_text().splitlines()[1:]
    assert rows
    for row in rows:
        strategy, evolved_q_star = row.split(",")[2], float(row.split(",")[-1])
        assert evolved_q_star == json.loads((folder / f"evolution/steps/{strategy}/seed1/result.json").read_text())[
            "q_star"], row


@pytest.mark.slow
def test_the_bo_effectiveness_analysis_has_the_curves_of_no_bo_il_and_sl(killed_and_resumed):
    """A median curve of 4 iterations for each of No-BO, IL and SL."""
    curves = (killed_and_resumed.folder / "analysis" / "bo_effectiveness.csv").read_text().splitlines()
    assert len(curves) == 1 + 3 * 4 and {row.split(",")[1] for row in curves[1:]} == {"No-BO", "IL", "SL"}


@pytest.mark.slow
@pytest.mark.parametrize("png", ["qstar_steps.png", "potential.png", "bo_effectiveness_steps.png"])
def test_the_analysis_draws_each_stage(killed_and_resumed, png):
    """A figure of each of the three stages."""
    assert (killed_and_resumed.folder / "analysis" / png).read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_the_summary_has_the_later_stages(killed_and_resumed):
    """summary.md has a section for each later stage besides the evolution's."""
    summary = (killed_and_resumed.folder / "analysis" / "summary.md").read_text()
    assert "## Potential and transfer" in summary and "## BO effectiveness" in summary


@pytest.mark.slow
def test_the_resumed_campaign_prints_its_end(killed_and_resumed):
    """Its last progress line counts every run and job of both sessions, and their episodes."""
    assert "runs 7/7 (0 in flight), jobs 20/20, episodes 66" in killed_and_resumed.said, killed_and_resumed.said


@pytest.mark.slow
def test_the_campaigns_progress_is_signed(killed_and_resumed):
    """Every status on /vsr/campaign, of both sessions, carries the deployment key's signature."""
    heard = killed_and_resumed.heard
    assert heard and all(key().verify(msg) for msg in heard)


@pytest.mark.slow
def test_the_last_progress_on_campaign_is_the_end(killed_and_resumed):
    """The last status on /vsr/campaign: all done, nothing in flight, no time left."""
    assert killed_and_resumed.heard, "nothing heard on /vsr/campaign"
    last = killed_and_resumed.heard[-1]
    assert (last.runs_done, last.runs_in_flight, last.runs_total, last.jobs_done, last.jobs_total, last.episodes) == \
        (7, 0, 7, 20, 20, 66)
    assert last.campaign == str(killed_and_resumed.folder.resolve()) and last.episodes_per_s > 0 and last.eta == 0.0


@pytest.mark.slow
def test_every_run_is_marked_finished(killed_and_resumed):
    """Each run folder has its finished marker, so a later --resume need not read its bag."""
    folder = killed_and_resumed.folder
    assert all((folder / run.folder / run_folder.FINISHED).exists() for run in SMOKE.runs())


@pytest.mark.slow
def test_a_finished_runs_bag_is_read_again_only_once_its_files_change(killed_and_resumed, monkeypatch):
    """Marked, its episodes come from the mark; a bag file's mtime changed, from the bag,
    and then it is marked again, as its files are now."""
    first = SMOKE.runs()[0]
    out = run_folder.RunFolder(killed_and_resumed.folder / first.folder)
    with monkeypatch.context() as patched:
        patched.setattr(run_folder, "read_run", lambda *_, **__: pytest.fail("a marked bag was read"))
        assert out.finished_episodes(first.config) == out.episodes()
        bag_file = next(out.bag.glob("*.mcap"))
        os.utime(bag_file, ns=(bag_file.stat().st_atime_ns, bag_file.stat().st_mtime_ns + 1))
        with pytest.raises(pytest.fail.Exception, match="a marked bag was read"):
            out.finished_episodes(first.config)      # changed: read again
    assert out.finished_episodes(first.config) == out.episodes()
    assert out.marked(first.config)      # marked again, as its files are now


def test_the_bar_shows_in_a_terminal_of_unknown_width(monkeypatch):
    master, terminal = pty.openpty()              # a new pseudo-terminal reports 0 columns
    os.set_blocking(master, False)
    with os.fdopen(terminal, "w") as stderr:
        monkeypatch.setattr(sys, "stderr", stderr)
        bar = campaign_cli.Bar()
        bar(CampaignStatus(runs_done=1, runs_total=2, jobs_done=4, jobs_total=10, episodes=20, elapsed=5.0,
                           eta=7.0), None)
        bar.close()
    shown = os.read(master, 4096).decode()
    assert "4/10 robots, runs 1/2 (0 in flight), episodes 20" in shown and ", ," not in shown, shown


def test_an_unknown_campaign_lists_the_presets(tmp_path):
    result = subprocess.run([executable("vsr-campaign"), "nosuchpreset", "--out", str(tmp_path / "c")],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and f"'nosuchpreset' is neither a campaign file nor a preset " \
        f"({', '.join(PRESETS)})" in result.stderr, result.stderr
    assert not (tmp_path / "c").exists()
