"""What rosbag2 (ROS 2 Jazzy: metadata version 9, mcap storage) records about a bag: its topics
(type, message definition, type hash, offered QoS), its storage files, and metadata.yaml."""

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

import yaml
from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

VERSION = 9  # rosbag2_storage/bag_metadata.hpp: BagMetadata::version
PROFILE = "ros2"  # the MCAP profile of rosbag2's storage files
NO_TIME = 2**63 - 1  # nanoseconds::max(): rosbag2's starting_time of a bag/file without messages
LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml's: a bag's metadata.yaml 5x faster


class IncompleteBag(ValueError):
    """A bag whose writer did not close it (killed): recover() completes it."""


class EmptyFile(ValueError):
    """A storage file of no bytes at all: its writer died before its header."""

# rosbag2_cpp/.../local_message_definition_source.cpp's regex and primitives: the same schemas.
_PACKAGE_TYPE = re.compile(r"^([a-zA-Z0-9_]+)/(?:msg/|srv/)?([a-zA-Z0-9_]+)$")
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+", re.ASCII)
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
               "uint16", "int32", "uint32", "int64", "uint64", "string"}


def message_definition(type_name: str) -> tuple[str, str]:
    """(encoding, text) rosbag2 Jazzy stores as a type's schema: its .msg, then each dependency
    once (depth first, sorted like its std::set) after '\\n', 80 '=', '\\nMSG: pkg/T\\n'. Only
    pkg/msg/Type: where rosbag2 falls back to ros2idl or 'unknown', mcap_ros2 or rosbags fail.
    """
    if "/msg/" not in type_name:
        raise ValueError(f"{type_name!r}: only pkg/msg/Type topics can be recorded")
    seen: set[str] = set()

    def expand(name: str) -> str:
        try:
            package, base = _PACKAGE_TYPE.match(name).groups()
            text = (Path(get_package_share_directory(package)) / "msg" / f"{base}.msg").read_text()
        except (AttributeError, PackageNotFoundError, OSError):
            raise ValueError(f"no .msg definition found for {name}") from None
        for dep in sorted({t if "/" in t else f"{package}/{t}"
                           for t in _MSG_FIELD_TYPE.findall(text) if t not in _PRIMITIVES}):
            if dep not in seen:
                seen.add(dep)
                text += f"\n{'=' * 80}\nMSG: {dep}\n" + expand(dep)
        return text

    return "ros2msg", expand(type_name)


def type_hash(type_name: str) -> str:
    """RIHS01 hash of a type, from the .json rosidl generates next to its .msg ('' if none)."""
    package, kind, name = type_name.split("/")
    try:
        path = Path(get_package_share_directory(package)) / kind / f"{name}.json"
        hashes = json.loads(path.read_text())["type_hashes"]
    except (PackageNotFoundError, OSError, ValueError, KeyError):
        return ""
    return next((h["hash_string"] for h in hashes if h["type_name"] == type_name), "")


def to_yaml(node) -> str:
    """safe_dump's YAML (any valid YAML reads in rosbag2's yaml-cpp), by libyaml's emitter
    if there (3x faster)."""
    return yaml.dump(node, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper), sort_keys=False)


def qos_dict(qos) -> dict:
    """An rclpy QoSProfile as rosbag2 v9 writes it: policies as rmw strings, times sec/nsec."""
    def rmw_time(d):
        return {"sec": d.nanoseconds // 10**9, "nsec": d.nanoseconds % 10**9}
    return {"history": qos.history.short_key, "depth": qos.depth,
            "reliability": qos.reliability.short_key, "durability": qos.durability.short_key,
            "deadline": rmw_time(qos.deadline), "lifespan": rmw_time(qos.lifespan),
            "liveliness": qos.liveliness.short_key,
            "liveliness_lease_duration": rmw_time(qos.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": qos.avoid_ros_namespace_conventions}


def channel_qos(channel_metadata: dict) -> list:
    """The offered QoS profiles (qos_dict()s) an mcap channel of rosbag2 holds."""
    return yaml.load(channel_metadata.get("offered_qos_profiles") or "[]", Loader=LOADER) or []


@dataclass
class Topic:
    name: str
    type: str
    qos: list  # qos_dict()s
    hash: str
    schema: tuple[str, str] | None  # (encoding, text)
    count: int = 0  # in all files
    channel: int = 0  # its id in the open file


@dataclass
class StorageFile:
    path: str  # relative to the bag directory
    start: int = NO_TIME
    end: int = 0
    count: int = 0


def bag_metadata(files: list[StorageFile], topics: dict[str, Topic], custom_data, ros_distro: str) -> dict:
    """rosbag2's BagMetadata (what is under rosbag2_bagfile_information), keys in v9's order."""
    def span(start, end, count):  # starting_time, duration
        return {"nanoseconds_since_epoch": start}, {"nanoseconds": end - start if count else 0}
    count = sum(f.count for f in files)
    start, duration = span(min((f.start for f in files), default=NO_TIME),
                           max((f.end for f in files if f.count), default=0), count)
    return {"version": VERSION, "storage_identifier": "mcap", "duration": duration,
            "starting_time": start, "message_count": count, "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type, "serialization_format": "cdr",
                                    "offered_qos_profiles": t.qos,
                                    "type_description_hash": t.hash},
                 "message_count": t.count} for t in topics.values()],
            "compression_format": "", "compression_mode": "",
            "relative_file_paths": [f.path for f in files],
            "files": [dict(zip(("path", "starting_time", "duration", "message_count"),
                               (f.path, *span(f.start, f.end, f.count), f.count)))
                      for f in files],
            "custom_data": custom_data or None, "ros_distro": ros_distro}


def write_metadata(directory: Path, metadata: dict) -> None:
    """Replace metadata.yaml so a kill leaves the old or the new one, never half of one."""
    path = directory / "metadata.yaml"
    with open(path.with_suffix(".yaml.tmp"), "w") as f:
        f.write(to_yaml({"rosbag2_bagfile_information": metadata}))
        f.flush()
        os.fsync(f.fileno())
    os.replace(f.name, path)
    dir_fd = os.open(directory, os.O_RDONLY)
    os.fsync(dir_fd)
    os.close(dir_fd)


def read_metadata(directory: Path) -> dict:
    """A bag's metadata.yaml (what is under rosbag2_bagfile_information), with its file names
    ('names'), (path, message count) of each file ('entries') and its topics by name ('topics')."""
    if not directory.is_dir():
        raise ValueError(f"{directory}: no such bag directory")
    if not (path := directory / "metadata.yaml").is_file():
        if list(directory.glob("*.mcap")):        # a writer killed before its first metadata.yaml
            raise IncompleteBag(f"{directory}: no metadata.yaml, but .mcap files: its writer was killed; "
                                f"`vsr-bag recover {directory}` rebuilds it")
        raise ValueError(f"{directory}: no metadata.yaml, so not a rosbag2 bag")
    try:
        info = yaml.load(path.read_text(), Loader=LOADER)["rosbag2_bagfile_information"]
        names, storage = list(info["relative_file_paths"]), info["storage_identifier"]
        entries = [(e["path"], e["message_count"]) for e in info["files"]]
        topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"] or []}
    except (yaml.YAMLError, OSError, TypeError, KeyError) as err:
        raise ValueError(f"{path}: not a rosbag2 metadata file ({err!r})") from None
    if storage != "mcap" or not names or not isinstance(info.get("version"), int):
        raise ValueError(f"{path}: a rosbag2 bag this tool did not write (storage {storage!r})")
    return {**info, "names": names, "entries": entries, "topics": topics}
