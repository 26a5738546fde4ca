"""Open a rosbag2 bag, check that its metadata and its files agree, and read its messages in time order.

:func:`open_bag` accepts the bags rosbag2 writes, metadata versions 1 to 9 (:mod:`rover_msgs_py.bag_metadata`),
storage ``mcap`` or ``sqlite3``, one file or several, with MCAP chunk compression or rosbag2's ``file`` or
``message`` zstd compression.  Before anything is read it checks what a player relies on, and refuses with one
sentence naming the file and the disagreement: every listed file exists and is whole (an MCAP file with its
summary), the per-topic message counts and types of ``metadata.yaml`` are those of the files, every topic of
the files is in the metadata, and no storage file of the folder is left out of it.  :meth:`Bag.messages` then
merges the files' messages by log time (decompressing as needed).  A ``file``-compressed bag is decompressed into a temporary folder that
:meth:`Bag.close` removes.
"""

from __future__ import annotations

import heapq
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator, NamedTuple

import zstandard

from rover_msgs_py.bag_metadata import BagMetadata, TopicInfo, normalise_type_name, read_metadata
from rover_msgs_py.bag_storage import (STORAGE_SUFFIXES, FileContent, StoredChannel, iter_mcap_messages,
                                       iter_sqlite3_messages, read_mcap_content, read_sqlite3_content)
from rover_msgs_py.errors import BagError

__all__ = ["BagMessage", "Bag", "open_bag", "decompress_file"]

_STORAGES = {"mcap": (read_mcap_content, iter_mcap_messages), "sqlite3": (read_sqlite3_content, iter_sqlite3_messages)}


class BagMessage(NamedTuple):
    """One recorded message: topic, log time (ns since the epoch of the recorder's clock), raw CDR bytes."""

    topic: str
    log_time_ns: int
    data: bytes


def decompress_file(source: Path, target: Path) -> None:
    """Decompress the zstd file ``source`` (rosbag2's ``file`` compression) into ``target``.

    Raises
    ------
    BagError
        ``source`` is not zstd data.
    """
    try:
        with open(source, "rb") as src, open(target, "wb") as dst:
            zstandard.ZstdDecompressor().copy_stream(src, dst)
    except zstandard.ZstdError as error:
        raise BagError(f"{source} is not a zstd-compressed file ({error})") from None


@dataclass
class _File:
    path: Path          # the file read (decompressed copy for file compression)
    listed: str         # its name in metadata.yaml
    content: FileContent


