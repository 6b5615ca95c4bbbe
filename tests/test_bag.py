"""vsr_msgs_py.bag and vsr-bag: bags it writes must read in rosbags and in mcap_ros2 from the bag alone."""

import math
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from mcap.reader import make_reader
from mcap.writer import Writer
from rclpy.duration import Duration, Infinite
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from ros_helpers import read_mcap, read_rosbags
from rosbags.highlevel import AnyReader
from std_msgs.msg import String

from vsr_msgs.msg import Body, Generation, GenerationStats, LearningResult, Run, RunStatus, Sample
from vsr_msgs_py import bag
from vsr_msgs_py.cli import bag as bag_cli

HERE = Path(__file__).parent
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
DEFAULT = QoSProfile(depth=10)
TOPICS = {"/chatter": ("std_msgs/msg/String", [DEFAULT]),
          "/generation": ("vsr_msgs/msg/Generation", [LATCHED]),
          "/result": ("vsr_msgs/msg/LearningResult", [DEFAULT, LATCHED]),
          "/status": ("vsr_msgs/msg/RunStatus", [])}


def messages():
    """(topic, message, log time) of a small run, every custom type, nested arrays, a NaN."""
    bodies = [Body(voxels=[(i + k) % 5 for k in range(25)]) for i in range(3)]
    samples = [Sample(parameters=[k / 7 + i for k in range(301)], q=1.5 * i)
               for i in range(4)]
    return [
        ("/chatter", String(data="hello bag"), 1_000),
        ("/generation", Generation(run="r1", generation=0, bodies=bodies,
                             parents=[-1, -1, -1]), 2_000),
        ("/result", LearningResult(run="r1", generation=0, robot=2, teachers=[0, 1],
                         samples=samples), 3_000),
        ("/status", RunStatus(run="r1", generation=0, generations=10, jobs_done=1,
                         jobs_total=30, best_q=float("nan"), median_q=-2.25, q_star=3.5,
                         episodes=2**40, elapsed=12.5, eta=99.0), 4_000),
        ("/chatter", String(data="ünïcode ✓"), 5_000),
    ]


def write_bag(directory, msgs=None):
    with bag.BagWriter(directory, custom_data={"run": "r1"}) as writer:
        for name, (type_name, qos) in TOPICS.items():
            writer.add_topic(name, type_name, qos)
        for topic, msg, t in msgs or messages():
            writer.write(topic, serialize_message(msg), t)
    return directory


def assert_same(want, got):
    """Field by field (recursively), whatever array/bytes type each reader uses."""
    for name in want.get_fields_and_field_types():
        a, b = getattr(want, name), getattr(got, name)
        if hasattr(a, "get_fields_and_field_types"):
            assert_same(a, b)
        elif isinstance(a, (str, int, float)):
            assert (math.isnan(a) and math.isnan(b)) if a != a else a == b, name
        else:
            a, b = list(a), list(b)
            assert len(a) == len(b), name
            for x, y in zip(a, b):
                if hasattr(x, "get_fields_and_field_types"):
                    assert_same(x, y)
                else:
                    assert x == y, name


def resumed():
    """A resumed session: new types, one message logged earlier than the one written before."""
    return [
        ("/run", Run(run="r1", task="carry", strategy="best-one", pop=8, gens=10,
                      seed=2**40 + 3, il_sigma=0.1, distance_inputs_always=True), 6_000),
        ("/stats", GenerationStats(run="r1", generation=0, best_q=1.5, median_q=0.5,
                        diversity=0.25, episodes=99, best_robot=3), 7_000),
        ("/chatter", String(data="resumed"), 6_500),
        ("/status", RunStatus(run="r1", generation=1, best_q=1.5, median_q=0.5,
                         q_star=1.5), 8_000),
    ]


NEW_TOPICS = {"/run": ("vsr_msgs/msg/Run", [LATCHED]),
              "/stats": ("vsr_msgs/msg/GenerationStats", [DEFAULT])}


def append_bag(directory, msgs=None, **kwargs):
    with bag.BagWriter(directory, append=True, **kwargs) as writer:
        writer.add_topic("/chatter", "std_msgs/msg/String", [DEFAULT])  # the bag's: a no-op
        writer.add_topic("/status", "vsr_msgs/msg/RunStatus", [])
        for name, (type_name, qos) in NEW_TOPICS.items():
            writer.add_topic(name, type_name, qos)
        for topic, msg, t in resumed() if msgs is None else msgs:
            writer.write(topic, serialize_message(msg), t)
    return directory


