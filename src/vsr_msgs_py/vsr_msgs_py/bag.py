"""Write, check, recover and read rosbag2 bags (ROS 2 Jazzy: metadata version 9, mcap storage).

Pure Python on top of ``mcap``, so a run records without rosbag2's C++ libraries and its bags
open in ``ros2 bag``, rosbags and mcap readers. A resumed run appends a file ``<bag>_<k>.mcap``
to its bag, as rosbag2 does when it splits a recording.
"""

from __future__ import annotations

import importlib
import json
import os
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

VERSION = 9  # rosbag2_storage/bag_metadata.hpp: BagMetadata::version
PROFILE = 'ros2'
MAGIC = b'\x89MCAP0\r\n'
CHUNK_SIZE = 768 * 1024  # libmcap's DefaultChunkSize, which rosbag2_storage_mcap keeps
NO_TIME = 2**63 - 1  # nanoseconds::max(): rosbag2's starting_time of a bag/file without messages
_FOOTER_START = b'\x02' + (20).to_bytes(8, 'little')  # Footer opcode + record length
_ERRORS = (McapError, struct.error, ValueError, EOFError)

# rosbag2_cpp/.../local_message_definition_source.cpp's regex and primitives: the same schemas.
_PACKAGE_TYPE = re.compile(r'^([a-zA-Z0-9_]+)/(?:msg/|srv/)?([a-zA-Z0-9_]+)$')
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+', re.ASCII)
_PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
               'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string'}


def message_definition(type_name: str) -> tuple[str, str]:
    """(encoding, text) rosbag2 Jazzy stores as a type's schema: its .msg, then each dependency
    once (depth first, sorted like its std::set) after '\\n', 80 '=', '\\nMSG: pkg/T\\n'. Only
    pkg/msg/Type: where rosbag2 falls back to ros2idl or 'unknown', mcap_ros2 or rosbags fail.
    """
    if '/msg/' not in type_name:
        raise ValueError(f'{type_name!r}: only pkg/msg/Type topics can be recorded')
    seen: set[str] = set()

    def expand(name: str) -> str:
        try:
            package, base = _PACKAGE_TYPE.match(name).groups()
            text = (Path(get_package_share_directory(package)) / 'msg' / f'{base}.msg').read_text()
        except (AttributeError, PackageNotFoundError, OSError):
            raise ValueError(f'no .msg definition found for {name}') from None
        for dep in sorted({t if '/' in t else f'{package}/{t}'
                           for t in _MSG_FIELD_TYPE.findall(text) if t not in _PRIMITIVES}):
            if dep not in seen:
                seen.add(dep)
                text += f'\n{"=" * 80}\nMSG: {dep}\n' + expand(dep)
        return text

    return 'ros2msg', expand(type_name)


def type_hash(type_name: str) -> str:
    """RIHS01 hash of a type, from the .json rosidl generates next to its .msg ('' if none)."""
    package, kind, name = type_name.split('/')
    try:
        path = Path(get_package_share_directory(package)) / kind / f'{name}.json'
        hashes = json.loads(path.read_text())['type_hashes']
    except (PackageNotFoundError, OSError, ValueError, KeyError):
        return ''
    return next((h['hash_string'] for h in hashes if h['type_name'] == type_name), '')


def _yaml(node) -> str:
    """safe_dump's YAML (any valid YAML reads in rosbag2's yaml-cpp), by libyaml if there:
    3x faster, and flush() rewrites metadata.yaml each time."""
    return yaml.dump(node, Dumper=getattr(yaml, 'CSafeDumper', yaml.SafeDumper), sort_keys=False)


