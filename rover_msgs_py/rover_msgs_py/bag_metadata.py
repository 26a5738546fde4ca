"""rosbag2's ``metadata.yaml``: the bag's files, topics, counts, times, QoS and compression, versions 1 to 9.

A rosbag2 bag is a folder with ``metadata.yaml`` and its storage files.  rosbag2 added fields over the
versions: compression (3), ``offered_qos_profiles`` (4, as a YAML string), ``files`` with per-file times and
counts (5), ``custom_data`` (6), ``type_description_hash`` (7), ``ros_distro`` (8), and in 9 the QoS profiles
became a YAML sequence with named policies (:mod:`rover_msgs_py.bag_qos`).  :func:`parse_metadata` reads every
version into one :class:`BagMetadata` (type names of the old ``pkg/Type`` form become ``pkg/msg/Type``) and
refuses a file that lacks a field its version requires, with the field's name; :func:`dump_metadata` writes
any version in rosbag2's key order (the suite writes 9).  The times are integer nanoseconds.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import yaml

from rover_msgs_py.bag_qos import BagQos, qos_list_from_metadata, qos_list_to_metadata
from rover_msgs_py.errors import BagError

__all__ = ["METADATA_FILE", "LATEST_VERSION", "SUPPORTED_VERSIONS", "TopicInfo", "FileInfo", "BagMetadata",
           "parse_metadata", "dump_metadata", "read_metadata", "write_metadata", "normalise_type_name"]

#: Name of the metadata file in a bag folder.
METADATA_FILE = "metadata.yaml"
#: The metadata version rosbag2 Jazzy writes, and the suite.
LATEST_VERSION = 9
#: Versions :func:`parse_metadata` reads.
SUPPORTED_VERSIONS = tuple(range(1, LATEST_VERSION + 1))
_ROOT = "rosbag2_bagfile_information"


def normalise_type_name(name: str) -> str:
    """``pkg/msg/Type`` for ``pkg/Type`` or ``pkg/msg/Type`` (rosbag2 wrote both in its early versions).

    Raises
    ------
    BagError
        ``name`` is not of either form.
    """
    parts = name.split("/") if isinstance(name, str) else []
    if len(parts) == 2 and all(parts):
        return f"{parts[0]}/msg/{parts[1]}"
    if len(parts) == 3 and all(parts) and parts[1] in ("msg", "srv", "action"):
        return name
    raise BagError(f"message type {name!r} is not of the form package/msg/Type")


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag.

    Attributes
    ----------
    name : str
        Topic name.
    type : str
        Message type, ``pkg/msg/Type``.
    serialization_format : str
        ``cdr`` for every rmw this suite knows.
    offered_qos_profiles : tuple of BagQos
        The QoS its publishers offered (empty for versions below 4).
    message_count : int
    type_description_hash : str
        ``RIHS01_...`` (versions from 7), or ``""``.
    """

    name: str
    type: str
    serialization_format: str = "cdr"
    offered_qos_profiles: tuple[BagQos, ...] = ()
    message_count: int = 0
    type_description_hash: str = ""


@dataclass(frozen=True)
class FileInfo:
    """One storage file of a bag (``files`` of versions from 5).

    Attributes
    ----------
    path : str
        Path relative to the bag folder.
    starting_time_ns : int
        Log time of its first message, ns since the epoch (of the recorder's clock).
    duration_ns : int
        Log time of its last message minus the first, ns.
    message_count : int
    """

    path: str
    starting_time_ns: int
    duration_ns: int
    message_count: int


@dataclass(frozen=True)
class BagMetadata:
    """The content of ``metadata.yaml``.

    Attributes
    ----------
    version : int
        Metadata version it was read from (or is written as).
    storage_identifier : str
        ``mcap`` or ``sqlite3``.
    relative_file_paths : tuple of str
        Storage files, in order.
    starting_time_ns, duration_ns : int
        Log time of the first message (ns since the epoch) and the span to the last, ns.
    message_count : int
    topics : tuple of TopicInfo
        ``topics_with_message_count``.
    files : tuple of FileInfo
        Per-file information (empty below version 5).
    compression_format : str
        ``""`` or ``zstd`` (rosbag2 compression; MCAP chunk compression is not listed here).
    compression_mode : str
        ``""``, ``FILE`` or ``MESSAGE``.
    custom_data : dict
        ``custom_data`` (version 6 on), str to str.
    ros_distro : str
        (version 8 on).
    """

    version: int
    storage_identifier: str
    relative_file_paths: tuple[str, ...]
    starting_time_ns: int
    duration_ns: int
    message_count: int
    topics: tuple[TopicInfo, ...]
    files: tuple[FileInfo, ...] = ()
    compression_format: str = ""
    compression_mode: str = ""
    custom_data: Mapping[str, str] = field(default_factory=dict)
    ros_distro: str = ""

    @property
    def end_time_ns(self) -> int:
        """Log time of the last message, ns."""
        return self.starting_time_ns + self.duration_ns

    def topic(self, name: str) -> TopicInfo:
        """The topic named ``name``; BagError if the bag has none."""
        for topic in self.topics:
            if topic.name == name:
                return topic
        raise BagError(f"the bag has no topic {name}; it has {', '.join(t.name for t in self.topics) or 'none'}")


