"""A bag's storage files: one MCAP file written, read, or salvaged after a crash; sqlite3 files read.

rosbag2's MCAP storage plugin writes the ``ros2`` profile: one schema per message type (encoding ``ros2msg``,
the ``.msg`` text with its dependencies), one channel per topic (message encoding ``cdr``, channel metadata
``offered_qos_profiles`` as YAML text and ``topic_type_hash``), messages in chunks with message indexes (which
rosbag2 needs to play in time order), and a summary.  :class:`McapFileWriter` writes that layout, with the
records of the ``mcap`` package, and closes a chunk when it reaches its size *or its age*: a closed chunk is
handed to the operating system at once, so a recorder killed with SIGKILL loses at most the open chunk (about
``chunk_interval_s`` of data).  The file writes are made by a thread of the writer's own, so a write that the
operating system holds up (dirty pages written back) does not hold up the thread that takes the messages.
Schemas and channels go to the file ahead of the chunks that use them.  :func:`iter_mcap_messages` reads a complete file in log-time order through its index;
:func:`salvage_mcap` reads a file whose writer died (no summary, a torn last chunk) from the front, and keeps
what is whole.  :func:`iter_sqlite3_messages` reads the ``.db3`` files of rosbag2's older default plugin.
"""

from __future__ import annotations

import os
import sqlite3
import struct
import threading
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from queue import Queue
from typing import Callable, Iterable, Iterator, Sequence

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import (Channel, ChunkIndex, DataEnd, Footer, Header, Message, MessageIndex, Metadata,
                          MetadataIndex, Schema, Statistics, SummaryOffset)
from mcap.stream_reader import StreamReader

from rover_msgs_py.errors import BagError

__all__ = ["MCAP_PROFILE", "SCHEMA_ENCODING", "CHUNK_COMPRESSIONS", "McapFileWriter", "StoredChannel",
           "FileContent", "Salvage", "read_mcap_content", "iter_mcap_messages", "salvage_mcap", "read_sqlite3_content",
           "iter_sqlite3_messages", "STORAGE_SUFFIXES"]

#: MCAP profile of rosbag2 files.
MCAP_PROFILE = "ros2"
#: Schema encoding of ``.msg`` definitions.
SCHEMA_ENCODING = "ros2msg"
#: Chunk compressions the writer offers ("" is none).
CHUNK_COMPRESSIONS = ("", "zstd", "lz4")
#: File suffix of each storage identifier.
STORAGE_SUFFIXES = {"mcap": ".mcap", "sqlite3": ".db3"}
_MAGIC = b"\x89MCAP0\r\n"
_LIBRARY = "rover_msgs_py.bag_storage"
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")   # opcode, record length, channel, sequence, log time, publish time
_MESSAGE_FIXED = 2 + 4 + 8 + 8
_OPCODE_CHUNK, _OPCODE_SCHEMA, _OPCODE_CHANNEL = 0x06, 0x03, 0x04


def _record(record) -> bytes:
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


