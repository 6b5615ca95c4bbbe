"""Record serialized messages into a rosbag2 bag, one mcap file a session.

Pure Python on top of ``mcap``, so a run records without rosbag2's C++ libraries and its bags
open in ``ros2 bag``, rosbags and mcap readers. A resumed run appends a file ``<bag>_<k>.mcap``
to its bag, as rosbag2 does when it splits a recording.
"""

from __future__ import annotations

import os
from pathlib import Path

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from vsr_msgs_py.bag.metadata import (
    PROFILE,
    StorageFile,
    Topic,
    bag_metadata,
    message_definition,
    qos_dict,
    to_yaml,
    type_hash,
    write_metadata,
)
from vsr_msgs_py.bag.reader import IncompleteBag, read_bag

CHUNK_SIZE = 768 * 1024  # libmcap's DefaultChunkSize, which rosbag2_storage_mcap keeps


class BagWriter:
    """Records serialized (CDR) messages into a rosbag2 bag directory, one mcap file a session.

    append=True continues a complete bag in a new file <bag>_<k>.mcap (k = files so far), its
    topics registered in it at once, as rosbag2 re-registers all topics in each split file.
    replacing=NAME writes the bag's file NAME anew, as recover() does a killed writer's: into
    NAME.recovering, which replaces NAME on close and is removed if the `with` block raises;
    custom_data is kept as given and metadata.yaml is left to the caller.
    flush() finishes the chunk and fsyncs, so what was written survives a SIGKILL; recover()
    then completes the bag. Not thread-safe.
    """

    def __init__(self, directory, *, custom_data: dict | None = None, chunk_size: int = CHUNK_SIZE,
                 append: bool = False, replacing: str | None = None, ros_distro: str | None = None):
        """ros_distro is the bag's distribution (default: the appended bag's, else $ROS_DISTRO's)."""
        self.directory, info, self._files, self._topics = Path(directory), {}, [], {}
        if append and replacing is not None:
            raise ValueError(f"{directory}: a writer appends to a bag or replaces its file {replacing}, not both")
        if append:
            try:
                info, self._files, self._topics = read_bag(self.directory)
            except IncompleteBag as err:  # its message says what `vsr-bag recover` does
                raise IncompleteBag(f"cannot append to an incomplete bag: {err}") from None
        elif replacing is None:
            try:
                self.directory.mkdir(parents=True)  # rosbag2 too refuses an existing bag directory
            except FileExistsError:
                raise ValueError(f"{directory} exists: a bag is there (append to it, or choose "
                                 "another folder)") from None
        custom_data = {**(info.get("custom_data") or {}), **(custom_data or {})}
        self._replacing = replacing is not None
        self.custom_data = custom_data if self._replacing else {str(k): str(v) for k, v in custom_data.items()}
        self.ros_distro = ros_distro or info.get("ros_distro") or os.environ.get("ROS_DISTRO") or "jazzy"
        self._inherited = set(self._topics)  # the bag's topics, not add_topic()ed again yet
        self._listed: set[str] | None = None  # the topics metadata.yaml lists (None: not written)
        self._current = StorageFile(replacing or f"{self.directory.name}_{len(self._files)}.mcap")
        self._files.append(self._current)
        self._path = self.directory / (self._current.path + ".recovering" * self._replacing)
        self._schemas: dict[str, int] = {}  # type name: its schema id in the open file
        self._file = open(self._path, "wb")
        # CRCs on (rosbag2 turns chunk CRCs off): they let recover() trust a chunk it reads.
        self._mcap = Writer(self._file, chunk_size=chunk_size,
                            compression=CompressionType.NONE, enable_crcs=True)
        self._mcap.start(PROFILE, f"vsr_bag; {LIBRARY_IDENTIFIER}")
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": to_yaml(self.metadata())})
        for topic in self._topics.values():
            self._register(topic)
        if not self._replacing:
            self.flush()

    def _register(self, topic: Topic) -> None:
        if topic.type not in self._schemas:
            self._schemas[topic.type] = self._mcap.register_schema(
                topic.type, topic.schema[0], topic.schema[1].encode())
        topic.channel = self._mcap.register_channel(
            topic.name, "cdr", self._schemas[topic.type],
            {"offered_qos_profiles": to_yaml(topic.qos), "topic_type_hash": topic.hash})

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self._topics.values())

    def add_topic(self, name: str, type_name: str, qos_profiles=(), *,
                  definition: tuple[str, str] | None = None, hash_string: str | None = None) -> None:
        """Register a topic before writing to it; qos_profiles are rclpy QoSProfiles (or dicts).

        `ros2 bag record` stores the publishers' endpoint QoS (history unknown, depth 0,
        infinite times); a publisher's own QoSProfile replays as well. A topic of the appended
        bag (same type) stays as recorded. definition (encoding, text) and hash_string are the
        type's schema and RIHS01 hash as a bag recorded them; by default, the installed type's.
        """
        if (old := self._topics.get(name)) is not None:
            if name not in self._inherited or old.type != type_name:
                raise ValueError(f"topic {name!r} already added" + (
                    f" as {old.type}" if old.type != type_name else ""))
            return self._inherited.discard(name)
        known = next((t.schema for t in self._topics.values() if t.type == type_name), None)
        self._topics[name] = topic = Topic(
            name, type_name, [q if isinstance(q, dict) else qos_dict(q) for q in qos_profiles],
            type_hash(type_name) if hash_string is None else hash_string,
            definition or known or message_definition(type_name))
        self._register(topic)

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None, sequence: int = 0) -> None:
        """Append one serialized message; log_time is rosbag2's recv_timestamp."""
        if (info := self._topics.get(topic)) is None:
            raise ValueError(f"topic {topic!r} was not added")
        self._mcap.add_message(info.channel, log_time_ns, bytes(data),
                               log_time_ns if publish_time_ns is None else publish_time_ns,
                               sequence)
        info.count += 1
        f = self._current
        f.count, f.start, f.end = f.count + 1, min(f.start, log_time_ns), max(f.end, log_time_ns)

    def metadata(self) -> dict:
        """rosbag2's BagMetadata as of now, over all files of the bag."""
        return bag_metadata(self._files, self._topics, self.custom_data, self.ros_distro)

    def flush(self) -> None:
        """Make all written so far survive a kill: finish the chunk, fsync, and rewrite
        metadata.yaml if topics were added since (recover() finds them there: they reach the
        mcap with the next chunk). Its counts are stale until close(); recover() counts the
        files'."""
        self._mcap.flush()  # finishes the open chunk (if it has messages) and its index
        os.fsync(self._file.fileno())
        if not self._replacing and self._topics.keys() != self._listed:
            write_metadata(self.directory, self.metadata())
            self._listed = set(self._topics)

    def close(self) -> None:
        """Write the mcap summary and footer, then the final metadata.yaml (or, replacing, put
        the new file in the old one's place)."""
        if self._file.closed:
            return
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": to_yaml(self.metadata())})
        self._mcap.finish()
        os.fsync(self._file.fileno())
        self._file.close()
        if self._replacing:
            os.replace(self._path, self.directory / self._current.path)
        else:
            write_metadata(self.directory, self.metadata())

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, kind, error, trace) -> None:
        if kind is not None and self._replacing:  # a failed rewrite: the bag keeps the file it had
            self._file.close()
            self._path.unlink(missing_ok=True)
        else:
            self.close()