def qos_dict(qos) -> dict:
    """An rclpy QoSProfile as rosbag2 v9 writes it: policies as rmw strings, times sec/nsec."""
    def rmw_time(d):
        return {'sec': d.nanoseconds // 10**9, 'nsec': d.nanoseconds % 10**9}
    return {'history': qos.history.short_key, 'depth': qos.depth,
            'reliability': qos.reliability.short_key, 'durability': qos.durability.short_key,
            'deadline': rmw_time(qos.deadline), 'lifespan': rmw_time(qos.lifespan),
            'liveliness': qos.liveliness.short_key,
            'liveliness_lease_duration': rmw_time(qos.liveliness_lease_duration),
            'avoid_ros_namespace_conventions': qos.avoid_ros_namespace_conventions}


@dataclass
class _Topic:
    name: str
    type: str
    qos: list  # qos_dict()s
    hash: str
    schema: tuple[str, str] | None  # (encoding, text)
    count: int = 0  # in all files
    channel: int = 0  # its id in the open file


@dataclass
class _File:
    path: str
    start: int = NO_TIME
    end: int = 0
    count: int = 0


def _metadata(files: list[_File], topics: dict, custom_data, ros_distro: str) -> dict:
    """rosbag2's BagMetadata (what is under rosbag2_bagfile_information), keys in v9's order."""
    def span(start, end, count):  # starting_time, duration
        return {'nanoseconds_since_epoch': start}, {'nanoseconds': end - start if count else 0}
    count = sum(f.count for f in files)
    start, duration = span(min((f.start for f in files), default=NO_TIME),
                           max((f.end for f in files if f.count), default=0), count)
    return {'version': VERSION, 'storage_identifier': 'mcap', 'duration': duration,
            'starting_time': start, 'message_count': count, 'topics_with_message_count': [
                {'topic_metadata': {'name': t.name, 'type': t.type, 'serialization_format': 'cdr',
                                    'offered_qos_profiles': t.qos,
                                    'type_description_hash': t.hash},
                 'message_count': t.count} for t in topics.values()],
            'compression_format': '', 'compression_mode': '',
            'relative_file_paths': [f.path for f in files],
            'files': [dict(zip(('path', 'starting_time', 'duration', 'message_count'),
                               (f.path, *span(f.start, f.end, f.count), f.count)))
                      for f in files],
            'custom_data': custom_data or None, 'ros_distro': ros_distro}


def _write_metadata(directory: Path, metadata: dict) -> None:
    """Replace metadata.yaml so a kill leaves the old or the new one, never half of one."""
    path = directory / 'metadata.yaml'
    with open(path.with_suffix('.yaml.tmp'), 'w') as f:
        f.write(_yaml({'rosbag2_bagfile_information': metadata}))
        f.flush()
        os.fsync(f.fileno())
    os.replace(f.name, path)
    dir_fd = os.open(directory, os.O_RDONLY)
    os.fsync(dir_fd)
    os.close(dir_fd)


class BagWriter:
    """Records serialized (CDR) messages into a rosbag2 bag directory, one mcap file a session.

    append=True continues a complete bag in a new file <bag>_<k>.mcap (k = files so far), its
    topics registered in it at once, as rosbag2 re-registers all topics in each split file.
    flush() finishes the chunk and fsyncs, so what was written survives a SIGKILL; recover()
    then completes the bag. Not thread-safe.
    """

    def __init__(self, directory, *, custom_data: dict | None = None,
                 chunk_size: int = CHUNK_SIZE, append: bool = False):
        self.directory, info, self._files, self._topics = Path(directory), {}, [], {}
        if not append:
            try:
                self.directory.mkdir(parents=True)  # rosbag2 too refuses an existing bag directory
            except FileExistsError:
                raise ValueError(f'{directory} exists: a bag is there (append to it, or choose '
                                 'another folder)') from None
        else:
            try:
                info, self._files, self._topics = _check(self.directory)
            except IncompleteBag as err:  # its message says what `vsr-bag recover` does
                raise IncompleteBag(f'cannot append to an incomplete bag: {err}') from None
        custom_data = {**(info.get('custom_data') or {}), **(custom_data or {})}
        self.custom_data = {str(k): str(v) for k, v in custom_data.items()}
        self.ros_distro = info.get('ros_distro') or os.environ.get('ROS_DISTRO') or 'jazzy'
        self._inherited = set(self._topics)  # the bag's topics, not add_topic()ed again yet
        self._open(f'{self.directory.name}_{len(self._files)}.mcap', chunk_size)

    def _open(self, name: str, chunk_size: int, recovering: bool = False) -> None:
        self._current, self._recovering, self._schemas = _File(name), recovering, {}
        self._files.append(self._current)
        self._path = self.directory / (name + '.recovering' * recovering)
        self._file = open(self._path, 'wb')
        # CRCs on (rosbag2 turns chunk CRCs off): they let recover() trust a chunk it reads.
        self._mcap = Writer(self._file, chunk_size=chunk_size,
                            compression=CompressionType.NONE, enable_crcs=True)
        self._mcap.start(PROFILE, f'vsr_bag; {LIBRARY_IDENTIFIER}')
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': _yaml(self.metadata())})
        for topic in self._topics.values():
            self._register(topic)
        if not recovering:
            self.flush()

    def _register(self, topic: _Topic) -> None:
        if topic.type not in self._schemas:
            self._schemas[topic.type] = self._mcap.register_schema(
                topic.type, topic.schema[0], topic.schema[1].encode())
        topic.channel = self._mcap.register_channel(
            topic.name, 'cdr', self._schemas[topic.type],
            {'offered_qos_profiles': _yaml(topic.qos), 'topic_type_hash': topic.hash})

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self._topics.values())

    def add_topic(self, name: str, type_name: str, qos_profiles=(), *,
                  _definition: tuple[str, str] | None = None, _hash: str | None = None) -> None:
        """Register a topic before writing to it; qos_profiles are rclpy QoSProfiles (or dicts).

        `ros2 bag record` stores the publishers' endpoint QoS (history unknown, depth 0,
        infinite times); a publisher's own QoSProfile replays as well. A topic of the appended
        bag (same type) stays as recorded.
        """
        if (old := self._topics.get(name)) is not None:
            if name not in self._inherited or old.type != type_name:
                raise ValueError(f'topic {name!r} already added' + (
                    f' as {old.type}' if old.type != type_name else ''))
            return self._inherited.discard(name)
        known = next((t.schema for t in self._topics.values() if t.type == type_name), None)
        self._topics[name] = topic = _Topic(
            name, type_name, [q if isinstance(q, dict) else qos_dict(q) for q in qos_profiles],
            type_hash(type_name) if _hash is None else _hash,
            _definition or known or message_definition(type_name))
        self._register(topic)

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None, sequence: int = 0) -> None:
        """Append one serialized message; log_time is rosbag2's recv_timestamp."""
        if (info := self._topics.get(topic)) is None:
            raise ValueError(f'topic {topic!r} was not added')
        self._mcap.add_message(info.channel, log_time_ns, bytes(data),
                               log_time_ns if publish_time_ns is None else publish_time_ns,
                               sequence)
        info.count += 1
        f = self._current
        f.count, f.start, f.end = f.count + 1, min(f.start, log_time_ns), max(f.end, log_time_ns)

    def metadata(self) -> dict:
        """rosbag2's BagMetadata as of now, over all files of the bag."""
        return _metadata(self._files, self._topics, self.custom_data, self.ros_distro)

    def flush(self) -> None:
        """Make all written so far survive a kill: finish the chunk, fsync, rewrite metadata.yaml
        (where recover() finds topics added since, which reach the mcap with the next chunk)."""
        self._mcap.flush()  # finishes the open chunk (if it has messages) and its index
        os.fsync(self._file.fileno())
        if not self._recovering:
            _write_metadata(self.directory, self.metadata())

    def close(self) -> None:
        """Write the mcap summary and footer, then the final metadata.yaml."""
        if self._file.closed:
            return
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': _yaml(self.metadata())})
        self._mcap.finish()
        os.fsync(self._file.fileno())
        self._file.close()
        if self._recovering:
            os.replace(self._path, self.directory / self._current.path)
        else:
            _write_metadata(self.directory, self.metadata())

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class IncompleteBag(ValueError):
    """A bag whose writer did not close it (killed): recover() completes it."""


