"""Write a rosbag2 bag: a folder of MCAP files, split by size or duration, optionally compressed, with metadata.

:class:`BagWriter` is the storage side of the recorder (``bag record``) and of ``bag recover``.  It writes one
:class:`~rover_msgs_py.bag_storage.McapFileWriter` at a time, named as rosbag2 names them (``<bag>_0.mcap``,
``<bag>_1.mcap``, ...), moves to the next file when the current one reaches ``max_bag_size_bytes`` or spans
``max_bag_duration_s``, and writes ``metadata.yaml`` (version 9) at each split and at the end.  Compression as
rosbag2 offers it: the MCAP storage's chunk compression (``storage_preset_profile`` ``zstd_fast`` /
``zstd_small``; the files stay indexed and Foxglove reads them directly), or rosbag2's own ``compression_mode``
``file`` (each closed file becomes ``<file>.zstd``) or ``message`` (each message's bytes are zstd-compressed).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Mapping, Sequence

import zstandard

from rover_msgs_py.bag_metadata import LATEST_VERSION, BagMetadata, FileInfo, TopicInfo, dump_metadata, write_metadata
from rover_msgs_py.bag_qos import BagQos, qos_list_to_text
from rover_msgs_py.bag_storage import McapFileWriter
from rover_msgs_py.bag_types import message_definition
from rover_msgs_py.bag_types import type_hash as type_hash_of
from rover_msgs_py.errors import BagError

__all__ = ["STORAGE_PRESETS", "COMPRESSION_MODES", "COMPRESSION_FORMATS", "WriterOptions", "BagWriter",
           "compress_file"]

#: MCAP storage presets: chunk compression and zstd level (rosbag2_storage_mcap's names).
STORAGE_PRESETS: Mapping[str, tuple[str, int]] = {"none": ("", 0), "zstd_fast": ("zstd", 1),
                                                   "zstd_small": ("zstd", 19)}
#: rosbag2 compression modes.
COMPRESSION_MODES = ("none", "file", "message")
#: rosbag2 compression formats.
COMPRESSION_FORMATS = ("zstd",)
_ZSTD_LEVEL = 1


@dataclass(frozen=True)
class WriterOptions:
    """How a bag is written.

    Attributes
    ----------
    max_bag_size_bytes : int
        Split when a file reaches this size (0: never).
    max_bag_duration_s : float
        Split when a file spans this much log time, s (0: never).
    storage_preset_profile : str
        One of :data:`STORAGE_PRESETS`.
    compression_mode : str
        One of :data:`COMPRESSION_MODES`.
    compression_format : str
        ``zstd`` with a compression mode other than ``none``, else ``""``.
    chunk_interval_s : float
        Longest age of an open chunk, s: what a SIGKILL can lose.
    chunk_size_bytes : int
        Largest chunk, bytes.
    custom_data : Mapping[str, str]
        ``custom_data`` of the metadata.
    ros_distro : str
    """

    max_bag_size_bytes: int = 0
    max_bag_duration_s: float = 0.0
    storage_preset_profile: str = "none"
    compression_mode: str = "none"
    compression_format: str = ""
    chunk_interval_s: float = 0.5
    chunk_size_bytes: int = 1 << 20
    custom_data: Mapping[str, str] = field(default_factory=dict)
    ros_distro: str = "jazzy"

    def __post_init__(self) -> None:
        if isinstance(self.max_bag_size_bytes, bool) or not isinstance(self.max_bag_size_bytes, int) \
                or self.max_bag_size_bytes < 0:
            raise BagError(f"max bag size must be an integer >= 0 bytes; got {self.max_bag_size_bytes!r}")
        if not (isinstance(self.max_bag_duration_s, (int, float)) and self.max_bag_duration_s >= 0):
            raise BagError(f"max bag duration must be >= 0 s; got {self.max_bag_duration_s!r}")
        if self.storage_preset_profile not in STORAGE_PRESETS:
            raise BagError(f"storage preset profile must be one of {', '.join(STORAGE_PRESETS)}; "
                           f"got {self.storage_preset_profile!r}")
        if self.compression_mode not in COMPRESSION_MODES:
            raise BagError(f"compression mode must be one of {', '.join(COMPRESSION_MODES)}; "
                           f"got {self.compression_mode!r}")
        if self.compression_mode != "none" and self.compression_format not in COMPRESSION_FORMATS:
            raise BagError(f"compression mode {self.compression_mode} needs --compression-format zstd")
        if self.compression_mode == "none" and self.compression_format:
            raise BagError(f"compression format {self.compression_format} needs a compression mode (file or "
                           "message)")
        if self.compression_mode != "none" and self.storage_preset_profile != "none":
            raise BagError("choose either a storage preset profile (MCAP chunk compression) or a rosbag2 "
                           "compression mode, not both")


def compress_file(path: Path) -> Path:
    """zstd-compress ``path`` into ``<path>.zstd`` (the frame records its size) and remove ``path``; the new path."""
    target = path.with_name(path.name + ".zstd")
    tmp = path.with_name(path.name + ".zstd.tmp")
    with open(path, "rb") as source, open(tmp, "wb") as sink:
        zstandard.ZstdCompressor(level=_ZSTD_LEVEL).copy_stream(source, sink, size=path.stat().st_size)
    os.replace(tmp, target)
    path.unlink()
    return target


@dataclass
class _Topic:
    info: TopicInfo
    definition: str
    count: int = 0


class BagWriter:
    """Write one bag folder.

    Not thread-safe: one thread calls every method.

    Parameters
    ----------
    path : path
        The bag folder to create; it must not exist.
    options : WriterOptions, optional

    Raises
    ------
    BagError
        ``path`` exists (nothing is touched), or its parent cannot hold it.
    """

    def __init__(self, path: str | os.PathLike[str], options: WriterOptions | None = None):
        self.path = Path(path)
        self.options = options or WriterOptions()
        if self.path.exists() or self.path.is_symlink():
            raise BagError(f"{self.path} exists already; not overwriting it (choose another output)")
        try:
            self.path.mkdir(parents=True)
        except OSError as error:
            raise BagError(f"cannot create the bag folder {self.path}: {error.strerror}") from None
        self._chunk_compression, self._level = STORAGE_PRESETS[self.options.storage_preset_profile]
        self._message_compressor = (zstandard.ZstdCompressor(level=_ZSTD_LEVEL)
                                    if self.options.compression_mode == "message" else None)
        self._topics: list[_Topic] = []
        self._files: list[FileInfo] = []
        self._closed_bytes = 0
        self._file: McapFileWriter | None = None
        self._channel_of: list[int] = []
        self._closed = False
        self._open_file()

    # ------------------------------------------------------------------------------------------------ state
    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(t.count for t in self._topics)

    @property
    def size_bytes(self) -> int:
        """Bytes written so far (closed files plus the open one)."""
        return self._closed_bytes + (self._file.size_bytes if self._file is not None else 0)

    def topic_names(self) -> tuple[str, ...]:
        """Topics added, in order."""
        return tuple(t.info.name for t in self._topics)

    # ------------------------------------------------------------------------------------------------ writing
    def _open_file(self) -> None:
        name = f"{self.path.name}_{len(self._files)}.mcap"
        self._file = McapFileWriter(self.path / name, compression=self._chunk_compression,
                                    compression_level=self._level or 1, chunk_size=self.options.chunk_size_bytes,
                                    chunk_interval_s=self.options.chunk_interval_s)
        self._channel_of = [self._add_channel(t) for t in self._topics]

    def _add_channel(self, topic: _Topic) -> int:
        schema = self._file.add_schema(topic.info.type, topic.definition)
        return self._file.add_channel(topic.info.name, schema,
                                      qos_text=qos_list_to_text(topic.info.offered_qos_profiles),
                                      type_hash=topic.info.type_description_hash,
                                      message_encoding=topic.info.serialization_format)

    def add_topic(self, name: str, type_name: str, *, offered_qos_profiles: Sequence[BagQos] = (),
                  type_hash: str = "", definition: str | None = None, serialization_format: str = "cdr") -> int:
        """Add a topic; the handle that :meth:`write` takes.

        Parameters
        ----------
        name, type_name : str
            Topic and message type (``pkg/msg/Type``).
        offered_qos_profiles : sequence of BagQos
            Its publishers' QoS.
        type_hash : str
            ``RIHS01_...`` (default: rosbags' hash of the type where it knows it).
        definition : str, optional
            Its ``ros2msg`` definition (default: from the installed ``.msg`` files).

        Raises
        ------
        BagError
            The topic is already in the bag, or its type has no definition.
        """
        if name in self.topic_names():
            raise BagError(f"topic {name} is already in the bag {self.path}")
        text = message_definition(type_name) if definition is None else definition
        topic = _Topic(TopicInfo(name=name, type=type_name, serialization_format=serialization_format,
                                 offered_qos_profiles=tuple(offered_qos_profiles),
                                 type_description_hash=type_hash or type_hash_of(type_name)), text)
        self._topics.append(topic)
        self._channel_of.append(self._add_channel(topic))
        return len(self._topics) - 1

    def write(self, handle: int, log_time_ns: int, data: bytes) -> None:
        """Write one message of topic ``handle`` (raw CDR) at ``log_time_ns``; split first if a limit is reached."""
        file = self._file
        if (self.options.max_bag_size_bytes and file.size_bytes >= self.options.max_bag_size_bytes
                and file.message_count) or (
                self.options.max_bag_duration_s and file.start_time_ns is not None
                and log_time_ns - file.start_time_ns >= self.options.max_bag_duration_s * 1e9):
            self.split()
            file = self._file
        if self._message_compressor is not None:
            data = self._message_compressor.compress(data)
        file.write(self._channel_of[handle], log_time_ns, data)
        self._topics[handle].count += 1

    def flush_due(self) -> None:
        """Close the open chunk if it is older than ``chunk_interval_s``."""
        if self._file is not None:
            self._file.flush_due()

    def split(self) -> None:
        """Close the current file and go on in a new one (``ros2 bag``'s split)."""
        self._close_file()
        write_metadata(self.path, self.metadata())
        self._open_file()

    def _close_file(self) -> None:
        file, self._file = self._file, None
        file.close_chunk()
        start = file.start_time_ns
        info = FileInfo(path=file.path.name, starting_time_ns=start or 0,
                        duration_ns=(file.end_time_ns - start) if start is not None else 0,
                        message_count=file.message_count)
        file.close(dump_metadata(self.metadata(extra=info), root_key=False))
        path = file.path
        if self.options.compression_mode == "file":
            path = compress_file(path)
        self._files.append(replace(info, path=path.name))
        self._closed_bytes += path.stat().st_size

    def metadata(self, extra: FileInfo | None = None) -> BagMetadata:
        """The bag's metadata as it stands: closed files (and ``extra``), every topic with its count."""
        files = self._files + ([extra] if extra is not None else [])
        written = [f for f in files if f.message_count]
        start = min((f.starting_time_ns for f in written), default=0)
        end = max((f.starting_time_ns + f.duration_ns for f in written), default=0)
        counts_of_files = sum(f.message_count for f in files)
        mode = self.options.compression_mode
        return BagMetadata(
            version=LATEST_VERSION, storage_identifier="mcap", relative_file_paths=tuple(f.path for f in files),
            starting_time_ns=start, duration_ns=end - start, message_count=counts_of_files,
            topics=tuple(replace(t.info, message_count=t.count) for t in self._topics),
            files=tuple(files), compression_format=self.options.compression_format if mode != "none" else "",
            compression_mode=mode.upper() if mode != "none" else "", custom_data=dict(self.options.custom_data),
            ros_distro=self.options.ros_distro)

    def close(self) -> BagMetadata:
        """Close the last file and write ``metadata.yaml``; the metadata written."""
        if self._closed:
            return self.metadata()
        self._close_file()
        self._closed = True
        meta = self.metadata()
        write_metadata(self.path, meta)
        return meta

    def abort(self) -> None:
        """Stop writing, leaving the open file without summary (what is written stays for ``bag recover``)."""
        if self._file is not None:
            self._file.abort()
            self._file = None
        self._closed = True