# ---------------------------------------------------------------------------------------------------- reading
def _get(node: Mapping[str, Any], key: str, where: str, version: int):
    if not isinstance(node, Mapping) or key not in node:
        raise BagError(f"{where} lacks {key!r}, which metadata version {version} requires")
    return node[key]


def _int(value: Any, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise BagError(f"{what} must be an integer >= 0; got {value!r}")
    return value


def _nanoseconds(node: Any, key: str, what: str) -> int:
    if not isinstance(node, Mapping) or key not in node:
        raise BagError(f"{what} must be a map with {key!r}; got {node!r}")
    return _int(node[key], what)


def _text(value: Any, what: str) -> str:
    if value is None:
        return ""
    if not isinstance(value, str):
        raise BagError(f"{what} must be a string; got {value!r}")
    return value


def _topic(node: Any, index: int, version: int) -> TopicInfo:
    where = f"topics_with_message_count[{index}]"
    meta = _get(node, "topic_metadata", where, version)
    where_meta = f"{where}.topic_metadata"
    name = _text(_get(meta, "name", where_meta, version), f"{where_meta}.name")
    qos: tuple[BagQos, ...] = ()
    if version >= 4:
        try:
            qos = qos_list_from_metadata(_get(meta, "offered_qos_profiles", where_meta, version))
        except BagError as error:
            raise BagError(f"topic {name}: {error}") from None
    return TopicInfo(
        name=name,
        type=normalise_type_name(_get(meta, "type", where_meta, version)),
        serialization_format=_text(_get(meta, "serialization_format", where_meta, version),
                                   f"{where_meta}.serialization_format"),
        offered_qos_profiles=qos,
        message_count=_int(_get(node, "message_count", where, version), f"{where}.message_count"),
        type_description_hash=_text(_get(meta, "type_description_hash", where_meta, version),
                                    f"{where_meta}.type_description_hash") if version >= 7 else "")


def _file(node: Any, index: int, version: int) -> FileInfo:
    where = f"files[{index}]"
    return FileInfo(path=_text(_get(node, "path", where, version), f"{where}.path"),
                    starting_time_ns=_nanoseconds(_get(node, "starting_time", where, version),
                                                  "nanoseconds_since_epoch", f"{where}.starting_time"),
                    duration_ns=_nanoseconds(_get(node, "duration", where, version), "nanoseconds",
                                             f"{where}.duration"),
                    message_count=_int(_get(node, "message_count", where, version), f"{where}.message_count"))


def parse_metadata(source: str | Mapping[str, Any]) -> BagMetadata:
    """Read ``metadata.yaml`` text (or its parsed content) of any version in :data:`SUPPORTED_VERSIONS`.

    Raises
    ------
    BagError
        Not YAML, no ``rosbag2_bagfile_information``, an unsupported version, or a field missing or malformed for
        its version (the message names it).
    """
    if isinstance(source, str):
        try:
            source = yaml.safe_load(source)
        except yaml.YAMLError as error:
            raise BagError(f"metadata is not valid YAML: {' '.join(str(error).split())}") from None
    if not isinstance(source, Mapping) or not isinstance(source.get(_ROOT), Mapping):
        raise BagError(f"metadata has no {_ROOT!r} map at its root")
    root = source[_ROOT]
    version = root.get("version")
    if version not in SUPPORTED_VERSIONS or isinstance(version, bool):
        raise BagError(f"metadata version {version!r} is not supported; versions "
                       f"{SUPPORTED_VERSIONS[0]} to {SUPPORTED_VERSIONS[-1]} are")
    where = _ROOT

    def get(key):
        return _get(root, key, where, version)

    topics = get("topics_with_message_count")
    if topics is None:
        topics = []
    if not isinstance(topics, list):
        raise BagError("topics_with_message_count must be a sequence")
    paths = get("relative_file_paths")
    if not isinstance(paths, list) or not all(isinstance(p, str) and p for p in paths):
        raise BagError(f"relative_file_paths must be a sequence of file names; got {paths!r}")
    files = get("files") if version >= 5 else []
    if files is None:
        files = []
    if not isinstance(files, list):
        raise BagError("files must be a sequence")
    custom = get("custom_data") if version >= 6 else None
    if custom is not None and (not isinstance(custom, Mapping)
                               or not all(isinstance(k, str) and isinstance(v, str) for k, v in custom.items())):
        raise BagError(f"custom_data must map strings to strings; got {custom!r}")
    parsed_topics = tuple(_topic(t, i, version) for i, t in enumerate(topics))
    names = [t.name for t in parsed_topics]
    if len(set(names)) != len(names):
        twice = sorted(n for n in set(names) if names.count(n) > 1)
        raise BagError(f"topics_with_message_count lists a topic twice: {', '.join(twice)}")
    return BagMetadata(
        version=version,
        storage_identifier=_text(get("storage_identifier"), "storage_identifier"),
        relative_file_paths=tuple(paths),
        starting_time_ns=_nanoseconds(get("starting_time"), "nanoseconds_since_epoch", "starting_time"),
        duration_ns=_nanoseconds(get("duration"), "nanoseconds", "duration"),
        message_count=_int(get("message_count"), "message_count"),
        topics=parsed_topics,
        files=tuple(_file(f, i, version) for i, f in enumerate(files)),
        compression_format=_text(get("compression_format"), "compression_format") if version >= 3 else "",
        compression_mode=_text(get("compression_mode"), "compression_mode") if version >= 3 else "",
        custom_data=dict(custom or {}),
        ros_distro=_text(get("ros_distro"), "ros_distro") if version >= 8 else "")


# ---------------------------------------------------------------------------------------------------- writing
def _metadata_tree(meta: BagMetadata) -> dict[str, Any]:
    version = meta.version
    if version not in SUPPORTED_VERSIONS:
        raise BagError(f"metadata version {version!r} cannot be written; versions 1 to {LATEST_VERSION} can")

    def topic(t: TopicInfo) -> dict[str, Any]:
        node: dict[str, Any] = {"name": t.name, "type": t.type, "serialization_format": t.serialization_format}
        if version >= 4:
            node["offered_qos_profiles"] = qos_list_to_metadata(t.offered_qos_profiles, version)
        if version >= 7:
            node["type_description_hash"] = t.type_description_hash
        return {"topic_metadata": node, "message_count": t.message_count}

    root: dict[str, Any] = {
        "version": version,
        "storage_identifier": meta.storage_identifier,
        "duration": {"nanoseconds": meta.duration_ns},
        "starting_time": {"nanoseconds_since_epoch": meta.starting_time_ns},
        "message_count": meta.message_count,
        "topics_with_message_count": [topic(t) for t in meta.topics],
    }
    if version >= 3:
        root["compression_format"] = meta.compression_format
        root["compression_mode"] = meta.compression_mode
    root["relative_file_paths"] = list(meta.relative_file_paths)
    if version >= 5:
        root["files"] = [{"path": f.path, "starting_time": {"nanoseconds_since_epoch": f.starting_time_ns},
                          "duration": {"nanoseconds": f.duration_ns}, "message_count": f.message_count}
                         for f in meta.files]
    if version >= 6:
        root["custom_data"] = dict(meta.custom_data) or None
    if version >= 8:
        root["ros_distro"] = meta.ros_distro
    return {_ROOT: root}


def dump_metadata(meta: BagMetadata, *, root_key: bool = True) -> str:
    """``metadata.yaml`` text of ``meta`` in its version's layout (rosbag2's key order).

    Without ``root_key``, the map under ``rosbag2_bagfile_information`` alone: what rosbag2 stores in each MCAP
    file's ``rosbag2`` metadata record.
    """
    tree = _metadata_tree(meta)
    return yaml.safe_dump(tree if root_key else tree[_ROOT], sort_keys=False, default_flow_style=False, width=100)


def read_metadata(folder: str | os.PathLike[str]) -> BagMetadata:
    """Parse ``<folder>/metadata.yaml``.

    Raises
    ------
    BagError
        No such folder, no metadata file, or metadata that :func:`parse_metadata` refuses (the file is named).
    """
    folder = Path(folder)
    if not folder.exists():
        raise BagError(f"no bag at {folder}: it does not exist")
    if not folder.is_dir():
        raise BagError(f"{folder} is not a bag folder (a rosbag2 bag is a folder with {METADATA_FILE})")
    path = folder / METADATA_FILE
    if not path.is_file():
        raise BagError(f"{folder} has no {METADATA_FILE}; if its recorder was killed, `bag recover {folder}` "
                       "rebuilds it")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise BagError(f"cannot read {path}: {error}") from None
    try:
        return parse_metadata(text)
    except BagError as error:
        raise BagError(f"{path}: {error}") from None


def write_metadata(folder: str | os.PathLike[str], meta: BagMetadata) -> Path:
    """Write ``<folder>/metadata.yaml`` atomically (a temporary file renamed over it); its path."""
    path = Path(folder) / METADATA_FILE
    tmp = path.with_name(METADATA_FILE + ".tmp")
    tmp.write_text(dump_metadata(meta), encoding="utf-8")
    os.replace(tmp, path)
    return path