class McapFileWriter:
    """Write one rosbag2 MCAP file.

    Not thread-safe: one thread calls every method (the recorder's executor thread); the bytes go to the file
    through a queue to a writing thread of its own, in order.

    Parameters
    ----------
    path : path
        File to create; it must not exist.
    compression : str
        Chunk compression, one of :data:`CHUNK_COMPRESSIONS`.
    compression_level : int
        zstd level (1 fastest, 19 smallest).
    chunk_size : int
        A chunk closes once its records reach this many bytes.
    chunk_interval_s : float
        ... or once its first message is this old (``clock`` seconds).
    clock : callable
        Monotonic time, s (injectable for tests).

    Raises
    ------
    BagError
        The file exists, or a parameter is out of range.
    """

    def __init__(self, path: str | os.PathLike[str], *, compression: str = "", compression_level: int = 1,
                 chunk_size: int = 1 << 20, chunk_interval_s: float = 0.5,
                 clock: Callable[[], float] = time.monotonic):
        if compression not in CHUNK_COMPRESSIONS:
            raise BagError(f"chunk compression must be one of {CHUNK_COMPRESSIONS}; got {compression!r}")
        if not (isinstance(chunk_size, int) and chunk_size > 0):
            raise BagError(f"chunk_size must be a positive integer of bytes; got {chunk_size!r}")
        if not chunk_interval_s > 0:
            raise BagError(f"chunk_interval_s must be > 0; got {chunk_interval_s!r}")
        self.path = Path(path)
        try:
            self._file = open(self.path, "xb")
        except FileExistsError:
            raise BagError(f"{self.path} exists already; not overwriting it") from None
        self._compression = compression
        if compression == "zstd":
            self._compress = zstandard.ZstdCompressor(level=compression_level).compress
        elif compression == "lz4":
            import lz4.frame
            self._compress = lz4.frame.compress
        else:
            self._compress = bytes
        self._chunk_size = chunk_size
        self._chunk_interval_s = float(chunk_interval_s)
        self._clock = clock
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._counts: dict[int, int] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self._reset_chunk()
        self._offset = 0                       # bytes handed to the writing thread so far: the file's length to be
        self._io_error: OSError | None = None
        self._pending: Queue = Queue()
        self._io = threading.Thread(target=self._write_loop, name=f"mcap {self.path.name}", daemon=True)
        self._io.start()
        self._closed = False
        self._emit(_MAGIC + _record(Header(profile=MCAP_PROFILE, library=_LIBRARY)))

    # ------------------------------------------------------------------------------------------------ file io
    def _write_loop(self) -> None:
        while True:
            data = self._pending.get()
            try:
                if data is None:
                    return
                if self._io_error is None:
                    try:
                        self._file.write(data)
                        self._file.flush()
                    except OSError as error:
                        self._io_error = error
            finally:
                self._pending.task_done()

    def _emit(self, data: bytes) -> None:
        if self._io_error is not None:
            raise BagError(f"cannot write {self.path}: {self._io_error.strerror or self._io_error}")
        self._pending.put(data)
        self._offset += len(data)

    def sync(self) -> None:
        """Wait until every byte handed over so far is in the file (written to the operating system)."""
        self._pending.join()

    def _finish_io(self) -> None:
        self._pending.put(None)
        self._io.join()
        self._file.close()

    # ------------------------------------------------------------------------------------------------ state
    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(self._counts.values())

    @property
    def size_bytes(self) -> int:
        """Bytes of the file so far plus the open chunk's (uncompressed) records."""
        return self._offset + len(self._chunk)

    @property
    def start_time_ns(self) -> int | None:
        """Log time of the earliest message (the open chunk's included), or None."""
        if self._chunk and (self._start_ns is None or self._chunk_start_ns < self._start_ns):
            return self._chunk_start_ns
        return self._start_ns

    @property
    def end_time_ns(self) -> int:
        """Log time of the latest message (0 before any)."""
        return max(self._end_ns, self._chunk_end_ns) if self._chunk else self._end_ns

    def _reset_chunk(self) -> None:
        self._chunk = bytearray()
        self._chunk_index: dict[int, list[tuple[int, int]]] = {}
        self._chunk_start_ns = 0
        self._chunk_end_ns = 0
        self._chunk_opened_s = 0.0

    # ------------------------------------------------------------------------------------------------ writing
    def add_schema(self, name: str, text: str, encoding: str = SCHEMA_ENCODING) -> int:
        """Add the schema of message type ``name``; its id (an existing one for a name already added)."""
        for schema in self._schemas:
            if schema.name == name:
                return schema.id
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=text.encode("utf-8"))
        self._schemas.append(schema)
        self._emit(_record(schema))
        return schema.id

    def add_channel(self, topic: str, schema_id: int, *, qos_text: str = "", type_hash: str = "",
                    message_encoding: str = "cdr") -> int:
        """Add the channel of ``topic`` with its QoS (YAML text) and type hash; its id."""
        for channel in self._channels:
            if channel.topic == topic:
                raise BagError(f"topic {topic} is already in {self.path}")
        if not any(s.id == schema_id for s in self._schemas):
            raise BagError(f"schema {schema_id} was not added to {self.path}")
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding,
                          metadata={"offered_qos_profiles": qos_text, "topic_type_hash": type_hash},
                          schema_id=schema_id)
        self._channels.append(channel)
        self._counts[channel.id] = 0
        self._emit(_record(channel))
        return channel.id

    def write(self, channel_id: int, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        """Add one message (raw CDR bytes) of ``channel_id`` at ``log_time_ns``."""
        if not self._chunk:
            self._chunk_start_ns = self._chunk_end_ns = log_time_ns
            self._chunk_opened_s = self._clock()
        offset = len(self._chunk)
        self._chunk += _MESSAGE_HEAD.pack(0x05, _MESSAGE_FIXED + len(data), channel_id, 0, log_time_ns,
                                          log_time_ns if publish_time_ns is None else publish_time_ns)
        self._chunk += data
        index = self._chunk_index.get(channel_id)
        if index is None:
            index = self._chunk_index[channel_id] = []
        index.append((log_time_ns, offset))
        self._counts[channel_id] += 1
        if log_time_ns < self._chunk_start_ns:
            self._chunk_start_ns = log_time_ns
        if log_time_ns > self._chunk_end_ns:
            self._chunk_end_ns = log_time_ns
        if len(self._chunk) >= self._chunk_size or self._clock() - self._chunk_opened_s >= self._chunk_interval_s:
            self.close_chunk()

    def flush_due(self) -> None:
        """Close the open chunk if it is older than ``chunk_interval_s`` (call it from a timer when idle)."""
        if self._chunk and self._clock() - self._chunk_opened_s >= self._chunk_interval_s:
            self.close_chunk()

    def close_chunk(self) -> None:
        """Write the open chunk and its message indexes, and hand them to the operating system."""
        if not self._chunk:
            return
        raw = bytes(self._chunk)
        data = self._compress(raw)
        start = self._offset
        head = struct.pack("<QQQI", self._chunk_start_ns, self._chunk_end_ns, len(raw), zlib.crc32(raw))
        compression = self._compression.encode()
        body = head + struct.pack("<I", len(compression)) + compression + struct.pack("<Q", len(data))
        blob = bytearray(struct.pack("<BQ", _OPCODE_CHUNK, len(body) + len(data)) + body)
        blob += data
        chunk_length = len(blob)
        offsets = {}
        for channel_id, records in self._chunk_index.items():
            offsets[channel_id] = start + len(blob)
            blob += _record(MessageIndex(channel_id=channel_id, records=records))
        self._emit(bytes(blob))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start_ns, message_end_time=self._chunk_end_ns, chunk_start_offset=start,
            chunk_length=chunk_length, message_index_offsets=offsets, message_index_length=len(blob) - chunk_length,
            compression=self._compression, compressed_size=len(data), uncompressed_size=len(raw)))
        if self._start_ns is None or self._chunk_start_ns < self._start_ns:
            self._start_ns = self._chunk_start_ns
        self._end_ns = max(self._end_ns, self._chunk_end_ns)
        self._reset_chunk()

    def close(self, rosbag2_metadata: str | None = None) -> None:
        """Write the last chunk, the ``rosbag2`` metadata record (if given), the summary and the footer."""
        if self._closed:
            return
        self.close_chunk()
        metadata_indexes = []
        if rosbag2_metadata is not None:
            record = _record(Metadata(name="rosbag2", metadata={"serialized_metadata": rosbag2_metadata}))
            metadata_indexes.append(MetadataIndex(offset=self._offset, length=len(record), name="rosbag2"))
            self._emit(record)
        self._emit(_record(DataEnd(data_section_crc=0)))
        summary_start = self._offset
        groups = [(_OPCODE_SCHEMA, self._schemas), (_OPCODE_CHANNEL, self._channels),
                  (0x0B, [Statistics(
                      message_count=self.message_count, schema_count=len(self._schemas),
                      channel_count=len(self._channels), attachment_count=0, metadata_count=len(metadata_indexes),
                      chunk_count=len(self._chunk_indexes), message_start_time=self._start_ns or 0,
                      message_end_time=self._end_ns, channel_message_counts=dict(self._counts))]),
                  (0x08, self._chunk_indexes), (0x0D, metadata_indexes)]
        summary = bytearray()
        summary_offsets = []
        for opcode, records in groups:
            if not records:
                continue
            group_start = summary_start + len(summary)
            for record in records:
                summary += _record(record)
            summary_offsets.append(SummaryOffset(group_opcode=opcode, group_start=group_start,
                                                 group_length=summary_start + len(summary) - group_start))
        offsets_start = summary_start + len(summary)
        for offset in summary_offsets:
            summary += _record(offset)
        self._emit(bytes(summary) + _record(Footer(summary_start=summary_start, summary_offset_start=offsets_start,
                                                   summary_crc=0)) + _MAGIC)
        self._closed = True
        self._finish_io()
        if self._io_error is not None:
            raise BagError(f"cannot write {self.path}: {self._io_error.strerror or self._io_error}")

    def abort(self) -> None:
        """Close the file as it stands (no summary); what is written stays for :func:`salvage_mcap`."""
        if not self._closed:
            self._closed = True
            self._finish_io()


