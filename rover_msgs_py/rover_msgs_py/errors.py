"""Exceptions raised by the message layer.

A message that cannot be turned into the rover's data types (wrong fields,
missing joints, non-finite numbers, a grid that is not uniform), or values that
cannot be put into a message, raise :class:`MessageError`.  It is a
:class:`ValueError`, so a node can catch it, log the sentence and drop the
message.  Bags that cannot be written, read or recovered raise :class:`BagError`.
"""

from __future__ import annotations

__all__ = ["BagError", "MessageError"]


class MessageError(ValueError):
    """A ROS message, or a value bound for one, is malformed; the text says what was wrong and what is allowed."""


class BagError(ValueError):
    """A bag cannot be written, read, played or recovered; the text says what was wrong and what is allowed.

    Raised for a missing or existing path, a metadata file that cannot be parsed or disagrees with the storage
    files, a truncated or corrupt file, an unknown message type or storage plugin.  The bag tools print it as one
    line and exit non-zero.
    """
