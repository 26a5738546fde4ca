"""``bag info``: what ``ros2 bag info`` prints about a bag, plus each topic's recorded QoS and the compression.

The layout is ``ros2 bag info``'s (labels padded to 19 columns; times in the local zone with nanoseconds and
the epoch seconds in parentheses; sizes in KiB/MiB), so that users read it as they read rosbag2's.  Two lines
rosbag2 does not print are added: the compression (MCAP chunk compression or rosbag2's file/message mode) and,
under ``QoS:``, the profiles each topic's publishers offered as recorded (what ``bag play`` offers).
"""

from __future__ import annotations

import time

from rover_msgs_py.bag_qos import describe_qos
from rover_msgs_py.bag_reader import Bag

__all__ = ["format_size", "format_time_ns", "info_text"]

_INDENT = 19


def format_size(n_bytes: int) -> str:
    """``ros2 bag info``'s size: ``512 B``, ``25.7 KiB``, ``3.1 MiB``."""
    size = float(n_bytes)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if size < 1024 or unit == "GiB":
            return f"{size:.0f} {unit}" if unit == "B" else f"{size:.1f} {unit}"
        size /= 1024
    raise AssertionError("unreachable")


def _seconds(ns: int) -> str:
    return f"{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"


def format_time_ns(ns: int) -> str:
    """``Mar 13 2024 14:44:43.337000000 (1710337483.337000000)``: local time and epoch seconds."""
    local = time.localtime(ns // 1_000_000_000)
    day = time.strftime("%d", local).lstrip("0").rjust(2)
    date = time.strftime("%b ", local) + day + time.strftime(" %Y %H:%M:%S", local)
    return f"{date}.{ns % 1_000_000_000:09d} ({_seconds(ns)})"


def _compression(bag: Bag) -> str:
    mode = bag.metadata.compression_mode
    if mode:
        return f"{mode.lower()} ({bag.metadata.compression_format})"
    chunks = [c for c in bag.chunk_compressions() if c]
    return f"{', '.join(chunks)} (MCAP chunks)" if chunks else "none"


def _block(label: str, lines: list[str]) -> list[str]:
    if not lines:
        return [label.ljust(_INDENT)]
    return [label.ljust(_INDENT) + lines[0]] + [" " * _INDENT + line for line in lines[1:]]


def info_text(bag: Bag) -> str:
    """The ``info`` text of an open bag (no trailing newline)."""
    meta = bag.metadata
    topics = sorted(meta.topics, key=lambda t: t.name)
    lines = _block("Files:", list(bag.file_names))
    lines += [
        "Bag size:".ljust(_INDENT) + format_size(bag.size_bytes),
        "Storage id:".ljust(_INDENT) + meta.storage_identifier,
        "ROS Distro:".ljust(_INDENT) + (meta.ros_distro or "unknown"),
        "Duration:".ljust(_INDENT) + _seconds(meta.duration_ns) + "s",
        "Start:".ljust(_INDENT) + format_time_ns(meta.starting_time_ns),
        "End:".ljust(_INDENT) + format_time_ns(meta.end_time_ns),
        "Messages:".ljust(_INDENT) + str(meta.message_count),
        "Compression:".ljust(_INDENT) + _compression(bag),
    ]
    lines += _block("Topic information:", [f"Topic: {t.name} | Type: {t.type} | Count: {t.message_count} | "
                                           f"Serialization Format: {t.serialization_format}" for t in topics])
    lines += _block("QoS:", [f"{t.name}: {describe_qos(t.offered_qos_profiles)}" for t in topics])
    return "\n".join(lines)
