"""Recover a bag whose recorder was killed: every whole chunk of its files, as a new, valid bag.

A recorder killed with SIGKILL (or a power cut) leaves its last MCAP file without summary and footer, possibly
with a torn last chunk, and ``metadata.yaml`` missing or stale.  rosbag2 cannot play that; neither can Foxglove.
:func:`recover_bag` reads each storage file from the front (:func:`~rover_msgs_py.bag_storage.salvage_mcap`),
keeps every message of every whole chunk, and writes them (decompressed, where the bag used rosbag2's
``message`` compression), file by file, topic QoS and definitions as the files
recorded them, into a *new* bag folder (``<bag>_recovered`` by default): the damaged bag is left as it is.  The
files are found from ``metadata.yaml`` where it can be read, plus any ``*.mcap`` / ``*.mcap.zstd`` of the
folder it does not list (those written after it), in the order of their split index.
"""

from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import zstandard

from rover_msgs_py.bag_metadata import METADATA_FILE, BagMetadata, parse_metadata
from rover_msgs_py.bag_qos import qos_list_from_text
from rover_msgs_py.bag_reader import decompress_file
from rover_msgs_py.bag_storage import salvage_mcap
from rover_msgs_py.bag_writer import BagWriter, WriterOptions
from rover_msgs_py.errors import BagError

__all__ = ["FileRecovery", "Recovery", "recover_bag", "default_recovery_path"]

_ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"   # a CDR message starts with its encapsulation (0x00 0x01 ...), never with it
_SPLIT_INDEX = re.compile(r"_(\d+)\.mcap(\.zstd)?$")


@dataclass(frozen=True)
class FileRecovery:
    """What was kept of one storage file.

    Attributes
    ----------
    path : str
        The file, relative to the damaged bag.
    kept : int
        Messages kept.
    complete : bool
        The file was whole (summary and footer): nothing was lost from it.
    stopped : str
        Why reading stopped before its end ("" if it did not).
    last_log_time_ns : int
        Log time of its last message kept (0 if none).
    """

    path: str
    kept: int
    complete: bool
    stopped: str
    last_log_time_ns: int


@dataclass(frozen=True)
class Recovery:
    """The result of :func:`recover_bag`.

    Attributes
    ----------
    path : Path
        The new bag.
    metadata : BagMetadata
        Its metadata.
    files : tuple of FileRecovery
    """

    path: Path
    metadata: BagMetadata
    files: tuple[FileRecovery, ...]

    @property
    def kept(self) -> int:
        """Messages kept in all."""
        return sum(f.kept for f in self.files)

    def text(self) -> str:
        """Lines for the user: per file what was kept, then the total and where."""
        lines = []
        for f in self.files:
            state = "whole" if f.complete else f"torn ({f.stopped or 'no summary'})"
            lines.append(f"  {f.path}: {f.kept} messages kept, {state}")
        topics = len([t for t in self.metadata.topics if t.message_count])
        lines.append(f"recovered {self.kept} messages of {topics} topics into {self.path}")
        return "\n".join(lines)


def default_recovery_path(bag: str | os.PathLike[str]) -> Path:
    """``<bag>_recovered`` beside ``bag``."""
    bag = Path(bag)
    return bag.with_name(bag.name + "_recovered")


def _storage_files(folder: Path) -> list[str]:
    listed: list[str] = []
    meta = folder / METADATA_FILE
    if meta.is_file():
        try:
            listed = list(parse_metadata(meta.read_text(encoding="utf-8")).relative_file_paths)
        except (BagError, UnicodeDecodeError):
            listed = []
    found = [p.name for p in folder.iterdir() if p.is_file() and (p.name.endswith(".mcap")
                                                                     or p.name.endswith(".mcap.zstd"))]

    def index(name: str) -> tuple[int, str]:
        match = _SPLIT_INDEX.search(name)
        return (int(match.group(1)) if match else -1, name)

    names = [n for n in listed if (folder / n).is_file()]
    names += sorted((n for n in found if n not in names), key=index)
    return names


def recover_bag(bag: str | os.PathLike[str], output: str | os.PathLike[str] | None = None) -> Recovery:
    """Write what can be read of the damaged bag ``bag`` into the new bag ``output``.

    Parameters
    ----------
    bag : path
        The damaged bag folder.
    output : path, optional
        The new bag folder (default :func:`default_recovery_path`); it must not exist.

    Returns
    -------
    Recovery

    Raises
    ------
    BagError
        ``bag`` is missing or holds no MCAP file, ``output`` exists, or a file is not MCAP at all.
    """
    folder = Path(bag)
    if not folder.is_dir():
        raise BagError(f"no bag at {folder}: it does not exist" if not folder.exists()
                       else f"{folder} is not a bag folder")
    target = Path(output) if output is not None else default_recovery_path(folder)
    if target.exists():
        raise BagError(f"{target} exists already; not overwriting it (give another --output)")
    names = _storage_files(folder)
    if not names:
        raise BagError(f"{folder} holds no MCAP storage file (*.mcap) to recover")
    salvages = []
    with tempfile.TemporaryDirectory(prefix="rover_recover_") as tmp:
        for name in names:
            path = folder / name
            if name.endswith(".zstd"):
                path = Path(tmp) / name[:-5]
                decompress_file(folder / name, path)
            salvages.append((name, salvage_mcap(path)))
    writer = BagWriter(target, WriterOptions(custom_data={"recovered_from": folder.name}))
    decompress = zstandard.ZstdDecompressor().decompress
    handles: dict[str, int] = {}
    files = []
    try:
        for number, (name, salvage) in enumerate(salvages):
            if number:
                writer.split()
            for channel in salvage.channels:
                if channel.topic in handles or not channel.type:
                    continue
                handles[channel.topic] = writer.add_topic(
                    channel.topic, channel.type, offered_qos_profiles=qos_list_from_text(channel.qos_text),
                    type_hash=channel.type_hash, definition=channel.schema_text or None,
                    serialization_format=channel.message_encoding)
            kept = 0
            last = 0
            for topic, stamp, data in salvage.messages:
                if topic in handles:
                    # rosbag2 "message" compression: the recovered bag holds the messages uncompressed.
                    writer.write(handles[topic], stamp, decompress(data) if data[:4] == _ZSTD_MAGIC else data)
                    kept += 1
                    last = stamp
            files.append(FileRecovery(name, kept, salvage.complete, salvage.error, last))
        metadata = writer.close()
    except BaseException:
        writer.abort()
        raise
    return Recovery(target, metadata, tuple(files))
