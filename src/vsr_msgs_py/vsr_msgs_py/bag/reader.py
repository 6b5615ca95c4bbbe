"""Check and read bags: a bag reads only when each of its mcap files is closed and all of them
agree with its metadata.yaml; an error says what is wrong, and if `vsr-bag recover` mends it."""

import struct
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader

from vsr_msgs_py.bag.metadata import (
    NO_TIME,
    PROFILE,
    EmptyFile,
    IncompleteBag,
    StorageFile,
    Topic,
    channel_qos,
    read_metadata,
)

MAGIC = b"\x89MCAP0\r\n"
_FOOTER_START = b"\x02" + (20).to_bytes(8, "little")  # Footer opcode + record length
MCAP_ERRORS = (McapError, struct.error, ValueError, EOFError)  # what reading a damaged mcap raises


@dataclass
class BagInfo:
    directory: Path
    files: dict[Path, int]  # the storage files in order: message count of each
    message_count: int
    start_ns: int  # NO_TIME without messages
    end_ns: int
    topics: dict[str, tuple[str, int]] = field(default_factory=dict)  # name: (type, count)
    repaired: list[Path] = field(default_factory=list)  # the files recover() rewrote
    qos: dict[str, list] = field(default_factory=dict)  # name: offered QoS (qos_dict()s)
    hashes: dict[str, str] = field(default_factory=dict)  # name: RIHS01 hash of its type, as recorded

    @property
    def duration_ns(self) -> int:
        return self.end_ns - self.start_ns if self.message_count else 0


def closed_summary(path: Path, directory: Path):
    """The summary of a closed mcap of ours; a ValueError saying what is wrong otherwise."""
    if not path.is_file():
        raise ValueError(f"{directory}: its storage file {path.name} is missing")
    if (size := path.stat().st_size) == 0:
        raise EmptyFile(f"{path}: empty .mcap (its writer died before writing anything)")
    with open(path, "rb") as f:
        try:
            reader = make_reader(f)
            profile = reader.get_header().profile
        except MCAP_ERRORS:
            raise ValueError(f"{path}: not an MCAP file (or not even its header is whole)"
                             ) from None
        if profile != PROFILE:
            raise ValueError(f"{path}: a foreign MCAP (profile {profile!r}, not ros2)")
        f.seek(max(0, size - 37))
        tail, summary = f.read(), None
        try:  # a closed mcap ends with Footer + magic; a killed writer's does not
            if tail[:9] == _FOOTER_START and tail[-8:] == MAGIC:
                summary = reader.get_summary()
        except MCAP_ERRORS:
            pass
    if summary is None or summary.statistics is None:
        raise IncompleteBag(f"{path}: truncated, its writer did not close it (killed?); "
                            f"`vsr-bag recover {directory}` saves what was flushed")
    return summary


def files_and_topics(directory: Path, names: list[str]) -> tuple[list[StorageFile], dict[str, Topic]]:
    """Files and topics (counts over all files) as the closed mcap files say."""
    files, topics = [], {}
    for name in names:
        summary = closed_summary(directory / name, directory)
        stats = summary.statistics
        files.append(StorageFile(name, stats.message_start_time if stats.message_count else NO_TIME,
                                 stats.message_end_time, stats.message_count))
        for c in summary.channels.values():
            if (schema := summary.schemas.get(c.schema_id)) is None:
                raise ValueError(f"{directory / name}: topic {c.topic} has no schema")
            topic = topics.setdefault(c.topic, Topic(
                c.topic, schema.name, channel_qos(c.metadata), c.metadata.get("topic_type_hash", ""),
                (schema.encoding, schema.data.decode())))
            if topic.type != schema.name:
                raise ValueError(f"{directory}: topic {c.topic} is {topic.type}, in {name} "
                                 f"{schema.name}")
            topic.count += stats.channel_message_counts.get(c.id, 0)
    return files, topics


def read_bag(directory: Path) -> tuple[dict, list[StorageFile], dict[str, Topic]]:
    """(read_metadata(), files, topics) of a bag whose mcap files agree with its metadata.yaml."""
    info = read_metadata(directory)
    files, topics = files_and_topics(directory, info["names"])
    if {n: t.type for n, t in topics.items()} != {
            n: t["topic_metadata"]["type"] for n, t in info["topics"].items()}:
        raise ValueError(f"{directory}: the topics of its mcap files do not match "
                         "metadata.yaml (a foreign mcap?)")
    if ([(f.path, f.count) for f in files], {n: t.count for n, t in topics.items()}) != (
            info["entries"], {n: t["message_count"] for n, t in info["topics"].items()}):
        raise IncompleteBag(f"{directory}: metadata.yaml counts {info.get('message_count')} "
                            f"messages, its mcap files {sum(f.count for f in files)} (or per file "
                            f"or topic differ); `vsr-bag recover {directory}` rewrites it")
    return info, files, topics


def bag_info(directory: Path, files: list[StorageFile], topics: dict[str, Topic], repaired=()) -> BagInfo:
    return BagInfo(directory, {directory / f.path: f.count for f in files},
                   sum(f.count for f in files), min((f.start for f in files), default=NO_TIME),
                   max((f.end for f in files if f.count), default=0),
                   {n: (t.type, t.count) for n, t in topics.items()}, list(repaired),
                   {n: t.qos for n, t in topics.items()}, {n: t.hash for n, t in topics.items()})


def check(directory) -> BagInfo:
    """Open a bag far enough to be sure it reads; raise ValueError saying what is wrong."""
    return bag_info(Path(directory), *read_bag(Path(directory))[1:])


def messages(directory, topics=None):
    """(topic, type, data, log_time_ns) of a bag, file by file, each in log-time order; raises
    check()'s ValueError at once for a bad bag. topics (names), if given, filters."""
    paths = list(check(directory).files)

    def generate():
        for path in paths:
            with open(path, "rb") as f:
                for schema, channel, m in make_reader(f).iter_messages(
                        topics=None if topics is None else list(topics), log_time_order=True):
                    yield channel.topic, schema.name, m.data, m.log_time
    return generate()