def two_files(directory):
    return append_bag(write_bag(directory), custom_data={"resumed": 1})


@pytest.mark.parametrize("read", [read_rosbags, read_mcap])
@pytest.mark.parametrize("files", [1, 2])
def test_both_readers_decode_every_message(tmp_path, read, files):
    directory = (write_bag if files == 1 else two_files)(tmp_path / "run")
    want = messages() + (resumed() if files == 2 else [])
    got = sorted(read(directory), key=lambda m: m[1])
    want.sort(key=lambda m: m[2])
    assert [(t, time) for t, time, _ in got] == [(t, time) for t, _, time in want]
    for (_, msg, _), (_, _, decoded) in zip(want, got):
        assert_same(msg, decoded)


def test_append_writes_a_split_file(tmp_path):
    directory = two_files(tmp_path / "run")
    info = yaml.safe_load((directory / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]
    assert info["relative_file_paths"] == ["run_0.mcap", "run_1.mcap"]
    assert info["files"] == [
        {"path": "run_0.mcap", "starting_time": {"nanoseconds_since_epoch": 1_000},
         "duration": {"nanoseconds": 4_000}, "message_count": 5},
        {"path": "run_1.mcap", "starting_time": {"nanoseconds_since_epoch": 6_000},
         "duration": {"nanoseconds": 2_000}, "message_count": 4}]
    assert info["message_count"] == 9 and info["duration"] == {"nanoseconds": 7_000}
    assert info["starting_time"] == {"nanoseconds_since_epoch": 1_000}
    assert info["custom_data"] == {"run": "r1", "resumed": "1"}
    assert [t["topic_metadata"]["name"] for t in info["topics_with_message_count"]] == [
        *TOPICS, *NEW_TOPICS]
    checked = bag.check(directory)
    assert checked.files == {directory / "run_0.mcap": 5, directory / "run_1.mcap": 4}
    assert checked.topics["/chatter"] == ("std_msgs/msg/String", 3)
    assert checked.topics["/stats"] == ("vsr_msgs/msg/GenerationStats", 1)
    assert checked.topics["/generation"] == ("vsr_msgs/msg/Generation", 1)
    assert (checked.start_ns, checked.end_ns, checked.duration_ns) == (1_000, 8_000, 7_000)
    # like a rosbag2 split file, the new file carries every topic of the bag (each its schema)
    with open(directory / "run_1.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert sorted(c.topic for c in summary.channels.values()) == sorted([*TOPICS, *NEW_TOPICS])
    with AnyReader([directory]) as reader:
        assert sorted(c.topic for c in reader.connections) == sorted([*TOPICS, *NEW_TOPICS])
        assert reader.message_count == 9 and reader.duration == 7_001
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
        assert qos["/generation"][0].depth == 1 and qos["/run"][0].depth == 1
    append_bag(directory, [])  # a third session without messages
    assert list(bag.check(directory).files.values()) == [5, 4, 0]
    assert len(read_rosbags(directory)) == len(read_mcap(directory)) == 9


def test_append_topic_rules(tmp_path):
    directory = write_bag(tmp_path / "run")
    writer = bag.BagWriter(directory, append=True)
    writer.add_topic("/chatter", "std_msgs/msg/String")
    with pytest.raises(ValueError, match="already added"):
        writer.add_topic("/chatter", "std_msgs/msg/String")
    with pytest.raises(ValueError, match="already added as vsr_msgs/msg/RunStatus"):
        writer.add_topic("/status", "std_msgs/msg/String")
    writer.write("/generation", serialize_message(messages()[1][1]), 9_000)  # not re-added
    writer.close()
    assert bag.check(directory).topics["/generation"] == ("vsr_msgs/msg/Generation", 2)


def test_messages_in_file_then_log_time_order(tmp_path):
    directory = two_files(tmp_path / "run")
    got = list(bag.messages(directory))
    assert [t for _, _, _, t in got] == [1_000, 2_000, 3_000, 4_000, 5_000,
                                         6_000, 6_500, 7_000, 8_000]
    assert got[6][:2] == ("/chatter", "std_msgs/msg/String")
    assert got[6][2] == serialize_message(String(data="resumed"))
    assert [(t, time) for t, _, _, time in bag.messages(directory, ["/chatter", "/run"])] == [
        ("/chatter", 1_000), ("/chatter", 5_000), ("/run", 6_000), ("/chatter", 6_500)]
    with open(directory / "run_1.mcap", "r+b") as f:
        f.truncate(f.seek(0, 2) - 10)
    with pytest.raises(ValueError, match="run_1.mcap: truncated"):
        bag.messages(directory)  # at once, not on first next()


def test_schema_is_msg_text_then_dependencies():
    encoding, text = bag.message_definition("vsr_msgs/msg/LearningResult")
    share = Path(get_package_share_directory("vsr_msgs")) / "msg"
    assert encoding == "ros2msg"
    assert text == ((share / "LearningResult.msg").read_text() + "\n" + "=" * 80 +
                    "\nMSG: vsr_msgs/Sample\n" + (share / "Sample.msg").read_text())
    # Dependencies in sorted order, each once, depth first; builtins and arrays skipped.
    _, job = bag.message_definition("vsr_msgs/msg/LearningJob")
    assert [line for line in job.splitlines() if line.startswith("MSG: ")] == [
        "MSG: vsr_msgs/Body", "MSG: vsr_msgs/Task"]
    _, text = bag.message_definition("rcl_interfaces/msg/Log")
    assert text.count("MSG: builtin_interfaces/Time\n") == 1


def test_action_and_unknown_types_are_refused():
    for name in ["vsr_msgs/action/Learn_FeedbackMessage", "vsr_msgs/srv/GetTeachers_Request",
                 "vsr_msgs/msg/NoSuchType", "no_such_pkg/msg/X"]:
        with pytest.raises(ValueError):
            bag.message_definition(name)


def test_metadata_is_rosbag2_jazzy_layout(tmp_path):
    directory = write_bag(tmp_path / "run")
    text = (directory / "metadata.yaml").read_text()
    info = yaml.safe_load(text)["rosbag2_bagfile_information"]
    assert list(info) == ["version", "storage_identifier", "duration", "starting_time",
                          "message_count", "topics_with_message_count", "compression_format",
                          "compression_mode", "relative_file_paths", "files", "custom_data",
                          "ros_distro"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["duration"] == {"nanoseconds": 4_000}
    assert info["starting_time"] == {"nanoseconds_since_epoch": 1_000}
    assert info["message_count"] == 5 and info["relative_file_paths"] == ["run_0.mcap"]
    assert info["files"][0]["path"] == "run_0.mcap" and info["custom_data"] == {"run": "r1"}
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert topics["/chatter"]["message_count"] == 2
    meta = topics["/generation"]["topic_metadata"]
    assert list(meta) == ["name", "type", "serialization_format", "offered_qos_profiles",
                          "type_description_hash"]
    assert meta["serialization_format"] == "cdr"
    assert meta["type_description_hash"] == bag.type_hash("vsr_msgs/msg/Generation")
    assert meta["type_description_hash"].startswith("RIHS01_")
    assert meta["offered_qos_profiles"] == [{
        "history": "keep_last", "depth": 1, "reliability": "reliable",
        "durability": "transient_local", "deadline": {"sec": 0, "nsec": 0},
        "lifespan": {"sec": 0, "nsec": 0}, "liveliness": "system_default",
        "liveliness_lease_duration": {"sec": 0, "nsec": 0},
        "avoid_ros_namespace_conventions": False}]
    assert topics["/status"]["topic_metadata"]["offered_qos_profiles"] == []

    with open(directory / "run_0.mcap", "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in channels.values()} == {"cdr"}
        qos_text = channels["/result"].metadata["offered_qos_profiles"]
        assert yaml.safe_load(qos_text)[1] == meta["offered_qos_profiles"][0]
        assert yaml.safe_load(qos_text)[0]["depth"] == 10
        assert channels["/result"].metadata["topic_type_hash"] == bag.type_hash(
            "vsr_msgs/msg/LearningResult")
        records = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert yaml.safe_load(records[-1].metadata["serialized_metadata"]) == info


def test_qos_durations_and_policies_as_rosbag2_writes_them():
    qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=0,
                     reliability=ReliabilityPolicy.BEST_EFFORT, deadline=Infinite,
                     lifespan=Infinite)
    qos.liveliness_lease_duration = Duration(nanoseconds=1_500_000_000)
    d = bag.qos_dict(qos)
    assert d["history"] == "keep_all" and d["reliability"] == "best_effort"
    assert d["deadline"] == {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE
    assert d["liveliness_lease_duration"] == {"sec": 1, "nsec": 500_000_000}


WRITER = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, {here!r})
    from vsr_msgs_py import bag
    from rclpy.qos import QoSProfile
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    import test_bag
    if sys.argv[2] == 'new':
        writer = bag.BagWriter(sys.argv[1])
        for name, (type_name, qos) in test_bag.TOPICS.items():
            writer.add_topic(name, type_name, qos)
        writer.add_topic('/quiet', 'std_msgs/msg/String', [QoSProfile(depth=3)])
        msgs = test_bag.messages()
    else:
        writer = bag.BagWriter(sys.argv[1], append=True)
        for name, (type_name, qos) in test_bag.NEW_TOPICS.items():
            writer.add_topic(name, type_name, qos)
        msgs = test_bag.resumed() if sys.argv[2] == 'append' else []
    for topic, msg, t in msgs:
        writer.write(topic, serialize_message(msg), t)
    writer.flush()
    for i in range(50):  # written, never flushed: lost on SIGKILL
        writer.write('/chatter', serialize_message(String(data='lost')), 10_000 + i)
    print('flushed', flush=True)
    time.sleep(60)
""")


def kill_writer(tmp_path, directory, mode):
    script = tmp_path / "writer.py"
    script.write_text(WRITER.format(here=str(HERE)))
    proc = subprocess.Popen([sys.executable, str(script), str(directory), mode],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline() == "flushed\n"
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL


def test_sigkilled_writer_is_recovered(tmp_path):
    directory = tmp_path / "killed"
    kill_writer(tmp_path, directory, "new")

    # flush rewrote metadata.yaml (its topics were added since), but the mcap has no summary yet
    assert yaml.safe_load((directory / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]["message_count"] == 5
    with pytest.raises(ValueError, match="truncated.*vsr-bag recover"):
        bag.check(directory)

    assert bag.recover(directory).message_count == 5
    info = bag.check(directory)
    assert info.message_count == 5 and info.topics["/quiet"] == ("std_msgs/msg/String", 0)
    assert not list(directory.glob("*.recovering")) and not list(directory.glob("*.tmp"))
    for read in (read_rosbags, read_mcap):
        got = read(directory)
        assert len(got) == 5
        for (_, msg, _), (_, _, decoded) in zip(messages(), got):
            assert_same(msg, decoded)
    # recovered bags keep QoS, hashes and custom data; recovering again changes nothing
    with AnyReader([directory]) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
        assert qos["/quiet"][0].depth == 3 and qos["/generation"][0].depth == 1
    assert bag.recover(directory).message_count == 5


def test_recover_keeps_every_intact_chunk_of_a_torn_file(tmp_path):
    directory = tmp_path / "torn"
    with bag.BagWriter(directory, chunk_size=1) as writer:  # one chunk per message
        writer.add_topic("/chatter", "std_msgs/msg/String", [DEFAULT])
        for i in range(20):
            writer.write("/chatter", serialize_message(String(data=f"m{i}" * 50)), i)
    path = directory / "torn_0.mcap"
    data = path.read_bytes()
    saved = []
    for cut in range(200, len(data), 97):
        path.write_bytes(data[:cut])
        saved.append(bag.recover(directory).message_count)
        assert bag.check(directory).message_count == saved[-1]
        assert len(read_mcap(directory)) == saved[-1]
        path.write_bytes(data)
    assert saved == sorted(saved) and saved[0] < saved[-1] == 20
    assert [m.data for _, _, m in read_rosbags(directory)] == [f"m{i}" * 50 for i in range(20)]


def test_flush_lists_the_topics_added_since_in_metadata(tmp_path):
    writer = bag.BagWriter(tmp_path / "live")
    writer.add_topic("/chatter", "std_msgs/msg/String", [DEFAULT])
    meta = tmp_path / "live" / "metadata.yaml"

    def listed():
        info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
        return info, {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    info, topics = listed()
    assert info["message_count"] == 0 and topics == {} and info["starting_time"] == {
        "nanoseconds_since_epoch": 2**63 - 1}  # rosbag2's empty bag
    writer.write("/chatter", serialize_message(String(data="x")), 7)
    writer.flush()
    assert listed()[1] == {"/chatter": 1}
    writer.add_topic("/quiet", "std_msgs/msg/String", [DEFAULT])
    writer.flush()
    assert set(listed()[1]) == {"/chatter", "/quiet"}
    writer.close()
    assert bag.check(tmp_path / "live").message_count == 1


def test_clear_errors(tmp_path):
    for call in (bag.check, bag.recover, bag.messages,
                 lambda d: bag.BagWriter(d, append=True)):
        with pytest.raises(ValueError, match="no such bag directory"):
            call(tmp_path / "nope")
    (tmp_path / "plain").mkdir()
    with pytest.raises(ValueError, match="no metadata.yaml"):
        bag.check(tmp_path / "plain")

    # Errors are told apart by their kind, never their text: this folder's name holds both
    # 'truncated' and 'empty .mcap', and recover() must still refuse a foreign file in it.
    good = write_bag(tmp_path / "truncated empty .mcap")
    assert bag.check(good).message_count == 5

    meta = (good / "metadata.yaml").read_text()
    (good / "metadata.yaml").write_text(meta.replace("storage_identifier: mcap",
                                                     "storage_identifier: sqlite3"))
    with pytest.raises(ValueError, match="did not write"):
        bag.check(good)
    (good / "metadata.yaml").write_text("just: [some, yaml]")
    with pytest.raises(ValueError, match="not a rosbag2 metadata file"):
        bag.check(good)
    (good / "metadata.yaml").write_text(meta.replace("/status", "/other"))
    with pytest.raises(ValueError, match="do not match metadata.yaml"):
        bag.check(good)
    (good / "metadata.yaml").write_text(meta.replace("message_count: 5", "message_count: 4"))
    with pytest.raises(ValueError, match="vsr-bag recover"):
        bag.check(good)
    with pytest.raises(ValueError, match="cannot append to an incomplete bag.*vsr-bag recover"):
        bag.BagWriter(good, append=True)
    with pytest.raises(ValueError, match="vsr-bag recover"):
        bag.messages(good)
    assert bag.recover(good).message_count == 5 and bag.check(good).message_count == 5

    mcap = good / f"{good.name}_0.mcap"
    data = mcap.read_bytes()
    mcap.write_bytes(b"")
    with pytest.raises(ValueError, match="empty .mcap"):
        bag.check(good)
    mcap.write_bytes(data[:len(data) // 2])
    with pytest.raises(ValueError, match="truncated.*vsr-bag recover"):
        bag.check(good)
    mcap.write_bytes(b"not an mcap at all")
    with pytest.raises(ValueError, match="not an MCAP file"):
        bag.check(good)
    with open(mcap, "wb") as f:  # a valid mcap, but not a ROS 2 one
        writer = Writer(f)
        writer.start(profile="", library="other")
        writer.finish()
    with pytest.raises(ValueError, match="foreign MCAP"):
        bag.check(good)
    with pytest.raises(ValueError, match="foreign MCAP"):
        bag.recover(good)
    mcap.unlink()
    with pytest.raises(ValueError, match="missing"):
        bag.check(good)
    with pytest.raises(ValueError, match="exists: a bag is there"):
        bag.BagWriter(good)


def test_recover_rebuilds_missing_metadata(tmp_path):
    directory = write_bag(tmp_path / "run")
    (directory / "metadata.yaml").unlink()
    with pytest.raises(bag.IncompleteBag, match="vsr-bag recover"):     # its writer was killed early
        bag.check(directory)
    assert bag_cli.main(["recover", str(directory)]) == 0
    assert bag_cli.main(["check", str(directory)]) == 0
    assert len(read_rosbags(directory)) == 5


@pytest.mark.parametrize("mode", ["append", "append-nothing"])
def test_sigkilled_append_is_recovered(tmp_path, mode):
    directory = write_bag(tmp_path / "run")
    kill_writer(tmp_path, directory, mode)
    with pytest.raises(ValueError, match="run_1.mcap: truncated.*vsr-bag recover"):
        bag.check(directory)
    with pytest.raises(ValueError, match="cannot append.*vsr-bag recover"):
        bag.BagWriter(directory, append=True)
    saved = 4 if mode == "append" else 0
    result = bag.recover(directory)
    assert result.message_count == 5 + saved and result.repaired == [directory / "run_1.mcap"]
    assert list(result.files.values()) == [5, saved]
    # the killed file carries all topics, even those whose channels were never flushed
    assert set(bag.check(directory).topics) == {*TOPICS, *NEW_TOPICS}
    want = sorted(messages() + (resumed() if saved else []), key=lambda m: m[2])
    for read in (read_rosbags, read_mcap):
        got = sorted(read(directory), key=lambda m: m[1])
        assert [(t, time) for t, time, _ in got] == [(t, time) for t, _, time in want]
        for (_, msg, _), (_, _, decoded) in zip(want, got):
            assert_same(msg, decoded)
    assert yaml.safe_load((directory / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]["custom_data"] == {"run": "r1"}
    append_bag(directory, [])  # and the run can resume again
    assert list(bag.check(directory).files) == [directory / f"run_{k}.mcap" for k in range(3)]


def test_recover_repairs_any_file_and_drops_an_empty_last_one(tmp_path):
    directory = two_files(tmp_path / "run")
    first = directory / "run_0.mcap"
    first.write_bytes(first.read_bytes()[:-200])  # lost its summary
    (directory / "run_1.mcap").write_bytes(b"")
    with pytest.raises(ValueError, match="run_0.mcap: truncated"):
        bag.check(directory)
    result = bag.recover(directory)
    assert result.repaired == [first] and list(result.files) == [first]
    assert not (directory / "run_1.mcap").exists()
    assert bag.check(directory).message_count == result.message_count == 5
    assert bag.recover(directory).repaired == []  # a complete bag: nothing rewritten

    only = write_bag(tmp_path / "only")
    (only / "only_0.mcap").write_bytes(b"")
    with pytest.raises(ValueError, match="empty .mcap"):
        bag.recover(only)


def test_cli(tmp_path, capsys):
    directory = two_files(tmp_path / "run")
    assert bag_cli.main(["info", str(directory)]) == 0
    out = capsys.readouterr().out
    assert f"{directory}: 9 messages, 0.000 s" in out
    assert "  /chatter  std_msgs/msg/String  3\n" in out
    assert "files:\n  run_0.mcap: 5 messages\n  run_1.mcap: 4 messages\n" in out
    assert bag_cli.main(["check", str(directory)]) == 0
    assert capsys.readouterr().out == f"{directory}: ok, 9 messages on 6 topics in 2 file(s)\n"
    second = directory / "run_1.mcap"
    second.write_bytes(second.read_bytes()[:-100])
    assert bag_cli.main(["check", str(directory), str(tmp_path / "nope")]) == 1
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and "run_1.mcap: truncated" in err[0] and "no such bag" in err[1]
    assert bag_cli.main(["recover", str(directory)]) == 0
    assert capsys.readouterr().out == (f"{directory}: recovered 1 file(s); 9 messages saved\n"
                                       "  run_0.mcap: 5 messages\n  run_1.mcap: 4 messages (repaired)\n")
    for argv in ([], ["bogus"], ["check"], ["info", "a", "b"]):
        with pytest.raises(SystemExit) as exit_:
            bag_cli.main(argv)
        assert exit_.value.code == 2
    with pytest.raises(SystemExit) as exit_:
        bag_cli.main(["--help"])
    assert exit_.value.code == 0 and "recover" in capsys.readouterr().out
    # as a program: one line on stderr, no traceback
    (tmp_path / "plain").mkdir()
    (tmp_path / "plain" / "metadata.yaml").write_text(": : :")
    proc = subprocess.run([os.path.join(sys.prefix, "bin", "vsr-bag"), "check",
                           str(tmp_path / "plain")], capture_output=True, text=True)
    assert proc.returncode == 1 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "not a rosbag2 metadata file" in proc.stderr
