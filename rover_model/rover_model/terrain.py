"""Terrain as a matrix of point altitudes joined by triangular facets.

The ground model of the rover follows section 2.4.2 of Hacot's thesis
("Analysis and Traction Control of a Rocker-Bogie Planetary Rover", MIT 1998):
the ground is a matrix ``M`` of altitudes sampled on a square grid of spacing
``h`` and the samples are joined by planes.  :class:`Terrain` holds that matrix
and answers heights, gradients and normals anywhere on the map.

Frames and indexing
-------------------
Map frame after REP 103: ``x`` forward / east, ``y`` left / north, ``z`` up, all
in metres.  Row ``r`` of ``heights_m`` runs along ``y`` and column ``c`` along
``x``; grid point ``(r, c)`` sits at ``x = x0 + c h``, ``y = y0 + r h`` where
``(x0, y0) = origin_m``.  Row 0 is therefore the *southern* (lowest ``y``) edge
of the map, unlike the image convention.

Height rule (equations 2-1 to 2-4)
----------------------------------
For a point ``(x, y)`` the cell is found by equations 2-1 and 2-2,
``r = floor((y - y0) / h)``, ``c = floor((x - x0) / h)``; a point on the last grid
line (``x = x_max_m`` or ``y = y_max_m``) belongs to the last cell (the index is
clamped to ``n - 2``).  With ``dx = x - x0 - c h`` and ``dy = y - y0 - r h`` the
cell is split by its anti-diagonal:

* ``dx + dy <= h``: lower-left triangle with vertices ``(r, c)``, ``(r, c+1)``,
  ``(r+1, c)``::

      z = M[r, c] + dx/h (M[r, c+1] - M[r, c]) + dy/h (M[r+1, c] - M[r, c])

* otherwise the upper-right triangle ``(r+1, c+1)``, ``(r+1, c)``, ``(r, c+1)``::

      z = M[r+1, c+1] - (h - dx)/h (M[r+1, c+1] - M[r+1, c])
                      - (h - dy)/h (M[r+1, c+1] - M[r, c+1])

As printed, the thesis's equations 2-3 and 2-4 multiply ``dx`` by differences
in the *first* index of ``M`` (``M(r+1, c) - M(r, c)`` and
``M(r+1, c+1) - M(r, c+1)``), although equations 2-1 and 2-2 tie that index,
the row ``r``, to ``y``; and equation 2-3 subtracts the bracket where it must
add it.  Read literally, 2-3 does not reproduce the corner altitudes: at
``dx = h, dy = 0`` it gives ``2 M(r, c) - M(r+1, c)`` instead of ``M(r, c+1)``.
This module keeps the indexing of equations 2-1 and 2-2 throughout (row <->
``y``, column <-> ``x``), pairs ``dx`` with differences along ``x`` and ``dy``
with differences along ``y``, and adds in 2-3, as above.  This surface
interpolates every vertex exactly and is continuous across every cell edge
and every diagonal; the split along the anti-diagonal (``dx + dy <= h``) is the
thesis's.  The gradient and the normal returned for a point are those of the
facet the rule picks: on an interior grid line, the cell of larger index
(the floor of 2-1 and 2-2); on a diagonal, the lower-left triangle.

Points outside the closed map rectangle, and non-finite coordinates, raise
:class:`~rover_model.errors.OffMapError`; the model never extrapolates.

Constructors
------------
:func:`flat`, :func:`slope`, :func:`step`, :func:`ditch`,
:func:`step_then_slope` (the course of thesis figures 4-12 and 5-7),
:func:`mars_platform` (the MIT/FSRL "Mars" area of section 5.2.2),
:func:`random_rough` and :func:`from_file`.  Map sizes are asked as lengths;
the grid covers at least the asked rectangle, rounded up to a whole number of
cells, so ``x_max_m`` may exceed ``x0 + length_m`` by less than one spacing.
The default spacing is 0.025 m, a quarter of the 0.10 m wheel diameter of the
laboratory rover, as the thesis takes ``h = D / 4``.

File formats
------------
:func:`from_file` and :meth:`Terrain.save` choose the format by the suffix.

``.npz``
    Arrays ``heights_m`` (n_rows, n_cols), ``spacing_m`` (scalar), ``origin_m``
    (2,) and, optionally, ``name`` (a scalar string).  Loaded without pickle.
``.npy``
    The heights only; ``spacing_m`` must be given to :func:`from_file`
    (``origin_m`` defaults to ``(0, 0)``) and the name is the file stem.
``.csv``
    First line a header comment ``# spacing_m=0.025 origin_x_m=0 origin_y_m=0``
    (optionally followed by ``name=<text>``, which takes the rest of the line),
    then one line per grid row,
    comma-separated heights in metres.  The first data line is row 0, the
    lowest ``y`` (southern edge); within a line ``x`` increases.  An empty cell or
    ``nan`` is a hole.  Without a header, ``spacing_m`` must be given.
``.yaml`` / ``.yml``
    A mapping with ``spacing_m``, ``origin_m`` (``[x, y]``), ``heights_m`` (a list
    of rows, row 0 = lowest ``y``) and optionally ``name``; ``null`` is a hole.

A file with holes (missing or NaN cells) is rejected with
:class:`~rover_model.errors.TerrainError` unless ``fill_holes=True``, which
gives every hole the height of its nearest valid cell (Euclidean distance in
grid cells).  Infinite heights are never filled: they are an error.
"""

from __future__ import annotations

import hashlib
import math
import os
from dataclasses import dataclass, replace
from functools import cached_property, partial
from pathlib import Path
from typing import Any

import numpy as np

from rover_model import validation
from rover_model.errors import OffMapError, RoverModelError, TerrainError

__all__ = [
    "DEFAULT_SPACING_M",
    "LAB_WHEEL_DIAMETER_M",
    "MarsPlatformLayout",
    "StepThenSlopeLayout",
    "Terrain",
    "ditch",
    "flat",
    "from_file",
    "mars_platform",
    "random_rough",
    "slope",
    "step",
    "step_then_slope",
]

#: Wheel diameter of the MIT/FSRL laboratory rover taken for this model, metres.
LAB_WHEEL_DIAMETER_M = 0.10
#: Default grid spacing, a quarter of the laboratory wheel diameter (thesis: h = D / 4), metres.
DEFAULT_SPACING_M = LAB_WHEEL_DIAMETER_M / 4.0
#: Default map length along x for the simple constructors, metres.
DEFAULT_LENGTH_M = 2.0
#: Default map width along y for the simple constructors, metres.
DEFAULT_WIDTH_M = 1.0

_INCH_M = 0.0254
# A coordinate counts as lying on a grid line when it is within this fraction of
# a spacing of it.
_GRID_TOL = 1e-6
# The argument checks, raising TerrainError.
_as_float = partial(validation.real, error=TerrainError)
_positive = partial(validation.positive, error=TerrainError)
_non_negative = partial(validation.non_negative, error=TerrainError)
# Points per block in the height evaluation: small enough for the temporaries
# to stay in cache, large enough to amortise the per-block overhead.
_CHUNK = 32768
# Up to this many points are evaluated in plain Python (see Terrain._evaluate_small).
_SMALL = 8