class EmptyFile(ValueError):
    """A storage file of no bytes at all: its writer died before its header."""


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


def _read_metadata(directory: Path) -> dict:
    if not directory.is_dir():
        raise ValueError(f'{directory}: no such bag directory')
    if not (path := directory / 'metadata.yaml').is_file():
        raise ValueError(f'{directory}: no metadata.yaml, so not a rosbag2 bag' + (
            f' (it has .mcap files: `vsr-bag recover {directory}` rebuilds it)'
            if list(directory.glob('*.mcap')) else ''))
    try:
        info = yaml.safe_load(path.read_text())['rosbag2_bagfile_information']
        names, storage = list(info['relative_file_paths']), info['storage_identifier']
        entries = [(e['path'], e['message_count']) for e in info['files']]
        topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count'] or []}
    except (yaml.YAMLError, OSError, TypeError, KeyError) as err:
        raise ValueError(f'{path}: not a rosbag2 metadata file ({err!r})') from None
    if storage != 'mcap' or not names or not isinstance(info.get('version'), int):
        raise ValueError(f'{path}: a rosbag2 bag this tool did not write (storage {storage!r})')
    return {**info, 'names': names, 'entries': entries, 'topics': topics}


def _summary(path: Path, directory: Path):
    """The summary of a closed mcap of ours; a ValueError saying what is wrong otherwise."""
    if not path.is_file():
        raise ValueError(f'{directory}: its storage file {path.name} is missing')
    if (size := path.stat().st_size) == 0:
        raise EmptyFile(f'{path}: empty .mcap (its writer died before writing anything)')
    with open(path, 'rb') as f:
        try:
            reader = make_reader(f)
            profile = reader.get_header().profile
        except _ERRORS:
            raise ValueError(f'{path}: not an MCAP file (or not even its header is whole)'
                             ) from None
        if profile != PROFILE:
            raise ValueError(f'{path}: a foreign MCAP (profile {profile!r}, not ros2)')
        f.seek(max(0, size - 37))
        tail, summary = f.read(), None
        try:  # a closed mcap ends with Footer + magic; a killed writer's does not
            if tail[:9] == _FOOTER_START and tail[-8:] == MAGIC:
                summary = reader.get_summary()
        except _ERRORS:
            pass
    if summary is None or summary.statistics is None:
        raise IncompleteBag(f'{path}: truncated, its writer did not close it (killed?); '
                         f'`vsr-bag recover {directory}` saves what was flushed')
    return summary


