"""Exceptions raised by the message layer.

A message that cannot be turned into the rover's data types (wrong fields,
missing joints, non-finite numbers, a grid that is not uniform), or values that
cannot be put into a message, raise :class:`MessageError`.  It is a
:class:`ValueError`, so a node can catch it, log the sentence and drop the
message.
"""

from __future__ import annotations

__all__ = ["MessageError"]


class MessageError(ValueError):
    """A ROS message, or a value bound for one, is malformed; the text says what was wrong and what is allowed."""