# ---------------------------------------------------------------------------------------------------- reading
@dataclass(frozen=True)
class StoredChannel:
    """A topic as a storage file holds it.

    Attributes
    ----------
    topic, type : str
        Topic name and message type (the schema name).
    message_encoding : str
    schema_encoding : str
        ``ros2msg`` (``""`` where the storage keeps no definition, sqlite3).
    schema_text : str
        The message definition.
    qos_text : str
        ``offered_qos_profiles`` as YAML text.
    type_hash : str
    """

    topic: str
    type: str
    message_encoding: str
    schema_encoding: str = ""
    schema_text: str = ""
    qos_text: str = ""
    type_hash: str = ""


@dataclass(frozen=True)
class FileContent:
    """What one storage file says it holds (MCAP: from its summary).

    Attributes
    ----------
    channels : tuple of StoredChannel
    counts : dict
        Messages per topic.
    start_time_ns, end_time_ns : int
        Log times of the first and last message (0, 0 when empty).
    compressions : tuple of str
        Chunk compressions used.
    rosbag2_metadata : str
        The ``rosbag2`` metadata record's ``serialized_metadata`` ("" if none).
    """

    channels: tuple[StoredChannel, ...]
    counts: dict[str, int]
    start_time_ns: int
    end_time_ns: int
    compressions: tuple[str, ...] = ()
    rosbag2_metadata: str = ""

    @property
    def message_count(self) -> int:
        """Messages in the file."""
        return sum(self.counts.values())