# --------------------------------------------------------------------------- #
# The terrain
# --------------------------------------------------------------------------- #
@dataclass(frozen=True, eq=False)
class Terrain:
    """Altitude matrix of thesis section 2.4.2 with its facet surface.

    Parameters
    ----------
    heights_m : array_like, shape (n_rows, n_cols)
        Altitudes ``M`` of the grid points, metres; row ``r`` <-> ``y``, column
        ``c`` <-> ``x``.  Stored as a read-only float64 copy.  At least 2 x 2 and
        every value finite.
    spacing_m : float
        Grid spacing ``h`` in metres, the same along ``x`` and ``y``; finite, > 0.
    origin_m : tuple of float, optional
        Map coordinates ``(x, y)`` of ``heights_m[0, 0]``, metres.  Default
        ``(0.0, 0.0)``.
    name : str, optional
        Descriptive name used in messages and files.  Default ``"terrain"``.

    Raises
    ------
    TerrainError
        If the heights are not a 2-D numeric array of at least 2 x 2 finite
        values, or the spacing or origin is invalid.

    Notes
    -----
    Arrays make dataclass equality meaningless, so instances compare by
    identity; use :attr:`fingerprint` to tell terrains apart.

    The queries use a table of facet planes (three coefficients per triangle,
    six floats per cell) built on first use.  For large inputs a height costs
    about 15-20 ns per point; a handful of points (up to 8) take a scalar path
    of about 10-25 us per call.
    """

    heights_m: np.ndarray
    spacing_m: float
    origin_m: tuple[float, float] = (0.0, 0.0)
    name: str = "terrain"

    def __post_init__(self) -> None:
        heights = _validated_heights(self.heights_m)
        spacing = _positive(self.spacing_m, "spacing_m", unit="m")
        origin = _validated_origin(self.origin_m)
        if not isinstance(self.name, str):
            raise TerrainError(f"name must be a str; got {type(self.name).__name__}.")
        object.__setattr__(self, "heights_m", heights)
        object.__setattr__(self, "spacing_m", spacing)
        object.__setattr__(self, "origin_m", origin)

    # ------------------------------------------------------------------ #
    # Identity, copying, representation
    # ------------------------------------------------------------------ #
    def __repr__(self) -> str:
        return (
            f"Terrain(name={self.name!r}, shape={self.shape}, spacing_m={self.spacing_m!r}, "
            f"origin_m={self.origin_m!r}, fingerprint={self.fingerprint!r})"
        )

    def __reduce__(self):
        # Rebuild through the constructor so copies and unpickled instances are
        # validated and read-only again.
        return (Terrain, (np.array(self.heights_m), self.spacing_m, self.origin_m, self.name))

    @cached_property
    def fingerprint(self) -> str:
        """Short stable hash of the heights, spacing and origin (16 hex digits).

        Equal for two terrains with bit-identical heights, spacing and origin,
        whatever their names; stable across processes and platforms.
        """
        digest = hashlib.sha256()
        digest.update(b"rover_model.terrain/v1")
        digest.update(np.asarray(self.shape, dtype="<i8").tobytes())
        digest.update(np.asarray([self.spacing_m, *self.origin_m], dtype="<f8").tobytes())
        digest.update(np.ascontiguousarray(self.heights_m, dtype="<f8").tobytes())
        return digest.hexdigest()[:16]

    def with_name(self, name: str) -> Terrain:
        """Return the same terrain under another name."""
        return replace(self, name=name)

    # ------------------------------------------------------------------ #
    # Extent
    # ------------------------------------------------------------------ #
    @property
    def shape(self) -> tuple[int, int]:
        """``(n_rows, n_cols)`` of the altitude matrix."""
        return self.heights_m.shape

    @property
    def n_rows(self) -> int:
        """Number of grid rows (along ``y``)."""
        return self.heights_m.shape[0]

    @property
    def n_cols(self) -> int:
        """Number of grid columns (along ``x``)."""
        return self.heights_m.shape[1]

    @property
    def x_min_m(self) -> float:
        """Smallest map ``x`` (first grid column), metres."""
        return self.origin_m[0]

    @property
    def x_max_m(self) -> float:
        """Largest map ``x`` (last grid column), metres."""
        return self.origin_m[0] + (self.n_cols - 1) * self.spacing_m

    @property
    def y_min_m(self) -> float:
        """Smallest map ``y`` (first grid row), metres."""
        return self.origin_m[1]

    @property
    def y_max_m(self) -> float:
        """Largest map ``y`` (last grid row), metres."""
        return self.origin_m[1] + (self.n_rows - 1) * self.spacing_m

    def contains(self, x_m: Any, y_m: Any) -> np.ndarray:
        """Tell which points lie inside the closed map rectangle.

        Parameters
        ----------
        x_m, y_m : array_like
            Map coordinates in metres; broadcast together.

        Returns
        -------
        numpy.ndarray of bool, broadcast shape
            True where ``x_min_m <= x <= x_max_m`` and ``y_min_m <= y <= y_max_m``;
            False for non-finite coordinates.
        """
        x = np.asarray(x_m, dtype=np.float64)
        y = np.asarray(y_m, dtype=np.float64)
        return (
            (x >= self.x_min_m) & (x <= self.x_max_m) & (y >= self.y_min_m) & (y <= self.y_max_m)
        )

    # ------------------------------------------------------------------ #
    # Queries
    # ------------------------------------------------------------------ #
    def height(self, x_m: Any, y_m: Any) -> np.ndarray:
        """Ground altitude ``z_ground(x, y)`` by equations 2-1 to 2-4.

        Parameters
        ----------
        x_m, y_m : array_like
            Map coordinates in metres; broadcast together (any leading shape).

        Returns
        -------
        numpy.ndarray of float64, broadcast shape
            Altitudes in metres (a 0-d array for scalar inputs).

        Raises
        ------
        OffMapError
            If any point lies outside the map or has a non-finite coordinate.
        """
        z, _, _ = self._evaluate(x_m, y_m, gradient=False)
        return z

    def height_and_gradient(self, x_m: Any, y_m: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Altitude and slope of the facet under each point.

        Parameters
        ----------
        x_m, y_m : array_like
            Map coordinates in metres; broadcast together.

        Returns
        -------
        z_m : numpy.ndarray, broadcast shape
            Altitude, metres (as :meth:`height`).
        dzdx : numpy.ndarray, broadcast shape
            ``dz/dx`` of the facet plane, dimensionless.
        dzdy : numpy.ndarray, broadcast shape
            ``dz/dy`` of the facet plane, dimensionless.

        Raises
        ------
        OffMapError
            If any point lies outside the map or has a non-finite coordinate.

        Notes
        -----
        The facet is the one the height rule picks: a point on an interior
        grid line belongs to the cell of larger index (the floor of equations
        2-1 and 2-2), a point on a diagonal to the lower-left triangle, and a
        point on the last grid line to the last cell.  Across a facet edge the
        height is continuous but the gradient jumps.
        """
        return self._evaluate(x_m, y_m, gradient=True)

    def normal(self, x_m: Any, y_m: Any) -> np.ndarray:
        """Unit upward normal of the facet under each point.

        Parameters
        ----------
        x_m, y_m : array_like
            Map coordinates in metres; broadcast together.

        Returns
        -------
        numpy.ndarray, shape (..., 3)
            ``(-dz/dx, -dz/dy, 1) / sqrt(1 + dz/dx**2 + dz/dy**2)`` in the map
            frame; the last axis is ``(x, y, z)``.

        Raises
        ------
        OffMapError
            If any point lies outside the map or has a non-finite coordinate.
        """
        _, dzdx, dzdy = self.height_and_gradient(x_m, y_m)
        out = np.empty(dzdx.shape + (3,), dtype=np.float64)
        inv = 1.0 / np.sqrt(1.0 + dzdx * dzdx + dzdy * dzdy)
        np.multiply(dzdx, -inv, out=out[..., 0])
        np.multiply(dzdy, -inv, out=out[..., 1])
        out[..., 2] = inv
        return out

    # ------------------------------------------------------------------ #
    # Files
    # ------------------------------------------------------------------ #
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the terrain to ``path`` in the format its suffix names.

        Parameters
        ----------
        path : str or path-like
            Destination ending in ``.npz``, ``.npy``, ``.csv``, ``.yaml`` or
            ``.yml`` (see the module docstring for the layouts).  ``.npy`` keeps
            the heights only.

        Returns
        -------
        pathlib.Path
            The path written.

        Raises
        ------
        TerrainError
            If the suffix is not one of the supported formats.
        """
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix == ".npz":
            # Write through a file object so numpy does not append a suffix.
            with path.open("wb") as handle:
                np.savez(
                    handle,
                    heights_m=self.heights_m,
                    spacing_m=np.float64(self.spacing_m),
                    origin_m=np.asarray(self.origin_m, dtype=np.float64),
                    name=np.str_(self.name),
                )
        elif suffix == ".npy":
            with path.open("wb") as handle:
                np.save(handle, self.heights_m, allow_pickle=False)
        elif suffix == ".csv":
            header = (
                f"# spacing_m={self.spacing_m!r} origin_x_m={self.origin_m[0]!r} "
                f"origin_y_m={self.origin_m[1]!r}"
            )
            if self.name:
                header += " name=" + " ".join(self.name.splitlines())
            lines = [header]
            lines.extend(",".join(repr(float(v)) for v in row) for row in self.heights_m)
            path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        elif suffix in (".yaml", ".yml"):
            import yaml

            document = {
                "name": self.name,
                "spacing_m": float(self.spacing_m),
                "origin_m": [float(self.origin_m[0]), float(self.origin_m[1])],
                "heights_m": self.heights_m.tolist(),
            }
            with path.open("w", encoding="utf-8") as handle:
                yaml.safe_dump(document, handle, default_flow_style=None, sort_keys=False)
        else:
            raise TerrainError(_unknown_suffix_message(path))
        return path

    # ------------------------------------------------------------------ #
    # Internals
    # ------------------------------------------------------------------ #
    @cached_property
    def _facets(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Plane coefficients of every facet, ``z = a + bx * fx + by * fy``.

        ``fx = dx / h`` and ``fy = dy / h`` are the fractions within the cell.
        Facet ``2 k`` is the lower-left and ``2 k + 1`` the upper-right triangle
        of cell ``k = r (n_cols - 1) + c``.  Each array has ``2 (n_rows - 1)
        (n_cols - 1)`` entries.
        """
        m = self.heights_m
        z00 = m[:-1, :-1]
        z01 = m[:-1, 1:]
        z10 = m[1:, :-1]
        z11 = m[1:, 1:]
        n_cells = z00.size
        a = np.empty((n_cells, 2))
        bx = np.empty((n_cells, 2))
        by = np.empty((n_cells, 2))
        # Lower-left triangle (r,c), (r,c+1), (r+1,c).
        a[:, 0] = z00.ravel()
        bx[:, 0] = (z01 - z00).ravel()
        by[:, 0] = (z10 - z00).ravel()
        # Upper-right triangle (r+1,c+1), (r+1,c), (r,c+1):
        # z = z11 - (1-fx)(z11-z10) - (1-fy)(z11-z01).
        sx = z11 - z10
        sy = z11 - z01
        a[:, 1] = (z11 - sx - sy).ravel()
        bx[:, 1] = sx.ravel()
        by[:, 1] = sy.ravel()
        for arr in (a, bx, by):
            arr.flags.writeable = False
        return a.reshape(-1), bx.reshape(-1), by.reshape(-1)

    def _evaluate(
        self, x_m: Any, y_m: Any, gradient: bool
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Heights (and facet gradients) of points, in cache-sized chunks.

        Equations 2-1 and 2-2 give the cell, ``fx + fy > 1`` the triangle, and
        the precomputed facet planes the altitude.  Working on chunks of
        ``_CHUNK`` points keeps every temporary in cache, which halves the cost
        per point for large inputs.
        """
        x, y, shape = _flat_coordinates(x_m, y_m)
        n = x.size
        if n <= _SMALL:
            return self._evaluate_small(x, y, shape, gradient)
        z = np.empty(n)
        gx = np.empty(n) if gradient else None
        gy = np.empty(n) if gradient else None
        a_all, bx_all, by_all = self._facets
        h = self.spacing_m
        x_lo, x_hi, y_lo, y_hi = self.x_min_m, self.x_max_m, self.y_min_m, self.y_max_m
        last_c = float(self.n_cols - 1)
        last_r = float(self.n_rows - 1)
        for start in range(0, n, _CHUNK):
            stop = start + _CHUNK
            xs = x[start:stop]
            ys = y[start:stop]
            # Bounds in map coordinates, exact at the last grid line; min/max
            # propagate NaN, so a non-finite coordinate fails too.
            if not (xs.min() >= x_lo and xs.max() <= x_hi and ys.min() >= y_lo and ys.max() <= y_hi):
                self._raise_off_map(x, y, shape)
            # u, v >= 0 exactly since x >= x0 and y >= y0; the clamp removes a
            # rounding excess at the last grid line.
            u = np.subtract(xs, x_lo)
            u /= h
            np.minimum(u, last_c, out=u)
            v = np.subtract(ys, y_lo)
            v /= h
            np.minimum(v, last_r, out=v)
            c = np.floor(u)  # eq. 2-2
            np.minimum(c, last_c - 1.0, out=c)  # last grid line -> last cell
            r = np.floor(v)  # eq. 2-1
            np.minimum(r, last_r - 1.0, out=r)
            u -= c  # fx = dx / h in [0, 1]
            v -= r  # fy = dy / h in [0, 1]
            # facet = 2 (r (n_cols - 1) + c) + [fx + fy > 1]; exact in float64.
            r *= last_c
            r += c
            r *= 2.0
            np.add(u, v, out=c)
            r += c > 1.0
            idx = r.astype(np.intp)
            zs = z[start:stop]
            a_all.take(idx, out=zs, mode="clip")  # indices are in range by construction
            if gradient:
                gxs = gx[start:stop]
                gys = gy[start:stop]
                bx_all.take(idx, out=gxs, mode="clip")
                by_all.take(idx, out=gys, mode="clip")
                u *= gxs
                v *= gys
                gxs /= h
                gys /= h
            else:
                u *= bx_all.take(idx, mode="clip")
                v *= by_all.take(idx, mode="clip")
            zs += u
            zs += v
        if gradient:
            return z.reshape(shape), gx.reshape(shape), gy.reshape(shape)
        return z.reshape(shape), None, None

    def _evaluate_small(
        self, x: np.ndarray, y: np.ndarray, shape: tuple[int, ...], gradient: bool
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Scalar path of :meth:`_evaluate` for a handful of points.

        Array operations cost about a microsecond each whatever their size, so
        a few points (the six wheels of one posture) are cheaper in plain
        Python.  This path writes equations 2-3 and 2-4 directly on the
        altitude matrix and must agree with the facet planes of the array path.
        """
        h = self.spacing_m
        x_lo, x_hi, y_lo, y_hi = self.x_min_m, self.x_max_m, self.y_min_m, self.y_max_m
        last_c = self.n_cols - 1
        last_r = self.n_rows - 1
        m = self.heights_m.item
        xs = x.tolist()
        ys = y.tolist()
        z = []
        gx = []
        gy = []
        for xv, yv in zip(xs, ys):
            if not (x_lo <= xv <= x_hi and y_lo <= yv <= y_hi):
                self._raise_off_map(x, y, shape)
            u = min((xv - x_lo) / h, last_c)
            v = min((yv - y_lo) / h, last_r)
            c = min(int(u), last_c - 1)  # eq. 2-2 (u >= 0, so int() is floor)
            r = min(int(v), last_r - 1)  # eq. 2-1
            fx = u - c
            fy = v - r
            if fx + fy <= 1.0:  # lower-left triangle, eq. 2-3
                z00 = m(r, c)
                sx = m(r, c + 1) - z00
                sy = m(r + 1, c) - z00
                z.append(z00 + fx * sx + fy * sy)
            else:  # upper-right triangle, eq. 2-4
                z11 = m(r + 1, c + 1)
                sx = z11 - m(r + 1, c)
                sy = z11 - m(r, c + 1)
                z.append(z11 - (1.0 - fx) * sx - (1.0 - fy) * sy)
            if gradient:
                gx.append(sx / h)
                gy.append(sy / h)
        z_arr = np.array(z, dtype=np.float64).reshape(shape)
        if gradient:
            return (
                z_arr,
                np.array(gx, dtype=np.float64).reshape(shape),
                np.array(gy, dtype=np.float64).reshape(shape),
            )
        return z_arr, None, None

    def _raise_off_map(self, x: np.ndarray, y: np.ndarray, shape: tuple[int, ...]) -> None:
        inside = (x >= self.x_min_m) & (x <= self.x_max_m) & (y >= self.y_min_m) & (y <= self.y_max_m)
        bad = np.flatnonzero(~inside)
        first = int(bad[0])
        where = np.unravel_index(first, shape) if shape else ()
        raise OffMapError(
            f"{bad.size} of {x.size} points are outside terrain {self.name!r}; the first, at index "
            f"{tuple(int(i) for i in where)}, is (x={float(x[first])!r} m, y={float(y[first])!r} m), while the map "
            f"covers x in [{self.x_min_m!r}, {self.x_max_m!r}] m and y in "
            f"[{self.y_min_m!r}, {self.y_max_m!r}] m (closed; coordinates must be finite). "
            "The terrain is never extrapolated."
        )


# --------------------------------------------------------------------------- #
# Validation helpers
# --------------------------------------------------------------------------- #
def _flat_coordinates(x_m: Any, y_m: Any) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """Broadcast two coordinate arrays and flatten them (views when possible)."""
    x = np.asarray(x_m, dtype=np.float64)
    y = np.asarray(y_m, dtype=np.float64)
    if x.shape != y.shape:
        try:
            x, y = np.broadcast_arrays(x, y)
        except ValueError:
            raise RoverModelError(
                f"x_m of shape {x.shape} and y_m of shape {y.shape} do not broadcast together; "
                "give coordinates of compatible shapes."
            ) from None
    return x.reshape(-1), y.reshape(-1), x.shape


def _validated_heights(heights: Any) -> np.ndarray:
    arr = np.asarray(heights)
    if arr.dtype.kind not in "iuf":
        raise TerrainError(
            f"heights_m must be a real numeric array (int or float); got dtype {arr.dtype}."
        )
    if arr.ndim != 2:
        raise TerrainError(
            f"heights_m must be a 2-D array (n_rows, n_cols); got {arr.ndim} dimension(s), shape {arr.shape}."
        )
    if arr.shape[0] < 2 or arr.shape[1] < 2:
        raise TerrainError(
            f"heights_m must have at least 2 rows and 2 columns to form one cell; got shape {arr.shape}."
        )
    out = np.array(arr, dtype=np.float64, order="C", copy=True)
    finite = np.isfinite(out)
    if not finite.all():
        bad = np.argwhere(~finite)
        r, c = (int(i) for i in bad[0])
        raise TerrainError(
            f"heights_m has {bad.shape[0]} non-finite value(s) (NaN or inf); the first is at "
            f"(row {r}, col {c}) = {out[r, c]!r}. Every altitude must be finite."
        )
    out.flags.writeable = False
    return out


def _validated_origin(origin: Any) -> tuple[float, float]:
    try:
        values = tuple(origin)
    except TypeError:
        raise TerrainError(f"origin_m must be a pair (x, y) of finite metres; got {origin!r}.") from None
    if len(values) != 2:
        raise TerrainError(f"origin_m must be a pair (x, y) of finite metres; got {origin!r}.")
    return (_as_float(values[0], "origin_m[0]"), _as_float(values[1], "origin_m[1]"))


def _cells(extent_m: float, spacing_m: float) -> int:
    """Number of cells covering ``extent_m`` > 0, rounded up (so at least one)."""
    return max(1, math.ceil(extent_m / spacing_m - _GRID_TOL))


@dataclass(frozen=True)
class _Grid:
    """Validated grid of a constructor: local coordinates of every grid point."""

    spacing_m: float
    origin_m: tuple[float, float]
    n_rows: int
    n_cols: int

    @property
    def x_local_m(self) -> np.ndarray:
        """Distance of each column from the first, shape (1, n_cols)."""
        return (np.arange(self.n_cols, dtype=np.float64) * self.spacing_m)[None, :]

    @property
    def y_local_m(self) -> np.ndarray:
        """Distance of each row from the first, shape (n_rows, 1)."""
        return (np.arange(self.n_rows, dtype=np.float64) * self.spacing_m)[:, None]

    @property
    def length_m(self) -> float:
        return (self.n_cols - 1) * self.spacing_m

    @property
    def width_m(self) -> float:
        return (self.n_rows - 1) * self.spacing_m

    def column_of(self, x_m: float, what: str) -> int:
        """Index of the grid column at map ``x_m``, which must lie on a grid line."""
        k = (x_m - self.origin_m[0]) / self.spacing_m
        k_int = round(k)
        if abs(k - k_int) > _GRID_TOL:
            lo = self.origin_m[0] + math.floor(k) * self.spacing_m
            raise TerrainError(
                f"{what} = {x_m!r} m is not on a grid line; with spacing {self.spacing_m!r} m and "
                f"origin x {self.origin_m[0]!r} m the nearest lines are {lo!r} m and "
                f"{lo + self.spacing_m!r} m."
            )
        return int(k_int)


def _grid(length_m: Any, width_m: Any, spacing_m: Any, origin_m: Any) -> _Grid:
    h = _positive(spacing_m, "spacing_m")
    length = _positive(length_m, "length_m")
    width = _positive(width_m, "width_m")
    origin = _validated_origin(origin_m)
    n_cols = _cells(length, h) + 1
    n_rows = _cells(width, h) + 1
    return _Grid(spacing_m=h, origin_m=origin, n_rows=n_rows, n_cols=n_cols)


def _fmt(value: float) -> str:
    return f"{value:.4g}"


# --------------------------------------------------------------------------- #
# Constructors
# --------------------------------------------------------------------------- #
def flat(
    length_m: float = DEFAULT_LENGTH_M,
    width_m: float = DEFAULT_WIDTH_M,
    *,
    height_m: float = 0.0,
    spacing_m: float = DEFAULT_SPACING_M,
    origin_m: tuple[float, float] = (0.0, 0.0),
) -> Terrain:
    """Level ground.

    Parameters
    ----------
    length_m : float, optional
        Extent along ``x``, metres (rounded up to whole cells).  Default 2.0 m.
    width_m : float, optional
        Extent along ``y``, metres (rounded up to whole cells).  Default 1.0 m.
    height_m : float, optional
        Altitude of the ground, metres.  Default 0.
    spacing_m : float, optional
        Grid spacing, metres.  Default 0.025 m.
    origin_m : tuple of float, optional
        Map ``(x, y)`` of the south-west corner, metres.  Default ``(0, 0)``.

    Returns
    -------
    Terrain
    """
    z = _as_float(height_m, "height_m")
    grid = _grid(length_m, width_m, spacing_m, origin_m)
    heights = np.full((grid.n_rows, grid.n_cols), z)
    return Terrain(heights, grid.spacing_m, grid.origin_m, name=f"flat(z={_fmt(z)} m)")


def slope(
    angle_rad: float,
    *,
    azimuth_rad: float = 0.0,
    length_m: float = DEFAULT_LENGTH_M,
    width_m: float = DEFAULT_WIDTH_M,
    spacing_m: float = DEFAULT_SPACING_M,
    origin_m: tuple[float, float] = (0.0, 0.0),
) -> Terrain:
    """Uniform plane rising at ``angle_rad`` towards the azimuth ``azimuth_rad``.

    The plane is ``z = tan(angle) ((x - x0) cos(azimuth) + (y - y0) sin(azimuth))``,
    zero at the map origin ``(x0, y0)``.  Every grid point is on the plane, so
    every facet is the plane itself: heights anywhere equal the plane to
    rounding.  A slope along a rover's heading ``psi`` is ``azimuth_rad=psi``;
    across it, ``psi + pi/2`` (rising to the rover's left).

    Parameters
    ----------
    angle_rad : float
        Inclination of the plane, radians, in ``(-pi/2, pi/2)``; negative
        descends towards the azimuth.
    azimuth_rad : float, optional
        Direction of steepest ascent in the map frame, radians (0 = +x / east,
        pi/2 = +y / north).  Default 0.
    length_m, width_m : float, optional
        Map extent along ``x`` and ``y``, metres.  Defaults 2.0 m and 1.0 m.
    spacing_m : float, optional
        Grid spacing, metres.  Default 0.025 m.
    origin_m : tuple of float, optional
        Map ``(x, y)`` of the south-west corner, metres.  Default ``(0, 0)``.

    Returns
    -------
    Terrain
    """
    angle = _as_float(angle_rad, "angle_rad")
    if not abs(angle) < math.pi / 2:
        raise TerrainError(f"angle_rad must lie in (-pi/2, pi/2); got {angle_rad!r}.")
    azimuth = _as_float(azimuth_rad, "azimuth_rad")
    grid = _grid(length_m, width_m, spacing_m, origin_m)
    t = math.tan(angle)
    heights = t * (grid.x_local_m * math.cos(azimuth) + grid.y_local_m * math.sin(azimuth))
    name = f"slope({_fmt(math.degrees(angle))} deg towards azimuth {_fmt(math.degrees(azimuth))} deg)"
    return Terrain(heights, grid.spacing_m, grid.origin_m, name=name)


def step(
    height_m: float,
    *,
    x_step_m: float | None = None,
    length_m: float = DEFAULT_LENGTH_M,
    width_m: float = DEFAULT_WIDTH_M,
    spacing_m: float = DEFAULT_SPACING_M,
    origin_m: tuple[float, float] = (0.0, 0.0),
) -> Terrain:
    """Flat ground at 0 with a step of ``height_m`` across the full width at ``x_step_m``.

    A grid cannot hold a vertical face: grid points with ``x < x_step_m`` are at
    0 and those with ``x >= x_step_m`` at ``height_m``, so the surface is a ramp
    one cell wide over ``[x_step_m - h, x_step_m]``, whose upper edge (the step
    edge a wheel climbs over) is exactly the grid line ``x = x_step_m``.

    Parameters
    ----------
    height_m : float
        Rise of the step, metres; negative makes a step down.
    x_step_m : float or None, optional
        Map ``x`` of the step edge, metres; must be a grid line strictly after
        the first column.  Default None: the grid line nearest the middle of the
        map.
    length_m, width_m : float, optional
        Map extent along ``x`` and ``y``, metres.  Defaults 2.0 m and 1.0 m.
    spacing_m : float, optional
        Grid spacing, metres.  Default 0.025 m.
    origin_m : tuple of float, optional
        Map ``(x, y)`` of the south-west corner, metres.  Default ``(0, 0)``.

    Returns
    -------
    Terrain

    Raises
    ------
    TerrainError
        If ``x_step_m`` is not on a grid line or not inside the map.
    """
    rise = _as_float(height_m, "height_m")
    grid = _grid(length_m, width_m, spacing_m, origin_m)
    if x_step_m is None:
        k = grid.n_cols // 2
    else:
        k = grid.column_of(_as_float(x_step_m, "x_step_m"), "x_step_m")
    if not 1 <= k <= grid.n_cols - 1:
        raise TerrainError(
            f"x_step_m must lie after the first grid column and no further than the last, i.e. in "
            f"({grid.origin_m[0]!r}, {grid.origin_m[0] + grid.length_m!r}] m; got {x_step_m!r}."
        )
    heights = np.zeros((grid.n_rows, grid.n_cols))
    heights[:, k:] = rise
    x_edge = grid.origin_m[0] + k * grid.spacing_m
    return Terrain(
        heights, grid.spacing_m, grid.origin_m, name=f"step({_fmt(rise)} m at x={_fmt(x_edge)} m)"
    )


def ditch(
    depth_m: float,
    width_ditch_m: float,
    *,
    x_center_m: float | None = None,
    length_m: float = DEFAULT_LENGTH_M,
    width_m: float = DEFAULT_WIDTH_M,
    spacing_m: float = DEFAULT_SPACING_M,
    origin_m: tuple[float, float] = (0.0, 0.0),
) -> Terrain:
    """Flat ground at 0 cut by a steep-walled ditch running along ``y`` across the map.

    Grid points with ``|x - x_center_m| <= width_ditch_m / 2`` form the floor at
    ``-depth_m``; all others are at 0.  Both floor edges must be grid lines, so
    the floor is exactly ``width_ditch_m`` wide and each wall is a ramp one cell
    wide just outside it: the rim-to-rim opening is ``width_ditch_m + 2 h``.

    Parameters
    ----------
    depth_m : float
        Depth of the floor below the ground, metres; > 0.
    width_ditch_m : float
        Width of the floor along ``x``, metres; a whole number (>= 1) of grid
        spacings.
    x_center_m : float or None, optional
        Map ``x`` of the ditch centre line, metres.  The floor and one ground
        column each side must fit in the map.  Default None: as near the middle
        of the map as the grid allows.
    length_m, width_m : float, optional
        Map extent along ``x`` and ``y``, metres.  Defaults 2.0 m and 1.0 m.
    spacing_m : float, optional
        Grid spacing, metres.  Default 0.025 m.
    origin_m : tuple of float, optional
        Map ``(x, y)`` of the south-west corner, metres.  Default ``(0, 0)``.

    Returns
    -------
    Terrain

    Raises
    ------
    TerrainError
        If the floor edges are not on grid lines, or the ditch does not fit.
    """
    depth = _positive(depth_m, "depth_m")
    floor = _positive(width_ditch_m, "width_ditch_m")
    grid = _grid(length_m, width_m, spacing_m, origin_m)
    h = grid.spacing_m
    n_floor = floor / h
    if abs(n_floor - round(n_floor)) > _GRID_TOL or round(n_floor) < 1:
        raise TerrainError(
            f"width_ditch_m must be a whole number of grid spacings ({h!r} m) so both floor edges lie "
            f"on grid lines; got {width_ditch_m!r} m."
        )
    n_floor = int(round(n_floor))
    if x_center_m is None:
        k_left = (grid.n_cols - 1 - n_floor) // 2
    else:
        centre = _as_float(x_center_m, "x_center_m")
        k_left = grid.column_of(centre - floor / 2.0, "x_center_m - width_ditch_m / 2")
    k_right = k_left + n_floor
    if k_left < 1 or k_right > grid.n_cols - 2:
        raise TerrainError(
            f"the ditch floor (columns {k_left}..{k_right}) and one ground column on each side must fit "
            f"in the map's {grid.n_cols} columns; move x_center_m, narrow the ditch or lengthen the map."
        )
    heights = np.zeros((grid.n_rows, grid.n_cols))
    heights[:, k_left : k_right + 1] = -depth
    centre_x = grid.origin_m[0] + (k_left + k_right) * h / 2.0
    name = f"ditch({_fmt(depth)} m deep, {_fmt(floor)} m floor at x={_fmt(centre_x)} m)"
    return Terrain(heights, h, grid.origin_m, name=name)


@dataclass(frozen=True)
class StepThenSlopeLayout:
    """Dimensions of :func:`step_then_slope`; the defaults are the course of thesis figures 4-12 and 5-7.

    Along ``x`` from the map's west edge: a flat approach of ``approach_length_m`` (room for the 0.36 m
    laboratory rover), a step up of ``step_height_m`` (3 in, section 4.4.2), a landing of ``landing_length_m``
    (shorter than the rear-to-front wheel base, so the rear wheel can be on the step while the two others are on
    the slope, as section 5.3.2.2 has it fail), a slope of ``slope_angle_rad`` (20 deg, 4.4.2) rising
    ``slope_rise_m``, and a top plateau of ``plateau_length_m``.  Metres and radians.
    """

    step_height_m: float = 3.0 * _INCH_M
    approach_length_m: float = 0.6
    landing_length_m: float = 0.15
    slope_angle_rad: float = math.radians(20.0)
    slope_rise_m: float = 0.15
    plateau_length_m: float = 0.5

    @property
    def slope_foot_m(self) -> float:
        """Distance of the slope's foot from the map's west edge, metres."""
        return self.approach_length_m + self.landing_length_m

    @property
    def crest_m(self) -> float:
        """Distance of the slope's crest from the map's west edge, metres."""
        return self.approach_length_m + self.landing_length_m + self.slope_rise_m / math.tan(self.slope_angle_rad)

    @property
    def length_m(self) -> float:
        """Length of the course (west edge to the plateau's end, before rounding to the grid), metres."""
        return self.crest_m + self.plateau_length_m


_STEP_THEN_SLOPE = StepThenSlopeLayout()


def step_then_slope(
    *,
    step_height_m: float = _STEP_THEN_SLOPE.step_height_m,
    approach_length_m: float = _STEP_THEN_SLOPE.approach_length_m,
    landing_length_m: float = _STEP_THEN_SLOPE.landing_length_m,
    slope_angle_rad: float = _STEP_THEN_SLOPE.slope_angle_rad,
    slope_rise_m: float = _STEP_THEN_SLOPE.slope_rise_m,
    plateau_length_m: float = _STEP_THEN_SLOPE.plateau_length_m,
    width_m: float = DEFAULT_WIDTH_M,
    spacing_m: float = DEFAULT_SPACING_M,
    origin_m: tuple[float, float] = (0.0, 0.0),
) -> Terrain:
    """The step-then-slope course of thesis figures 4-12 and 5-7 (a reconstruction).

    The figures are missing from the thesis text; this course follows the
    words of section 5.3.2.2 ("the rover must climb a step, followed by a
    slope"; it fails "when the front two wheels are on the slope and the rear
    wheel is on the step") with the 3 in step and the 20 deg slope of section
    4.4.2; the defaults are :class:`StepThenSlopeLayout`'s.  Along ``x``, from
    the map's west edge ``x0``:

    * flat approach at 0 over ``[x0, x0 + approach_length_m]``;
    * a step up of ``step_height_m`` whose edge is the grid line
      ``x_s = x0 + approach_length_m`` (a one-cell ramp, as in :func:`step`);
    * a flat landing at ``step_height_m`` over ``[x_s, x_s + landing_length_m]``;
    * a plane rising at ``slope_angle_rad`` by ``slope_rise_m``, i.e. over a run
      of ``slope_rise_m / tan(slope_angle_rad)``;
    * a top plateau at ``step_height_m + slope_rise_m`` for ``plateau_length_m``
      (rounded up to whole cells) to the map's east edge.

    The profile is the same across the full width.  The slope's foot and crest
    need not fall on grid lines; the facets there blend the two sides within
    one cell.  Section 4.4.2 describes the simulated rover with its rear wheel
    on flat ground, its middle wheel on the slope and its front wheel on the 3 in
    step: that configuration is this course with ``step_height_m=0`` and
    ``slope_rise_m=0.0762`` (a 3 in step whose face is a 20 deg slope).

    Parameters
    ----------
    step_height_m : float, optional
        Rise of the step, metres, >= 0.
    approach_length_m : float, optional
        Flat ground before the step edge, metres; a whole number (>= 1) of
        spacings.
    landing_length_m : float, optional
        Flat top of the step before the slope, metres, >= 0.
    slope_angle_rad : float, optional
        Inclination of the slope, radians, in ``(0, pi/2)``.
    slope_rise_m : float, optional
        Height gained along the slope, metres, >= 0.
    plateau_length_m : float, optional
        Length of the top plateau, metres, > 0.
    width_m : float, optional
        Map extent along ``y``, metres.  Default 1.0 m.
    spacing_m : float, optional
        Grid spacing, metres.  Default 0.025 m.
    origin_m : tuple of float, optional
        Map ``(x, y)`` of the south-west corner, metres.  Default ``(0, 0)``.

    Returns
    -------
    Terrain
    """
    rise_step = _non_negative(step_height_m, "step_height_m")
    approach = _positive(approach_length_m, "approach_length_m")
    landing = _non_negative(landing_length_m, "landing_length_m")
    angle = _as_float(slope_angle_rad, "slope_angle_rad")
    if not 0.0 < angle < math.pi / 2:
        raise TerrainError(f"slope_angle_rad must lie in (0, pi/2); got {slope_angle_rad!r}.")
    rise_slope = _non_negative(slope_rise_m, "slope_rise_m")
    plateau = _positive(plateau_length_m, "plateau_length_m")
    h = _positive(spacing_m, "spacing_m")
    run = rise_slope / math.tan(angle)
    x_slope = approach + landing
    x_crest = x_slope + run
    grid = _grid(x_crest + plateau, width_m, h, origin_m)
    k_step = grid.column_of(grid.origin_m[0] + approach, "origin x + approach_length_m")
    xl = grid.x_local_m
    profile = np.where(np.arange(grid.n_cols)[None, :] >= k_step, rise_step, 0.0)
    profile = profile + np.clip((xl - x_slope) * math.tan(angle), 0.0, rise_slope)
    heights = np.broadcast_to(profile, (grid.n_rows, grid.n_cols))
    name = (
        f"step_then_slope(step {_fmt(rise_step)} m at x={_fmt(grid.origin_m[0] + approach)} m, "
        f"slope {_fmt(math.degrees(angle))} deg rising {_fmt(rise_slope)} m from "
        f"x={_fmt(grid.origin_m[0] + x_slope)} m)"
    )
    return Terrain(heights, grid.spacing_m, grid.origin_m, name=name)


@dataclass(frozen=True)
class MarsPlatformLayout:
    """Feature layout of the reconstructed MIT/FSRL "Mars" platform (section 5.2.2).

    All coordinates are platform-local, metres, measured from the platform's
    south-west corner (``x`` east, ``y`` north); :func:`mars_platform` adds the
    map origin.  Angles are radians.  The defaults are the layout documented in
    :func:`mars_platform`.
    """

    length_m: float = 10.0 * 12.0 * _INCH_M  # 3.048 m, east-west
    width_m: float = 8.0 * 12.0 * _INCH_M  # 2.4384 m, north-south
    # Ditch, running east-west across the whole platform.
    ditch_center_y_m: float = 1.05
    ditch_floor_half_width_m: float = 0.05
    ditch_depth_m: float = 2.0 / 3.0 * LAB_WHEEL_DIAMETER_M
    #: Crossable sections ``(x_start, x_end, wall_angle)``; elsewhere the walls are steep.
    ditch_crossings: tuple[tuple[float, float, float], ...] = (
        (0.25, 0.75, math.radians(15.0)),
        (2.35, 2.85, math.radians(20.0)),
    )
    # Hill in the north part: a truncated pyramid against the north edge.
    hill_height_m: float = 9.0 * _INCH_M  # 0.2286 m
    hill_top_x_m: tuple[float, float] = (1.25, 1.75)
    hill_top_south_y_m: float = 1.95
    hill_west_angle_rad: float = math.radians(15.0)
    hill_east_angle_rad: float = math.radians(20.0)
    hill_south_angle_rad: float = math.radians(30.0)
    # Plateau in the south part with steep access slopes on all four sides.
    plateau_height_m: float = 4.0 * _INCH_M  # 0.1016 m
    plateau_top_x_m: tuple[float, float] = (1.60, 2.20)
    plateau_top_y_m: tuple[float, float] = (0.20, 0.70)
    plateau_access_angle_rad: float = math.radians(45.0)


def mars_platform(
    *,
    layout: MarsPlatformLayout | None = None,
    spacing_m: float = DEFAULT_SPACING_M,
    origin_m: tuple[float, float] = (0.0, 0.0),
) -> Terrain:
    """The 10 ft x 8 ft "Mars" platform of thesis section 5.2.2 (a reconstruction).

    Section 5.2.2 describes the area; its figure 5-3 is missing, so the layout
    below is ours.  It keeps every stated feature: slopes of 15, 20 and 30 deg
    accessible to the rover, a ditch about two thirds of a wheel diameter deep
    separating a north part with a 9 in hill from a south part with a 4 in
    plateau whose access slopes are very steep, the ditch steep in places and
    crossable in others.  Platform-local coordinates (metres, from the
    south-west corner, ``x`` east, ``y`` north; the map origin is added):

    * Platform: ``x`` in [0, 3.048] (10 ft), ``y`` in [0, 2.438] (8 ft); the grid
      is rounded up to whole cells (3.05 m x 2.45 m at 0.025 m).  Ground at 0.
    * Ditch: runs east-west across the full length, centre line ``y = 1.05``,
      floor ``|y - 1.05| <= 0.05`` at ``-0.0667`` m (2/3 of the 0.10 m wheel).
      The walls are steep (vertical in the model: grid points off the floor
      are at 0, so on the 0.025 m grid each wall is a one-cell ramp, about 70
      deg) except in two crossable sections, ``x`` in [0.25, 0.75] with 15 deg
      walls and ``x`` in [2.35, 2.85] with 20 deg walls (rim at
      ``|y - 1.05| = 0.05 + depth / tan(angle)``: 0.299 m and 0.233 m).
    * North part (``y > 1.05``): a 0.2286 m (9 in) hill, a truncated pyramid
      against the north edge with a flat top ``x`` in [1.25, 1.75],
      ``y`` >= 1.95, and three faces: west 15 deg (foot at ``x = 0.397``),
      east 20 deg (foot at ``x = 2.378``), south 30 deg (foot at ``y = 1.554``).
      The slopes of 15, 20 and 30 deg are these faces.
    * South part (``y < 1.05``): a 0.1016 m (4 in) plateau, flat top ``x`` in
      [1.60, 2.20], ``y`` in [0.20, 0.70], with 45 deg access slopes on all four
      sides (run 0.1016 m).

    Parameters
    ----------
    layout : MarsPlatformLayout or None, optional
        Feature positions; default None uses ``MarsPlatformLayout()`` (above).
    spacing_m : float, optional
        Grid spacing, metres.  Default 0.025 m.
    origin_m : tuple of float, optional
        Map ``(x, y)`` of the platform's south-west corner, metres.  Default
        ``(0, 0)``.

    Returns
    -------
    Terrain
    """
    lay = MarsPlatformLayout() if layout is None else layout
    if not isinstance(lay, MarsPlatformLayout):
        raise TerrainError(f"layout must be a MarsPlatformLayout or None; got {type(lay).__name__}.")
    grid = _grid(lay.length_m, lay.width_m, spacing_m, origin_m)
    x = grid.x_local_m
    y = grid.y_local_m
    z = np.zeros((grid.n_rows, grid.n_cols))

    # Hill: min of the three face planes, clipped to [0, H].
    top_w, top_e = lay.hill_top_x_m
    h_hill = _positive(lay.hill_height_m, "layout.hill_height_m")
    west = h_hill + (x - top_w) * math.tan(lay.hill_west_angle_rad)  # (1, n_cols)
    east = h_hill + (top_e - x) * math.tan(lay.hill_east_angle_rad)  # (1, n_cols)
    south = h_hill + (y - lay.hill_top_south_y_m) * math.tan(lay.hill_south_angle_rad)  # (n_rows, 1)
    z += np.clip(np.minimum(np.minimum(west, east), south), 0.0, h_hill)

    # Plateau: min of four access planes, clipped to [0, H].
    (px0, px1), (py0, py1) = lay.plateau_top_x_m, lay.plateau_top_y_m
    h_plat = _positive(lay.plateau_height_m, "layout.plateau_height_m")
    t = math.tan(lay.plateau_access_angle_rad)
    sides = np.minimum(np.minimum(x - px0, px1 - x), np.minimum(y - py0, py1 - y))
    z += np.clip(h_plat + sides * t, 0.0, h_plat)

    # Ditch: steep walls everywhere but in the crossings.
    depth = _positive(lay.ditch_depth_m, "layout.ditch_depth_m")
    tol = _GRID_TOL * grid.spacing_m
    off = np.abs(y - lay.ditch_center_y_m) - lay.ditch_floor_half_width_m  # (n_rows, 1)
    cut = np.broadcast_to(np.where(off <= tol, -depth, 0.0), z.shape)
    for x_start, x_end, wall in lay.ditch_crossings:
        gentle = -np.clip(depth - off * math.tan(wall), 0.0, depth)
        in_crossing = (x >= x_start - tol) & (x <= x_end + tol)
        cut = np.where(in_crossing, gentle, cut)
    z += cut
    return Terrain(z, grid.spacing_m, grid.origin_m, name="mars_platform(MIT/FSRL 'Mars' area, 10 ft x 8 ft)")


def random_rough(
    *,
    rms_height_m: float = 0.01,
    correlation_length_m: float = 0.2,
    seed: int = 0,
    length_m: float = DEFAULT_LENGTH_M,
    width_m: float = DEFAULT_WIDTH_M,
    spacing_m: float = DEFAULT_SPACING_M,
    origin_m: tuple[float, float] = (0.0, 0.0),
) -> Terrain:
    """Seeded Gaussian random rough ground.

    White noise is filtered in the Fourier domain by ``exp(-k**2 l**2 / 8)``,
    i.e. convolved with a Gaussian kernel, which gives the field the Gaussian
    autocorrelation ``rho(r) = exp(-r**2 / l**2)`` (``rho(l) = 1/e``).  The noise
    is generated on a grid padded by ``3 l`` on every side and cropped, so the
    periodic wrap of the transform does not correlate opposite edges.  The map
    is then shifted to zero mean and scaled to exactly ``rms_height_m``.

    Parameters
    ----------
    rms_height_m : float, optional
        Root-mean-square height about the mean, metres, >= 0.  Default 0.01 m.
    correlation_length_m : float, optional
        Distance ``l`` at which the autocorrelation falls to ``1/e``, metres; at
        least one grid spacing.  Default 0.2 m.
    seed : int, optional
        Seed of :func:`numpy.random.default_rng`; the same seed and arguments
        give the same heights.  Default 0.
    length_m, width_m : float, optional
        Map extent along ``x`` and ``y``, metres.  Defaults 2.0 m and 1.0 m.
    spacing_m : float, optional
        Grid spacing, metres.  Default 0.025 m.
    origin_m : tuple of float, optional
        Map ``(x, y)`` of the south-west corner, metres.  Default ``(0, 0)``.

    Returns
    -------
    Terrain
    """
    rms = _non_negative(rms_height_m, "rms_height_m")
    ell = _positive(correlation_length_m, "correlation_length_m")
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise TerrainError(f"seed must be a non-negative int; got {seed!r}.")
    grid = _grid(length_m, width_m, spacing_m, origin_m)
    h = grid.spacing_m
    if ell < h:
        raise TerrainError(
            f"correlation_length_m must be at least the grid spacing ({h!r} m) for the grid to resolve "
            f"it; got {correlation_length_m!r} m."
        )
    pad = int(math.ceil(3.0 * ell / h))
    n_r, n_c = grid.n_rows + 2 * pad, grid.n_cols + 2 * pad
    rng = np.random.default_rng(int(seed))
    noise = rng.standard_normal((n_r, n_c))
    ky = 2.0 * np.pi * np.fft.fftfreq(n_r, d=h)
    kx = 2.0 * np.pi * np.fft.rfftfreq(n_c, d=h)
    gain = np.exp(-(ky[:, None] ** 2 + kx[None, :] ** 2) * (ell * ell / 8.0))
    field_ = np.fft.irfft2(np.fft.rfft2(noise) * gain, s=(n_r, n_c))
    z = field_[pad : pad + grid.n_rows, pad : pad + grid.n_cols]
    z = z - z.mean()
    std = float(np.sqrt(np.mean(z * z)))
    z = z * (rms / std) if rms > 0.0 else np.zeros_like(z)
    name = f"random_rough(rms {_fmt(rms)} m, correlation {_fmt(ell)} m, seed {int(seed)})"
    return Terrain(z, h, grid.origin_m, name=name)


# --------------------------------------------------------------------------- #
# Files
# --------------------------------------------------------------------------- #
_SUFFIXES = (".npz", ".npy", ".csv", ".yaml", ".yml")


def _unknown_suffix_message(path: Path) -> str:
    return f"cannot tell the terrain format of {str(path)!r}: the suffix must be one of {', '.join(_SUFFIXES)}."


def from_file(
    path: str | os.PathLike[str],
    *,
    spacing_m: float | None = None,
    origin_m: tuple[float, float] | None = None,
    fill_holes: bool = False,
) -> Terrain:
    """Read a terrain written in one of the formats of the module docstring.

    Parameters
    ----------
    path : str or path-like
        File ending in ``.npz``, ``.npy``, ``.csv``, ``.yaml`` or ``.yml``.
    spacing_m : float or None, optional
        Grid spacing, metres.  Required for ``.npy`` and for a ``.csv`` without
        header; for a file that states its spacing it may be given only if it
        agrees.  Default None.
    origin_m : tuple of float or None, optional
        Map ``(x, y)`` of ``heights_m[0, 0]``, metres; defaults to the file's
        value, or ``(0, 0)`` for files without one.  For a file that states an
        origin it may be given only if it agrees.
    fill_holes : bool, optional
        If False (default) a file with missing or NaN heights is rejected.  If
        True each hole takes the height of its nearest valid cell (Euclidean
        distance in grid cells; ties broken by the scan order of
        :func:`scipy.ndimage.distance_transform_edt`).

    Returns
    -------
    Terrain
        Named after the file's ``name`` entry, or its stem.

    Raises
    ------
    TerrainError
        For an unknown suffix, a malformed file, missing spacing, an argument
        that contradicts the file, holes (unless filled), or invalid heights.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        heights, file_spacing, file_origin, name = _read_npz(path)
    elif suffix == ".npy":
        heights, file_spacing, file_origin, name = _read_npy(path)
    elif suffix == ".csv":
        heights, file_spacing, file_origin, name = _read_csv(path)
    elif suffix in (".yaml", ".yml"):
        heights, file_spacing, file_origin, name = _read_yaml(path)
    else:
        raise TerrainError(_unknown_suffix_message(path))
    if name is None:
        name = path.stem

    spacing = _merge_scalar(file_spacing, spacing_m, "spacing_m", path)
    if spacing is None:
        raise TerrainError(
            f"{str(path)!r} does not state its grid spacing; pass spacing_m= (metres) to from_file."
        )
    if origin_m is not None:
        origin_m = _validated_origin(origin_m)
    if file_origin is not None and origin_m is not None and tuple(file_origin) != origin_m:
        raise TerrainError(
            f"{str(path)!r} states origin_m={tuple(file_origin)!r} but origin_m={origin_m!r} was passed; "
            "omit the argument or make them agree."
        )
    origin = origin_m if origin_m is not None else (file_origin if file_origin is not None else (0.0, 0.0))

    heights = _check_holes(heights, path, fill_holes)
    return Terrain(heights, spacing, origin, name=name)


def _merge_scalar(from_file_value: float | None, argument: float | None, what: str, path: Path) -> float | None:
    if argument is None:
        return from_file_value
    value = _as_float(argument, what)
    if from_file_value is not None and from_file_value != value:
        raise TerrainError(
            f"{str(path)!r} states {what}={from_file_value!r} but {what}={argument!r} was passed; "
            "omit the argument or make them agree."
        )
    return value


def _check_holes(heights: np.ndarray, path: Path, fill_holes: bool) -> np.ndarray:
    if heights.ndim != 2 or heights.shape[0] < 2 or heights.shape[1] < 2:
        raise TerrainError(
            f"{str(path)!r} holds heights of shape {heights.shape}; a terrain needs a 2-D grid of at "
            "least 2 x 2."
        )
    holes = np.isnan(heights)
    if not holes.any():
        return heights
    n_holes = int(holes.sum())
    if n_holes == holes.size:
        raise TerrainError(f"{str(path)!r} has no valid height at all ({n_holes} cells missing).")
    if not fill_holes:
        r, c = (int(i) for i in np.argwhere(holes)[0])
        raise TerrainError(
            f"{str(path)!r} has {n_holes} missing height(s) (empty or NaN) out of {holes.size}; the first "
            f"is at row {r}, column {c}. Fix the file or pass fill_holes=True to fill each hole from its "
            "nearest valid cell."
        )
    from scipy.ndimage import distance_transform_edt

    nearest = distance_transform_edt(holes, return_distances=False, return_indices=True)
    return heights[nearest[0], nearest[1]]


def _read_npz(path: Path):
    try:
        with np.load(path, allow_pickle=False) as data:
            keys = set(data.files)
            missing = {"heights_m", "spacing_m"} - keys
            if missing:
                raise TerrainError(
                    f"{str(path)!r} lacks the array(s) {sorted(missing)}; a terrain .npz holds heights_m, "
                    "spacing_m, origin_m and optionally name."
                )
            heights = _float_grid(data["heights_m"], path)
            spacing = _as_float(np.asarray(data["spacing_m"]).reshape(-1)[0], "spacing_m in the file", text=True)
            origin = None
            if "origin_m" in keys:
                o = np.asarray(data["origin_m"], dtype=np.float64).reshape(-1)
                origin = _validated_origin(o)
            name = str(data["name"]) if "name" in keys else None
    except (OSError, ValueError) as exc:
        if isinstance(exc, TerrainError):
            raise
        raise TerrainError(f"cannot read {str(path)!r} as a terrain .npz: {exc}") from exc
    return heights, spacing, origin, name


def _read_npy(path: Path):
    try:
        raw = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise TerrainError(f"cannot read {str(path)!r} as a .npy array: {exc}") from exc
    return _float_grid(raw, path), None, None, None


def _float_grid(raw: Any, path: Path) -> np.ndarray:
    arr = np.asarray(raw)
    if arr.dtype.kind not in "iuf":
        raise TerrainError(f"{str(path)!r} holds heights of dtype {arr.dtype}; real numbers are required.")
    return np.asarray(arr, dtype=np.float64)


def _read_csv(path: Path):
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines()
    spacing = origin_x = origin_y = name = None
    rows: list[list[float]] = []
    header_seen = False
    for line_no, line in enumerate(lines, start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            if header_seen or rows:
                continue  # later comments are ignored
            header_seen = True
            body = stripped[1:]
            # "name=" takes the rest of the line, so a name may contain spaces.
            at = body.find("name=")
            while at > 0 and not body[at - 1].isspace():
                at = body.find("name=", at + 1)
            if at >= 0:
                name = body[at + len("name=") :].strip()
                body = body[:at]
            for token in body.split():
                key, sep, value = token.partition("=")
                if not sep:
                    raise TerrainError(
                        f"{str(path)!r} line {line_no}: header token {token!r} is not key=value; expected "
                        "'# spacing_m=<m> origin_x_m=<m> origin_y_m=<m>'."
                    )
                if key == "spacing_m":
                    spacing = _as_float(value, f"spacing_m in {str(path)!r}", text=True)
                elif key == "origin_x_m":
                    origin_x = _as_float(value, f"origin_x_m in {str(path)!r}", text=True)
                elif key == "origin_y_m":
                    origin_y = _as_float(value, f"origin_y_m in {str(path)!r}", text=True)
                else:
                    raise TerrainError(
                        f"{str(path)!r} line {line_no}: unknown header key {key!r}; allowed are spacing_m, "
                        "origin_x_m, origin_y_m and, last, name."
                    )
            continue
        row = []
        for col, cell in enumerate(stripped.split(",")):
            cell = cell.strip()
            if cell == "" or cell.lower() == "nan":
                row.append(math.nan)
                continue
            try:
                row.append(float(cell))
            except ValueError:
                raise TerrainError(
                    f"{str(path)!r} line {line_no}, column {col}: {cell!r} is not a number."
                ) from None
        if rows and len(row) != len(rows[0]):
            raise TerrainError(
                f"{str(path)!r} line {line_no} has {len(row)} values but the first row has "
                f"{len(rows[0])}; every row must have the same length."
            )
        rows.append(row)
    if not rows:
        raise TerrainError(f"{str(path)!r} has no height rows.")
    origin = None
    if (origin_x is None) != (origin_y is None):
        raise TerrainError(
            f"{str(path)!r}: the header gives only one of origin_x_m and origin_y_m; give both or neither."
        )
    if origin_x is not None:
        origin = (origin_x, origin_y)
    return np.asarray(rows, dtype=np.float64), spacing, origin, name


def _read_yaml(path: Path):
    import yaml

    try:
        with path.open("r", encoding="utf-8") as handle:
            doc = yaml.safe_load(handle)
    except yaml.YAMLError as exc:
        raise TerrainError(f"cannot parse {str(path)!r} as YAML: {exc}") from exc
    if not isinstance(doc, dict) or "heights_m" not in doc:
        raise TerrainError(
            f"{str(path)!r} must be a YAML mapping with heights_m (list of rows), spacing_m and origin_m."
        )
    rows = doc["heights_m"]
    if not isinstance(rows, list) or not all(isinstance(r, list) for r in rows):
        raise TerrainError(f"{str(path)!r}: heights_m must be a list of rows (lists of numbers).")
    if rows and any(len(r) != len(rows[0]) for r in rows):
        raise TerrainError(f"{str(path)!r}: every row of heights_m must have the same length.")
    values: list[list[float]] = []
    for r, row in enumerate(rows):
        out_row = []
        for c, v in enumerate(row):
            if v is None:
                out_row.append(math.nan)
            elif isinstance(v, bool) or not isinstance(v, (int, float)):
                raise TerrainError(f"{str(path)!r}: heights_m[{r}][{c}] = {v!r} is not a number.")
            else:
                out_row.append(float(v))
        values.append(out_row)
    heights = np.asarray(values, dtype=np.float64)
    if heights.ndim != 2:
        heights = heights.reshape(len(values), -1) if values else np.zeros((0, 0))
    spacing = None
    if doc.get("spacing_m") is not None:
        spacing = _as_float(doc["spacing_m"], f"spacing_m in {str(path)!r}", text=True)
    origin = None
    if doc.get("origin_m") is not None:
        origin = _validated_origin(doc["origin_m"])
    name = str(doc["name"]) if doc.get("name") is not None else None
    return heights, spacing, origin, name
