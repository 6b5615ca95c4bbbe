"""What a resume finds in a run's folder whose recorder was killed early: a bag with no
metadata.yaml yet, or with one empty file, holds no run, and the run starts afresh."""
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from vsr_evolution.core.run import RunConfig
from vsr_evolution.deploy.flight import resume_point
from vsr_evolution.deploy.folder import RunFolder
from vsr_msgs_py import bag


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
