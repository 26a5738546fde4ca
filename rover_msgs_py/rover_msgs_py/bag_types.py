"""Message types in bags: the definitions a bag stores, their hashes, and CDR decoding without rclpy.

A rosbag2 MCAP file carries, for each message type, its full definition as rosbag2's recorder builds it: the
type's ``.msg`` file as installed (``<prefix>/share/<package>/msg/<Type>.msg``), followed by the ``.msg`` text
of every type it uses, each after a line of 80 ``=`` and ``MSG: <package>/<Type>``.  A reader that has not the
packages (Foxglove) decodes the messages with that text alone.  :func:`message_definition` builds it from the
installed files (the ament prefixes and this interpreter's prefix), falling back to rosbags' Jazzy type store
where a file is missing.  :class:`MessageDecoder` turns raw CDR into rosbags' message objects (numpy arrays for
numeric arrays), registering a bag's own definitions for types rosbags does not know; nothing here imports
rclpy.
"""

from __future__ import annotations

import os
import re
import sys
from functools import lru_cache
from pathlib import Path
from typing import Any, Sequence

from rover_msgs_py.errors import BagError

__all__ = ["DEFINITION_SEPARATOR", "message_definition", "type_hash", "share_directories", "MessageDecoder"]

#: The line that opens each dependency in a ``ros2msg`` definition.
DEFINITION_SEPARATOR = "=" * 80
_PRIMITIVES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
                         "int32", "uint32", "int64", "uint64", "string", "wstring"})
_TYPE_NAME = re.compile(r"^([A-Za-z0-9_]+)/(?:msg/)?([A-Za-z0-9_]+)$")


def share_directories() -> tuple[Path, ...]:
    """Where installed packages keep their ``share/<package>`` folders: the ament prefixes, then ``sys.prefix``."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    return tuple(dict.fromkeys(Path(p) / "share" for p in prefixes))


@lru_cache(maxsize=None)
def _jazzy_store():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _split(type_name: str) -> tuple[str, str]:
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise BagError(f"message type {type_name!r} is not of the form package/msg/Type")
    return match.group(1), match.group(2)


def _msg_file(package: str, name: str, shares: Sequence[Path]) -> str | None:
    for share in shares:
        path = share / package / "msg" / f"{name}.msg"
        if path.is_file():
            return path.read_text(encoding="utf-8")
    return None


def _dependencies(text: str, package: str) -> list[str]:
    """Types ``pkg/Type`` a ``.msg`` text uses, in sorted order (constants and primitives left out)."""
    found = set()
    for line in text.splitlines():
        tokens = line.split("#", 1)[0].split()
        if len(tokens) < 2:
            continue
        field_type = re.split(r"[\[<]", tokens[0], maxsplit=1)[0]
        if field_type in _PRIMITIVES or not field_type:
            continue
        found.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(found)


def message_definition(type_name: str, shares: Sequence[Path] | None = None) -> str:
    """The ``ros2msg`` definition of ``type_name`` (``pkg/msg/Type``): its ``.msg`` text and its dependencies'.

    Parameters
    ----------
    type_name : str
    shares : sequence of Path, optional
        ``share`` folders to look in (default :func:`share_directories`).

    Raises
    ------
    BagError
        Neither an installed ``.msg`` file nor rosbags' Jazzy store defines the type or one it uses.
    """
    shares = share_directories() if shares is None else tuple(shares)
    root_package, root_name = _split(type_name)
    text = _msg_file(root_package, root_name, shares)
    if text is None:
        full = f"{root_package}/msg/{root_name}"
        if full not in _jazzy_store().fielddefs:
            raise BagError(f"unknown message type {type_name}: no {root_package}/msg/{root_name}.msg in "
                           f"{', '.join(str(s) for s in shares)} and rosbags' Jazzy types do not define it")
        return _jazzy_store().generate_msgdef(full, ros_version=2)[0]
    seen: set[str] = set()

    def append(text: str, package: str) -> str:
        result = text
        for dependency in _dependencies(text, package):
            if dependency in seen:
                continue
            seen.add(dependency)
            dep_package, dep_name = _split(dependency)
            dep_text = _msg_file(dep_package, dep_name, shares)
            if dep_text is None:
                raise BagError(f"message type {type_name} uses {dependency}, whose .msg file is not installed")
            if not result.endswith("\n"):
                result += "\n"
            result += f"{DEFINITION_SEPARATOR}\nMSG: {dep_package}/{dep_name}\n" + append(dep_text, dep_package)
        return result

    return append(text, root_package)


def type_hash(type_name: str) -> str:
    """``RIHS01_...`` hash of ``type_name`` where rosbags' Jazzy store knows the type, else ``""``."""
    store = _jazzy_store()
    return store.hash_rihs01(type_name) if type_name in store.fielddefs else ""


class MessageDecoder:
    """Decode raw CDR messages of bag topics into rosbags message objects.

    Types come from rosbags' Jazzy store; a type it lacks is registered from the definition the bag stores
    (``schema_text``) the first time it is decoded.
    """

    def __init__(self):
        from rosbags.typesys import Stores, get_typestore

        self._store = get_typestore(Stores.ROS2_JAZZY)

    def decode(self, type_name: str, data: bytes, schema_text: str = "") -> Any:
        """The message of ``type_name`` in ``data`` (CDR with its encapsulation header).

        Raises
        ------
        BagError
            The type is unknown and ``schema_text`` does not define it, or the bytes are not a message of it.
        """
        if type_name not in self._store.fielddefs:
            self._register(type_name, schema_text)
        try:
            return self._store.deserialize_cdr(data, type_name)
        except Exception as error:  # noqa: BLE001 - rosbags raises several kinds for bytes that do not fit
            raise BagError(f"a {type_name} message cannot be decoded: {type(error).__name__}: {error}") from None

    def _register(self, type_name: str, schema_text: str) -> None:
        from rosbags.typesys import get_types_from_msg

        if not schema_text:
            raise BagError(f"unknown message type {type_name}: the bag stores no definition of it")
        try:
            self._store.register(get_types_from_msg(schema_text, type_name))
        except Exception as error:  # noqa: BLE001 - a malformed definition fails in the parser in many ways
            raise BagError(f"the bag's definition of {type_name} cannot be parsed: {error}") from None