class Bag:
    """An open, checked bag.  Use :func:`open_bag`; close it (or use it as a context manager).

    Attributes
    ----------
    path : Path
        The bag folder.
    metadata : BagMetadata
        Its ``metadata.yaml``.
    """

    def __init__(self, path: Path, metadata: BagMetadata, files: list[_File], tmp: tempfile.TemporaryDirectory | None):
        self.path = path
        self.metadata = metadata
        self._files = files
        self._tmp = tmp
        self._channels: dict[str, StoredChannel] = {}
        for file in files:
            for channel in file.content.channels:
                self._channels.setdefault(channel.topic, channel)

    # ------------------------------------------------------------------------------------------------ queries
    @property
    def topics(self) -> tuple[TopicInfo, ...]:
        """The topics of the metadata, in its order."""
        return self.metadata.topics

    @property
    def size_bytes(self) -> int:
        """Bytes of the storage files as they lie in the folder (compressed ones compressed)."""
        return sum((self.path / f.listed).stat().st_size for f in self._files)

    @property
    def file_names(self) -> tuple[str, ...]:
        """The storage files as listed."""
        return tuple(f.listed for f in self._files)

    @property
    def message_compression(self) -> bool:
        """Each message's bytes are zstd-compressed in the files (rosbag2 ``message`` compression)."""
        return self.metadata.compression_mode.lower() == "message"

    def chunk_compressions(self) -> tuple[str, ...]:
        """MCAP chunk compressions found in the files (``""`` for uncompressed chunks)."""
        return tuple(sorted({c for f in self._files for c in f.content.compressions}))

    def definition(self, topic: str) -> tuple[str, str]:
        """``(schema encoding, definition text)`` the files store for ``topic`` (``("", "")`` for sqlite3)."""
        channel = self._channels.get(topic)
        return (channel.schema_encoding, channel.schema_text) if channel else ("", "")

    # ------------------------------------------------------------------------------------------------ messages
    def messages(self, topics: Iterable[str] | None = None, *, start_ns: int | None = None,
                 end_ns: int | None = None) -> Iterator[BagMessage]:
        """The messages of ``topics`` (default all) with log times in ``[start_ns, end_ns)``, in log-time order.

        Messages of equal log time keep their file order.  Message-compressed bytes are decompressed.
        """
        wanted = None if topics is None else tuple(topics)
        read = _STORAGES[self.metadata.storage_identifier][1]
        streams = [read(f.path, wanted, start_ns=start_ns, end_ns=end_ns) for f in self._files]
        merged = streams[0] if len(streams) == 1 else heapq.merge(*streams, key=lambda m: m[1])
        if not self.message_compression:
            for topic, stamp, data in merged:
                yield BagMessage(topic, stamp, data)
            return
        decompressor = zstandard.ZstdDecompressor()
        for topic, stamp, data in merged:
            try:
                yield BagMessage(topic, stamp, decompressor.decompress(data))
            except zstandard.ZstdError as error:
                raise BagError(f"a {topic} message of {self.path} is not zstd data although the bag says "
                               f"message compression ({error})") from None

    # ------------------------------------------------------------------------------------------------ closing
    def close(self) -> None:
        """Remove the decompressed copies, if any."""
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def __enter__(self) -> "Bag":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _check_agreement(metadata: BagMetadata, files: list[_File], folder: Path) -> None:
    counts: dict[str, int] = {}
    types: dict[str, str] = {}
    for file in files:
        for channel in file.content.channels:
            if channel.type:
                try:
                    types.setdefault(channel.topic, normalise_type_name(channel.type))
                except BagError:
                    types.setdefault(channel.topic, channel.type)
        for topic, n in file.content.counts.items():
            counts[topic] = counts.get(topic, 0) + n
    listed = {t.name: t for t in metadata.topics}
    for topic, n in counts.items():
        if n and topic not in listed:
            raise BagError(f"{folder}: the files hold {n} messages of {topic}, which metadata.yaml does not list")
    for name, topic in listed.items():
        held = counts.get(name, 0)
        if held != topic.message_count:
            raise BagError(f"{folder}: metadata.yaml says {name} has {topic.message_count} messages; the files "
                           f"hold {held}")
        if name in types and types[name] != topic.type:
            raise BagError(f"{folder}: metadata.yaml says {name} is {topic.type}; the files say {types[name]}")
    total = sum(counts.values())
    if total != metadata.message_count:
        raise BagError(f"{folder}: metadata.yaml says {metadata.message_count} messages in all; the files hold "
                       f"{total}")
    for info in metadata.files:
        held = next((f.content.message_count for f in files if f.listed == info.path), None)
        if held is not None and held != info.message_count:
            raise BagError(f"{folder}: metadata.yaml says {info.path} has {info.message_count} messages; it "
                           f"holds {held}")


def open_bag(path: str | os.PathLike[str]) -> Bag:
    """Open and check the bag folder ``path``.

    Raises
    ------
    BagError
        No such folder, no or unreadable metadata, an unknown storage or compression, a missing, truncated or
        corrupt file, or metadata that disagrees with the files; the message says which.
    """
    folder = Path(path)
    metadata = read_metadata(folder)
    if metadata.storage_identifier not in _STORAGES:
        raise BagError(f"{folder}: storage {metadata.storage_identifier!r} is not supported; mcap and sqlite3 are")
    mode = metadata.compression_mode.lower()
    if mode not in ("", "none", "file", "message"):
        raise BagError(f"{folder}: compression mode {metadata.compression_mode!r} is unknown; FILE and MESSAGE are")
    if mode in ("file", "message") and metadata.compression_format.lower() != "zstd":
        raise BagError(f"{folder}: compression format {metadata.compression_format!r} is not supported; zstd is")
    if not metadata.relative_file_paths:
        raise BagError(f"{folder}: metadata.yaml lists no storage file")
    suffix = STORAGE_SUFFIXES[metadata.storage_identifier]
    unlisted = sorted(p.name for p in folder.iterdir() if p.name.endswith((suffix, suffix + ".zstd"))
                      and p.name not in metadata.relative_file_paths)
    if unlisted:
        raise BagError(f"{folder} holds {', '.join(unlisted)}, which metadata.yaml does not list (was its recorder "
                       "killed?); `bag recover` rebuilds the bag from every file")
    tmp = tempfile.TemporaryDirectory(prefix="rover_bag_") if mode == "file" else None
    read_content = _STORAGES[metadata.storage_identifier][0]
    files: list[_File] = []
    try:
        for name in metadata.relative_file_paths:
            listed = folder / name
            if not listed.is_file():
                raise BagError(f"{folder}: metadata.yaml lists {name}, which is not in the folder")
            read = listed
            if tmp is not None:
                read = Path(tmp.name) / (name[:-5] if name.endswith(".zstd") else name)
                decompress_file(listed, read)
            try:
                content = read_content(read)
            except BagError as error:
                raise BagError(str(error).replace(str(read), str(listed))) from None
            files.append(_File(read, name, content))
        _check_agreement(metadata, files, folder)
    except BaseException:
        if tmp is not None:
            tmp.cleanup()
        raise
    return Bag(folder, metadata, files, tmp)