def _stored_channel(channel: Channel, schema: Schema | None) -> StoredChannel:
    return StoredChannel(topic=channel.topic, type=schema.name if schema else "",
                         message_encoding=channel.message_encoding,
                         schema_encoding=schema.encoding if schema else "",
                         schema_text=schema.data.decode("utf-8", "replace") if schema else "",
                         qos_text=channel.metadata.get("offered_qos_profiles", ""),
                         type_hash=channel.metadata.get("topic_type_hash", ""))


def _open(path: Path):
    try:
        return open(path, "rb")
    except FileNotFoundError:
        raise BagError(f"storage file {path} does not exist") from None
    except OSError as error:
        raise BagError(f"cannot open {path}: {error.strerror}") from None


def _summary(path: Path, stream) -> tuple[SeekingReader, object]:
    if stream.read(len(_MAGIC)) != _MAGIC:
        raise BagError(f"{path} is not an MCAP file (no MCAP magic at its start)")
    stream.seek(-len(_MAGIC), os.SEEK_END)
    if stream.read(len(_MAGIC)) != _MAGIC:
        raise BagError(f"{path} has no MCAP summary (it is truncated, or its writer did not close it); "
                       "`bag recover` rebuilds it")
    stream.seek(0)
    try:
        reader = SeekingReader(stream)
        summary = reader.get_summary()
    except (McapError, struct.error, EOFError, ValueError, OSError) as error:
        raise BagError(f"{path} is not a readable MCAP file ({type(error).__name__}: {error}); if its writer "
                       "was killed, `bag recover` rebuilds it") from None
    if summary is None or summary.statistics is None:
        raise BagError(f"{path} has no MCAP summary (its writer did not close it); `bag recover` rebuilds it")
    return reader, summary


