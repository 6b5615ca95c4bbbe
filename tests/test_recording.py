"""The bag of a real run: read by two independent readers, replayed, analysed, recovered
after SIGKILL, and resumed to the files of an uninterrupted run."""
import json
import math
import os
import re
import signal
import subprocess
import time

import numpy as np
import pytest
from browser import chromium, images
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from PIL import Image
from ros_helpers import FILES, executable, output, processes_on_domain, read_mcap, read_rosbags, start

from vsr_msgs_py import topics

SETTINGS = ["--task", "steps", "--pop", "3", "--evals", "3", "--n0", "2", "--workers", "2"]


def run(*args, ok=True):
    result = subprocess.run([executable(args[0]), *map(str, args[1:])], capture_output=True, text=True,
                            timeout=900)
    assert not ok or result.returncode == 0, result.stdout + result.stderr
    return result


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two finished runs of the system, with their bags."""
    root = tmp_path_factory.mktemp("runs")
    for name, strategy, seed in (("a", "best-many", 1), ("b", "random-one", 2)):
        run("vsr-launch", *SETTINGS, "--gens", "2", "--strategy", strategy, "--seed", seed, "--out", root / name)
    return root


def read_with_rosbags(bag):
    return [(topic, msg) for topic, _, msg in read_rosbags(bag)]


def read_with_mcap(bag):
    return [(topic, msg) for topic, _, msg in read_mcap(bag)]


@pytest.mark.slow
def test_both_readers_read_every_message(runs):
    bag = runs / "a" / "bag"
    by_rosbags, by_mcap = read_with_rosbags(bag), read_with_mcap(bag)
    assert len(by_rosbags) == len(by_mcap) > 0
    result = json.loads((runs / "a" / "result.json").read_text())
    for messages in (by_rosbags, by_mcap):
        of = lambda topic: [m for t, m in messages if t == topic]       # noqa: E731
        (run_msg,) = of(topics.RUN)
        assert (run_msg.task, run_msg.strategy, run_msg.pop, run_msg.seed) == ("steps", "best-many", 3, 1)
        assert [g.generation for g in of(topics.GENERATION)] == [0, 1]
        assert all(len(g.bodies) == 3 and len(g.bodies[0].voxels) == 25 for g in of(topics.GENERATION))
        results = of(topics.RESULTS)
        assert sorted((r.generation, r.robot) for r in results) == [(g, i) for g in (0, 1) for i in range(3)]
        assert all(len(r.samples) == 3 and len(r.samples[0].parameters) == 301 for r in results)
        stats = of(topics.GENERATION_STATS)
        assert max(s.best_q for s in stats) == result["q_star"]
        assert of(topics.STATUS)[-1].jobs_done == 6
        best = max(results, key=lambda r: max(s.q for s in r.samples))
        brain = max(best.samples, key=lambda s: s.q).parameters
        assert np.array_equal(np.asarray(brain), result["parameters"])


@pytest.mark.slow
def test_the_analysis_page_shows_everything_in_a_browser(runs, tmp_path):
    out = tmp_path / "analysis"
    analyzed = run("vsr-analyze", runs / "a" / "bag", runs / "b" / "bag", "--out", out)
    assert "open index.html" in analyzed.stdout
    assert sorted(p.name for p in (out / "robots").glob("*.gif")) == ["steps_best-many.gif", "steps_random-one.gif"]
    figures = sorted(p.name for p in out.glob("*.png"))
    with chromium() as browser:
        browser.get((out / "index.html").as_uri())
        shown, said, shot = images(browser), browser.get_log("browser"), browser.get_screenshot_as_png()
        (out / "robots" / "steps_random-one.gif").unlink()           # the checks see a missing image
        browser.get((out / "index.html").as_uri())
        missing, complaint = images(browser), browser.get_log("browser")
    assert sorted(src for src, _ in shown) == sorted(figures + ["robots/steps_best-many.gif",
                                                              "robots/steps_random-one.gif"])
    assert all(loaded for _, loaded in shown) and [m for m in said if m["level"] == "SEVERE"] == [], said
    assert ("robots/steps_random-one.gif", False) in missing and any(m["level"] == "SEVERE" for m in complaint)
    (tmp_path / "page.png").write_bytes(shot)
    with Image.open(tmp_path / "page.png") as picture:
        low, high = picture.convert("L").getextrema()
        assert picture.size[0] >= 1000 and high - low > 100            # not blank
    page = (out / "index.html").read_text()
    assert "<script" not in page and "steps, Best-Many: q*" in page and "replayed bit for bit" in page
    assert "<table>" in page and "<h2>Figures</h2>" in page


@pytest.mark.slow
def test_replay_robot_gives_the_recorded_q_and_draws_it(runs, tmp_path):
    gif = tmp_path / "best.gif"
    replayed = run("vsr-replay", "robot", runs / "a" / "bag", "--generation", 1, "--rank", 0, "--render", gif)
    assert "identical" in replayed.stdout, replayed.stdout
    with Image.open(gif) as image:
        assert image.n_frames > 50
    other = run("vsr-replay", "robot", runs / "b" / "bag", "--generation", 0, "--rank", 2)
    assert "identical" in other.stdout
    missing = run("vsr-replay", "robot", runs / "b" / "bag", "--generation", 7, ok=False)
    assert missing.returncode == 2 and "Traceback" not in missing.stderr, missing.stderr


@pytest.mark.slow
def test_analyze_two_runs(runs, tmp_path):
    out = tmp_path / "analysis"
    run("vsr-analyze", runs / "a" / "bag", runs / "b" / "bag", "--out", out)
    for name in ("runs.csv", "generations.csv", "tests.csv", "summary.md", "fitness_steps.png",
                 "diversity_steps.png", "qstar_steps.png", "descriptors_steps.png"):
        assert (out / name).stat().st_size > 0, name
    rows = (out / "runs.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[1].startswith("a,steps,best-many,1,")
    q_star = float(rows[1].split(",")[4])
    assert q_star == json.loads((runs / "a" / "result.json").read_text())["q_star"]
    assert "## steps" in (out / "summary.md").read_text()
    (out / "runs.csv").write_text("an earlier analysis\n")
    refused = run("vsr-analyze", runs / "a" / "bag", "--out", out, ok=False)
    assert refused.returncode == 2 and f"--out {out} is not empty" in refused.stderr
    assert "--overwrite" in refused.stderr and (out / "runs.csv").read_text() == "an earlier analysis\n"
    run("vsr-analyze", runs / "a" / "bag", "--out", out, "--overwrite")
    assert len((out / "runs.csv").read_text().splitlines()) == 2


def flushed(bag, topic):
    """How many messages of the topic the recorder has made safe: those in the intact
    records of its mcap files, which is what a kill leaves (read with mcap's reader)."""
    count = 0
    for path in bag.glob("*.mcap"):
        channels = set()                  # channel ids are the file's own
        with open(path, "rb") as f:
            try:
                for record in StreamReader(f, validate_crcs=True).records:
                    if isinstance(record, Channel) and record.topic == topic:
                        channels.add(record.id)
                    elif isinstance(record, Message) and record.channel_id in channels:
                        count += 1
            except Exception:             # the record being written: all before it is safe
                pass
    return count


@pytest.mark.slow
def test_killed_run_is_recovered_and_resumed_to_the_same_files(tmp_path, ros_domain):
    reference = tmp_path / "reference"
    # 6 samples a body, not 3: a run of a few seconds can end before the launcher, starting
    # every node at once on two cores, has found its manager and heard its status.
    settings = [*SETTINGS[:-2], "--gens", "3", "--strategy", "similar-many", "--seed", "5", "--evals", "6"]
    run("vsr-evolve", *settings, "--out", reference)
    out = tmp_path / "killed"
    launcher = start([executable("vsr-launch"), *settings, *SETTINGS[-2:], "--out", str(out)], pipe=True)
    deadline = time.monotonic() + 600
    for line in launcher.stdout:           # killed in generation 2, after a job of it is done
        if re.match(r"generation 2/3, jobs [45]/9", line):
            break
        assert time.monotonic() < deadline and launcher.poll() is None, "the run did not get there"
    else:
        pytest.fail("the launcher ended before generation 2, job 4")
    while flushed(out / "bag", topics.RESULTS) < 4:     # the status can reach us before the recorder has it
        assert time.monotonic() < deadline, "the recorder did not flush the fourth result"
        time.sleep(0.05)
    system = processes_on_domain(ros_domain)
    for pid in system:                    # frozen first: a recorder that outlived its launcher by a moment
        os.kill(pid, signal.SIGSTOP)      # would close the bag cleanly on its parent-death SIGTERM
    for pid in system:
        os.kill(pid, signal.SIGKILL)      # the whole system at once, recorder too, as a power cut
    launcher.wait(timeout=60)
    checked = run("vsr-bag", "check", out / "bag", ok=False)
    assert checked.returncode == 1 and "vsr-bag recover" in checked.stderr and "Traceback" not in checked.stderr
    recovered = run("vsr-bag", "recover", out / "bag")
    assert "recovered" in recovered.stdout
    messages = read_with_rosbags(out / "bag")
    assert len(messages) == len(read_with_mcap(out / "bag"))
    assert len([m for t, m in messages if t == topics.RESULTS]) >= 4      # generation 0 and one of 1

    resumed = run("vsr-launch", "--resume", out, "--workers", "2")
    assert "resuming run" in resumed.stdout
    for name in FILES:
        assert (out / name).read_bytes() == (reference / name).read_bytes()
    assert math.isfinite(json.loads((out / "result.json").read_text())["q_star"])
    assert run("vsr-bag", "check", out / "bag").returncode == 0            # one bag, two files
    assert len(list((out / "bag").glob("*.mcap"))) == 2


@pytest.mark.slow
def test_play_republishes_with_the_recorded_qos(runs, ros_context, executor):
    import rclpy

    from vsr_msgs.msg import Generation, Run

    node = rclpy.create_node("listener", context=ros_context)
    executor.add_node(node)
    got = {topics.RUN: [], topics.GENERATION: []}
    node.create_subscription(Run, topics.RUN, got[topics.RUN].append, topics.RUN_QOS)
    node.create_subscription(Generation, topics.GENERATION, got[topics.GENERATION].append, topics.GENERATION_QOS)
    player = start([executable("vsr-replay"), "play", str(runs / "a" / "bag"), "--rate", "50", "--delay", "3",
                    "--topics", topics.RUN, topics.GENERATION])
    deadline = time.monotonic() + 120
    while len(got[topics.GENERATION]) < 2 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    assert player.wait(timeout=60) == 0
    assert "published 3 messages on 2 topics" in output(player)
    assert [g.generation for g in got[topics.GENERATION]] == [0, 1] and got[topics.RUN][0].seed == 1


def foreign_bag(path):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from vsr_msgs_py.bag import BagWriter
    with BagWriter(path) as writer:
        writer.add_topic("/chatter", "std_msgs/msg/String")
        writer.write("/chatter", serialize_message(String(data="hello")), 1)
    return path


FOREIGN = "no /vsr/run topic, so not a bag of a vsr run"


@pytest.mark.parametrize("damage,problem,on_resume", [
    (lambda bag: None, FOREIGN, FOREIGN),
    (lambda bag: (bag / "bag_0.mcap").write_bytes(b""), "empty .mcap", "empty .mcap"),
    # --resume recovers a killed bag first; this one then shows it is not a run's
    (lambda bag: (bag / "bag_0.mcap").write_bytes((bag / "bag_0.mcap").read_bytes()[:-50]), "vsr-bag recover",
     FOREIGN),
    (lambda bag: (bag / "bag_0.mcap").write_bytes(b"not an mcap at all"), "not an MCAP file", "not an MCAP file"),
    (lambda bag: (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 5}"),
     "not a rosbag2 metadata file", "not a rosbag2 metadata file"),
])
def test_bad_bags_are_named(tmp_path, damage, problem, on_resume):
    bag = foreign_bag(tmp_path / "bag")
    damage(bag)
    for command, expected in ((["vsr-analyze", bag, "--out", tmp_path / "out"], problem),
                              (["vsr-replay", "robot", bag, "--generation", 0], problem),
                              (["vsr-launch", "--resume", tmp_path], on_resume)):
        result = run(*command, ok=False)
        assert result.returncode in (1, 2) and expected in result.stderr, (command, result.stderr)
        assert "Traceback" not in result.stderr
    assert not (tmp_path / "out").exists()                 # a failed analysis leaves nothing behind



def legacy_copy(bag, out, last: int, kept: int):
    """`bag` as a bag of before 2026-12-20 of a run killed in generation `last`: without
    /vsr/run_rules and /vsr/unstable, with `kept` robots of that generation and no status
    or figures of it."""
    from vsr_msgs_py.bag import BagWriter, messages
    from vsr_msgs_py.cdr import leading_fields

    with BagWriter(out) as copy:
        added = set()
        for topic, kind, data, log_time in messages(bag):
            numbers = leading_fields(data, 2)[1:] if topic in (topics.RESULTS, topics.GENERATION_STATS) else ()
            if topic in (topics.RUN_RULES, topics.UNSTABLE, topics.STATUS) \
                    or (numbers and numbers[0] == last and (topic == topics.GENERATION_STATS or numbers[1] >= kept)):
                continue
            if topic not in added:
                copy.add_topic(topic, kind)
                added.add(topic)
            copy.write(topic, data, log_time)


@pytest.mark.slow
def test_a_run_recorded_before_the_unstable_flags_resumes_to_its_end(tmp_path, ros_domain):
    """Resumed, a bag of before /vsr/run_rules goes on under the rules of its time and ends
    with the files of the uninterrupted run: its last generation is learned again, so that
    the recorder gets every last robot's flags and closes. The counts of the generations
    replayed from the bag are not known (empty)."""
    reference = tmp_path / "reference"
    old_rules = ("--on-instability", "stop", "--similar-ties", "index")
    run("vsr-launch", *SETTINGS, "--gens", "3", "--strategy", "similar-many", "--seed", "4", *old_rules,
        "--out", reference)
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    legacy_copy(reference / "bag", legacy / "bag", last=2, kept=1)
    resumed = run("vsr-launch", "--resume", legacy, "--workers", "2")
    assert "resuming run" in resumed.stdout
    assert (legacy / "result.json").read_text().replace('"unstable_episodes": null', '"unstable_episodes": 0') \
        == (reference / "result.json").read_text()
    rows = [line.rsplit(",", 1) for line in (legacy / "generations.csv").read_text().splitlines()]
    assert rows == [line.rsplit(",", 1)[:1] + [count] for line, count in
                    zip((reference / "generations.csv").read_text().splitlines(), ("unstable", "", "", "0"))]
    assert run("vsr-bag", "check", legacy / "bag").returncode == 0
