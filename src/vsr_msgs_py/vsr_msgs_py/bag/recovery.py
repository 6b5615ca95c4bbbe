"""Complete the bag of a killed writer: everything it flushed is kept."""

from pathlib import Path

from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader

from vsr_msgs_py.bag.metadata import Topic, bag_metadata, channel_qos, read_metadata, write_metadata
from vsr_msgs_py.bag.reader import (
    MCAP_ERRORS,
    BagInfo,
    EmptyFile,
    IncompleteBag,
    bag_info,
    closed_summary,
    files_and_topics,
)
from vsr_msgs_py.bag.writer import BagWriter


def _records(path: Path):
    """An mcap's records up to the first damaged one: every intact chunk, all that was flushed."""
    with open(path, "rb") as f:
        try:
            yield from StreamReader(f, validate_crcs=True).records
        except MCAP_ERRORS:
            return  # a truncated (or torn) record: all before it is kept


def _repair(directory: Path, name: str, known: dict[str, Topic], custom_data, ros_distro: str) -> None:
    """Rewrite a killed writer's mcap from its intact records, then the known topics it lacks."""
    channels, schemas, added = {}, {}, set()
    with BagWriter(directory, replacing=name, custom_data=custom_data, ros_distro=ros_distro) as writer:
        for record in _records(directory / name):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel) and record.topic not in added:
                if (schema := schemas.get(record.schema_id)) is None:
                    raise ValueError(f"{directory / name}: topic {record.topic} has no schema")
                writer.add_topic(record.topic, schema.name, channel_qos(record.metadata),
                                 definition=(schema.encoding, schema.data.decode()),
                                 hash_string=record.metadata.get("topic_type_hash", ""))
                channels[record.id] = record.topic
                added.add(record.topic)
            elif isinstance(record, Message) and record.channel_id in channels:
                writer.write(channels[record.channel_id], record.data, record.log_time,
                             record.publish_time, record.sequence)
        for t in known.values():  # added, but no record of it was flushed in this file
            try:
                if t.name not in added:
                    writer.add_topic(t.name, t.type, t.qos, definition=t.schema, hash_string=t.hash)
            except ValueError:
                pass  # its definition is gone too; it had no messages to lose
        writer.close()  # in the block, so that a failure to finish removes the new file too


def recover(directory) -> BagInfo:
    """Complete a killed writer's bag: rewrite each file that lacks its footer, drop an empty
    last one (a killed append's), rewrite metadata.yaml from the files (or rebuild it, as `ros2
    bag reindex`) keeping custom_data. Returns its BagInfo, .repaired the files rewritten."""
    directory, info, known = Path(directory), {}, {}
    if (directory / "metadata.yaml").exists():
        info = read_metadata(directory)
        names = info["names"]
        known = {n: Topic(n, m["type"], m.get("offered_qos_profiles") or [],
                          m.get("type_description_hash", ""), None)
                 for n, m in ((n, t["topic_metadata"]) for n, t in info["topics"].items())}
    elif not directory.is_dir():
        raise ValueError(f"{directory}: no such bag directory")
    elif not (names := sorted((p.name for p in directory.glob("*.mcap")),
                              key=lambda n: (len(n), n))):  # <bag>_9 before <bag>_10
        raise ValueError(f"{directory}: no metadata.yaml and no .mcap file")
    broken = []
    for name in list(names):
        try:
            closed_summary(directory / name, directory)
        except IncompleteBag:
            broken.append(name)
        except EmptyFile:
            if not name == names[-1] != names[0]:
                raise
            (directory / name).unlink()  # an appended file with not even a header: nothing to lose
            names.remove(name)
    for n, t in files_and_topics(directory, [n for n in names if n not in broken])[1].items():
        k = known.setdefault(n, t)
        k.schema = k.schema or t.schema  # the intact files' schemas: its .msg may be gone
    distro = info.get("ros_distro") or "jazzy"
    for name in broken:
        _repair(directory, name, known, info.get("custom_data"), distro)
    files, topics = files_and_topics(directory, names)
    write_metadata(directory, bag_metadata(files, topics, info.get("custom_data"), distro))
    return bag_info(directory, files, topics, [directory / n for n in broken])