def read_mcap_content(path: str | os.PathLike[str]) -> FileContent:
    """The channels, counts, times and metadata record of a complete MCAP file.

    Raises
    ------
    BagError
        Missing, not MCAP, or truncated (no summary).
    """
    path = Path(path)
    with _open(path) as stream:
        reader, summary = _summary(path, stream)
        channels = tuple(_stored_channel(c, summary.schemas.get(c.schema_id)) for c in summary.channels.values())
        ids = {c.id: c.topic for c in summary.channels.values()}
        stats = summary.statistics
        counts = {topic: int(stats.channel_message_counts.get(cid, 0)) for cid, topic in ids.items()}
        serialized = ""
        if summary.metadata_indexes:
            try:
                for record in reader.iter_metadata():
                    if record.name == "rosbag2":
                        serialized = record.metadata.get("serialized_metadata", "")
            except (McapError, struct.error, EOFError, ValueError) as error:
                raise BagError(f"{path}: its metadata records are corrupt ({error})") from None
        start, end = (stats.message_start_time, stats.message_end_time) if stats.message_count else (0, 0)
        return FileContent(channels=channels, counts=counts, start_time_ns=start, end_time_ns=end,
                           compressions=tuple(sorted({c.compression for c in summary.chunk_indexes})),
                           rosbag2_metadata=serialized)


def iter_mcap_messages(path: str | os.PathLike[str], topics: Iterable[str] | None = None, *,
                       start_ns: int | None = None, end_ns: int | None = None
                       ) -> Iterator[tuple[str, int, bytes]]:
    """``(topic, log_time_ns, data)`` of a complete MCAP file in log-time order, in ``[start_ns, end_ns)``.

    Raises
    ------
    BagError
        The file is missing, truncated or corrupt (also when found part-way).
    """
    path = Path(path)
    wanted = None if topics is None else set(topics)
    with _open(path) as stream:
        reader, _ = _summary(path, stream)
        try:
            for _, channel, message in reader.iter_messages(topics=wanted, log_time_order=True,
                                                            starting_at=start_ns, ending_before=end_ns):
                yield channel.topic, message.log_time, message.data
        except (McapError, struct.error, EOFError, ValueError, zstandard.ZstdError) as error:
            raise BagError(f"{path} is corrupt ({type(error).__name__}: {error})") from None


@dataclass
class Salvage:
    """What :func:`salvage_mcap` could read of a file.

    Attributes
    ----------
    channels : list of StoredChannel
        In channel id order.
    messages : list of (topic, log_time_ns, data)
        In file order.
    complete : bool
        The file ended with a summary and footer (nothing was lost).
    error : str
        Why reading stopped early ("" if it did not).
    """

    channels: list[StoredChannel] = field(default_factory=list)
    messages: list[tuple[str, int, bytes]] = field(default_factory=list)
    complete: bool = False
    error: str = ""


