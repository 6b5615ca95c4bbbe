"""What a resume finds in a run's folder whose recorder was killed early: a bag with no
metadata.yaml yet, or with one empty file, or with some of the run's settings and no
result, holds no run, and the run starts afresh."""
import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from vsr_evolution.core.run import RunConfig
from vsr_evolution.deploy.flight import resume_point
from vsr_evolution.deploy.folder import RunFolder
from vsr_evolution.deploy.launch import resumed_run
from vsr_msgs_py import bag, topics
from vsr_msgs_py.convert import extras_to_msg, run_to_msg


def killed_recorders_folder(tmp_path, empty: bool) -> RunFolder:
    """A folder whose bag has its .mcap file(s) but no metadata.yaml, as a recorder leaves
    it when killed before its first flush (its one file empty if before the header)."""
    folder = RunFolder(tmp_path / "run")
    with bag.BagWriter(folder.bag) as writer:
        writer.add_topic("/chatter", "std_msgs/msg/String")
        writer.write("/chatter", serialize_message(String(data="x")), 7)
    (folder.bag / "metadata.yaml").unlink()
    if empty:
        next(folder.bag.glob("*.mcap")).write_bytes(b"")
    return folder


def test_a_bag_killed_before_its_metadata_is_recovered_and_holds_no_run(tmp_path):
    said = []
    folder = killed_recorders_folder(tmp_path, empty=False)
    assert resume_point(folder, RunConfig(), said.append) is None
    assert not folder.bag.exists() and said == [f"{folder.bag} held no run (its recorder was killed first): "
                                                f"{folder.path} starts afresh"]


def test_a_bag_whose_one_file_is_empty_holds_no_run(tmp_path):
    folder = killed_recorders_folder(tmp_path, empty=True)
    assert resume_point(folder, RunConfig(), lambda line: None) is None
    assert not folder.bag.exists()


def test_a_bag_killed_before_the_runs_rules_holds_no_run(tmp_path):
    """Read without /vsr/run_rules, a bag is one of the rules of before 2026-12-20: a new
    run's recorder killed between its Run and its RunRules left one that looked like
    another run's, and a resumed campaign failed on it."""
    folder, config = RunFolder(tmp_path / "run"), RunConfig(pop=2, gens=1, evals=3, n0=1)
    with bag.BagWriter(folder.bag) as writer:
        for topic, msg in ((topics.RUN, run_to_msg("r1", config)), (topics.RUN_EXTRAS, extras_to_msg("r1", config))):
            writer.add_topic(topic, f"vsr_msgs/msg/{type(msg).__name__}")
            writer.write(topic, serialize_message(msg), 7)
    with pytest.raises(ValueError, match="holds no result and not all of the run's settings"):
        resumed_run(folder.path, print)                   # vsr-launch --resume: nothing to go on from
    said = []
    assert resume_point(folder, config, said.append) is None
    assert not folder.bag.exists() and "held no run" in said[0]
