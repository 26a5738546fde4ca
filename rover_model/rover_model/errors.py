"""Exceptions raised by the rover model.

Every error the core raises derives from :class:`RoverModelError`, itself a
:class:`ValueError`, so callers can catch the family or one case.  Messages say
what was wrong and what is allowed.
"""

from __future__ import annotations


class RoverModelError(ValueError):
    """Base class of every error raised by :mod:`rover_model`."""


class GeometryError(RoverModelError):
    """A rover geometry or mass distribution is invalid (negative length, a rover that cannot stand)."""


class TerrainError(RoverModelError):
    """A terrain is invalid: non-finite heights, non-positive spacing, a grid too small, a bad file."""


class OffMapError(TerrainError):
    """A point asked of a terrain lies outside its map; the model never extrapolates."""


class PostureError(RoverModelError):
    """No posture of the rover satisfies the contact constraints at the asked pose."""


class StaticsError(RoverModelError):
    """The force analysis cannot be carried out (bad input, singular configuration)."""