def _qos(channel_metadata: dict) -> list:
    return yaml.safe_load(channel_metadata.get('offered_qos_profiles') or '[]') or []


def _scan(directory: Path, names: list[str]) -> tuple[list[_File], dict[str, _Topic]]:
    """Files and topics (counts over all files) as the closed mcap files say."""
    files, topics = [], {}
    for name in names:
        summary = _summary(directory / name, directory)
        stats = summary.statistics
        files.append(_File(name, stats.message_start_time if stats.message_count else NO_TIME,
                           stats.message_end_time, stats.message_count))
        for c in summary.channels.values():
            if (schema := summary.schemas.get(c.schema_id)) is None:
                raise ValueError(f'{directory / name}: topic {c.topic} has no schema')
            topic = topics.setdefault(c.topic, _Topic(
                c.topic, schema.name, _qos(c.metadata), c.metadata.get('topic_type_hash', ''),
                (schema.encoding, schema.data.decode())))
            if topic.type != schema.name:
                raise ValueError(f'{directory}: topic {c.topic} is {topic.type}, in {name} '
                                 f'{schema.name}')
            topic.count += stats.channel_message_counts.get(c.id, 0)
    return files, topics


def _check(directory: Path):
    info = _read_metadata(directory)
    files, topics = _scan(directory, info['names'])
    if {n: t.type for n, t in topics.items()} != {
            n: t['topic_metadata']['type'] for n, t in info['topics'].items()}:
        raise ValueError(f'{directory}: the topics of its mcap files do not match '
                         'metadata.yaml (a foreign mcap?)')
    if ([(f.path, f.count) for f in files], {n: t.count for n, t in topics.items()}) != (
            info['entries'], {n: t['message_count'] for n, t in info['topics'].items()}):
        raise IncompleteBag(f'{directory}: metadata.yaml counts {info.get("message_count")} '
                         f'messages, its mcap files {sum(f.count for f in files)} (or per file '
                         f'or topic differ); `vsr-bag recover {directory}` rewrites it')
    return info, files, topics


def _info(directory: Path, files: list[_File], topics: dict[str, _Topic], repaired=()):
    return BagInfo(directory, {directory / f.path: f.count for f in files},
                   sum(f.count for f in files), min((f.start for f in files), default=NO_TIME),
                   max((f.end for f in files if f.count), default=0),
                   {n: (t.type, t.count) for n, t in topics.items()}, list(repaired),
                   {n: t.qos for n, t in topics.items()}, {n: t.hash for n, t in topics.items()})


def check(directory) -> BagInfo:
    """Open a bag far enough to be sure it reads; raise ValueError saying what is wrong."""
    return _info(Path(directory), *_check(Path(directory))[1:])


def messages(directory, topics=None):
    """(topic, type, data, log_time_ns) of a bag, file by file, each in log-time order; raises
    check()'s ValueError at once for a bad bag. topics (names), if given, filters."""
    paths = list(check(directory).files)

    def generate():
        for path in paths:
            with open(path, 'rb') as f:
                for schema, channel, m in make_reader(f).iter_messages(
                        topics=None if topics is None else list(topics), log_time_order=True):
                    yield channel.topic, schema.name, m.data, m.log_time
    return generate()


def _records(path: Path):
    """An mcap's records up to the first damaged one: every intact chunk, all that was flushed."""
    with open(path, 'rb') as f:
        try:
            yield from StreamReader(f, validate_crcs=True).records
        except _ERRORS:
            return  # a truncated (or torn) record: all before it is kept