def salvage_mcap(path: str | os.PathLike[str]) -> Salvage:
    """Read an MCAP file from the front, keeping every message of every whole chunk, up to the first damage.

    Raises
    ------
    BagError
        The file is missing or does not start with the MCAP magic and header.
    """
    path = Path(path)
    result = Salvage()
    with _open(path) as stream:
        if stream.read(len(_MAGIC)) != _MAGIC:
            raise BagError(f"{path} is not an MCAP file (no MCAP magic at its start)")
        stream.seek(0)
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        pending: list[Message] = []
        try:
            for record in StreamReader(stream, validate_crcs=True).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    pending.append(record)
                elif isinstance(record, Footer):
                    result.complete = True
        except Exception as error:  # noqa: BLE001 - a torn file fails in many ways; what was read is kept
            result.error = f"{type(error).__name__}: {error}" if str(error) else type(error).__name__
    result.channels = [_stored_channel(c, schemas.get(c.schema_id)) for _, c in sorted(channels.items())]
    topics = {cid: c.topic for cid, c in channels.items()}
    result.messages = [(topics[m.channel_id], m.log_time, m.data) for m in pending if m.channel_id in topics]
    return result


# ---------------------------------------------------------------------------------------------------- sqlite3
def _sqlite(path: Path):
    if not path.is_file():
        raise BagError(f"storage file {path} does not exist")
    try:
        connection = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        columns = {row[1] for row in connection.execute("PRAGMA table_info(topics)")}
    except sqlite3.DatabaseError as error:
        raise BagError(f"{path} is not a readable sqlite3 bag file ({error})") from None
    if not {"id", "name", "type", "serialization_format"} <= columns:
        connection.close()
        raise BagError(f"{path} has no rosbag2 topics table")
    return connection, columns


def read_sqlite3_content(path: str | os.PathLike[str]) -> FileContent:
    """The topics, counts and times of a rosbag2 sqlite3 (``.db3``) file.

    Raises
    ------
    BagError
        Missing, not sqlite3, or without rosbag2's tables.
    """
    path = Path(path)
    connection, columns = _sqlite(path)
    try:
        qos = "offered_qos_profiles" if "offered_qos_profiles" in columns else "''"
        rows = connection.execute(f"SELECT id, name, type, serialization_format, {qos} FROM topics").fetchall()
        counts = dict(connection.execute("SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id").fetchall())
        start, end = connection.execute("SELECT MIN(timestamp), MAX(timestamp) FROM messages").fetchone()
    except sqlite3.DatabaseError as error:
        raise BagError(f"{path} is corrupt ({error})") from None
    finally:
        connection.close()
    channels = tuple(StoredChannel(topic=name, type=type_, message_encoding=fmt, qos_text=text or "")
                     for _, name, type_, fmt, text in rows)
    return FileContent(channels=channels, counts={name: int(counts.get(i, 0)) for i, name, *_ in rows},
                       start_time_ns=int(start or 0), end_time_ns=int(end or 0))


def iter_sqlite3_messages(path: str | os.PathLike[str], topics: Iterable[str] | None = None, *,
                          start_ns: int | None = None, end_ns: int | None = None
                          ) -> Iterator[tuple[str, int, bytes]]:
    """``(topic, log_time_ns, data)`` of a rosbag2 sqlite3 file in timestamp order, in ``[start_ns, end_ns)``."""
    path = Path(path)
    connection, _ = _sqlite(path)
    wanted: Sequence[str] | None = None if topics is None else list(topics)
    query = ("SELECT topics.name, messages.timestamp, messages.data FROM messages "
             "JOIN topics ON messages.topic_id = topics.id WHERE messages.timestamp >= ? AND messages.timestamp < ?")
    args: list = [start_ns if start_ns is not None else -(2**63), end_ns if end_ns is not None else 2**63 - 1]
    if wanted is not None:
        query += f" AND topics.name IN ({', '.join('?' * len(wanted))})"
        args += wanted
    try:
        for name, timestamp, data in connection.execute(query + " ORDER BY messages.timestamp, messages.id", args):
            yield name, int(timestamp), bytes(data)
    except sqlite3.DatabaseError as error:
        raise BagError(f"{path} is corrupt ({error})") from None
    finally:
        connection.close()