def _repair(directory: Path, name: str, known: dict[str, _Topic], custom_data, ros_distro: str) -> None:
    """Rewrite a killed writer's mcap from its intact records, then the known topics it lacks."""
    w = BagWriter.__new__(BagWriter)
    w.directory, w.custom_data, w.ros_distro, w._files, w._topics, w._inherited = (
        directory, custom_data or {}, ros_distro, [], {}, set())
    w._open(name, CHUNK_SIZE, recovering=True)
    channels, schemas = {}, {}
    try:
        for record in _records(directory / name):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel) and record.topic not in w._topics:
                if (schema := schemas.get(record.schema_id)) is None:
                    raise ValueError(f'{directory / name}: topic {record.topic} has no schema')
                w.add_topic(record.topic, schema.name, _qos(record.metadata),
                            _definition=(schema.encoding, schema.data.decode()),
                            _hash=record.metadata.get('topic_type_hash', ''))
                channels[record.id] = record.topic
            elif isinstance(record, Message) and record.channel_id in channels:
                w.write(channels[record.channel_id], record.data, record.log_time,
                        record.publish_time, record.sequence)
        for t in known.values():  # added, but no record of it was flushed in this file
            try:
                if t.name not in w._topics:
                    w.add_topic(t.name, t.type, t.qos, _definition=t.schema, _hash=t.hash)
            except ValueError:
                pass  # its definition is gone too; it had no messages to lose
        w.close()
    finally:
        if not w._file.closed:
            w._file.close()
            w._path.unlink(missing_ok=True)


def recover(directory) -> BagInfo:
    """Complete a killed writer's bag: rewrite each file that lacks its footer, drop an empty
    last one (a killed append's), rewrite metadata.yaml from the files (or rebuild it, as `ros2
    bag reindex`) keeping custom_data. Returns its BagInfo, .repaired the files rewritten."""
    directory, info, known = Path(directory), {}, {}
    if (directory / 'metadata.yaml').exists():
        info = _read_metadata(directory)
        names = info['names']
        known = {n: _Topic(n, m['type'], m.get('offered_qos_profiles') or [],
                           m.get('type_description_hash', ''), None)
                 for n, m in ((n, t['topic_metadata']) for n, t in info['topics'].items())}
    elif not directory.is_dir():
        raise ValueError(f'{directory}: no such bag directory')
    elif not (names := sorted((p.name for p in directory.glob('*.mcap')),
                              key=lambda n: (len(n), n))):  # <bag>_9 before <bag>_10
        raise ValueError(f'{directory}: no metadata.yaml and no .mcap file')
    broken = []
    for name in list(names):
        try:
            _summary(directory / name, directory)
        except IncompleteBag:
            broken.append(name)
        except EmptyFile:
            if not name == names[-1] != names[0]:
                raise
            (directory / name).unlink()  # an appended file with not even a header: nothing to lose
            names.remove(name)
    for n, t in _scan(directory, [n for n in names if n not in broken])[1].items():
        k = known.setdefault(n, t)
        k.schema = k.schema or t.schema  # the intact files' schemas: its .msg may be gone
    distro = info.get('ros_distro') or 'jazzy'
    for name in broken:
        _repair(directory, name, known, info.get('custom_data'), distro)
    files, topics = _scan(directory, names)
    _write_metadata(directory, _metadata(files, topics, info.get('custom_data'), distro))
    return _info(directory, files, topics, [directory / n for n in broken])


# The interface packages whose message types a bag or the graph may name: a type name
# comes from the network or a file, and is imported only if it is one of these.
INTERFACES = ('vsr_msgs', 'std_msgs', 'builtin_interfaces', 'action_msgs', 'unique_identifier_msgs',
              'rcl_interfaces', 'rosgraph_msgs', 'geometry_msgs', 'sensor_msgs', 'diagnostic_msgs')


def message_type(type_name: str):
    """The Python class of an installed message type 'pkg/msg/Type' of INTERFACES."""
    parts = type_name.split('/')
    if len(parts) != 3 or parts[0] not in INTERFACES or parts[1] != 'msg' or not parts[2].isidentifier():
        raise ValueError(f'{type_name[:80]!r} is not a message type of {", ".join(INTERFACES)}')
    package, kind, name = parts
    try:
        kind = getattr(importlib.import_module(f'{package}.{kind}'), name)
    except (ImportError, AttributeError):
        raise ValueError(f'message type {type_name} is not installed') from None
    if not hasattr(kind, 'get_fields_and_field_types'):
        raise ValueError(f'{type_name} is not a message type')
    return kind


def adapted_qos(offered: list[dict]) -> QoSProfile:
    """QoS that matches every offered profile (qos_dict()s) and loses nothing they keep:
    reliable and transient-local where all of them are, as rosbag2's adaptive QoS; endpoint
    QoS does not tell the depth, so up to 1000 messages (a generation's results) are kept."""
    def every(policy, value):
        return bool(offered) and all(q.get(policy) == value for q in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE if every('reliability', 'reliable')
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if every('durability', 'transient_local')
                      else DurabilityPolicy.VOLATILE)
