r"""Planar quasi-static statics of one rocker-bogie side (thesis 3.3, 4.2 and appendix B).

The body balance (thesis 3.2) splits the load on the rover between its two sides. Each side is then a planar
linkage in its side plane, with x'' forward and z'' up (REP 103 body axes; y'' points to the *left*): a rocker
carrying the rear wheel (1), a bogie carrying the middle (2) and front (3) wheels, joined at the bogie pivot
``q``; the body loads the rocker at the rocker pivot ``p_r``. Every function here takes a :class:`PlanarSide`
and works on leading batch dimensions.

Conventions
-----------
Contact forces.  The ground pushes on wheel ``i`` with ``T_i t_i + N_i n_i`` at its contact point ``p_i``, where
``t_i = (cos a_i, sin a_i)`` is the ground tangent (forward along the ground) and ``n_i = (-sin a_i, cos a_i)``
the ground normal, ``a_i`` the ground angle under the wheel. ``T_i > 0`` pushes the wheel forward (a driving
torque ``tau_i = r T_i`` when the wheel rolls without slipping, eq. 3-32), ``N_i > 0`` pushes it up.

Body load.  ``(force_x_n, force_z_n)`` is the force *the body applies to the rocker* at the rocker pivot, in
(x'', z''); gravity makes ``force_z_n`` negative. ``moment_y_nm`` is the moment the body applies to the rocker,
about +y'' by the right-hand rule: since y'' points left, a positive ``moment_y_nm`` turns x'' towards -z''
(nose down, REP 103's positive pitch). The thesis's inputs relate to these by
``(F_x^i, F_z^i, M_y^i) = (force_x_n, -force_z_n, -moment_y_nm)``: its ``F_z^i`` is the load carried (3-28)
and its moments are counter-clockwise when x'' points right and z'' up (3-29).

Moment rows.  The two moment balances (rocker and bogie, both about the bogie pivot) are written with the
planar cross product ``a x b = a_x b_z - a_z b_x`` of positions relative to ``q``, i.e. counter-clockwise
positive in the (x'' right, z'' up) picture, which is the thesis's sense. So :func:`equilibrium_matrices`
reproduces the matrix A of appendix B entry for entry, with ``u = q - p_1``, ``v = q - p_2``, ``w = q - p_3`` and
``z = q - p_r`` (B-3 to B-6).

Singular configurations (B-7 to B-9).  With ``(T_1, T_2)`` as free parameters the remaining unknowns
``(T_3, N_1, N_2, N_3)`` solve a 4x4 system ``B`` with ``det B = d_1 d_2`` (B-7), where

* ``d_1 = (p_1 - q) x n_1`` is the lever arm of the rear normal force about the bogie pivot: B-8 (``d_1 = 0``)
  is the rear normal force passing through the bogie joint;
* ``d_2 = (p_2 - p_3) x n_2`` is the lever arm of the middle normal force about the front contact point: B-9
  (``d_2 = 0``) is the middle normal force passing through the front contact.

Both are signed distances in metres; a configuration is reported singular when either is below
``singular_rtol`` times the side's size (the largest distance from the bogie pivot to a contact point or to the
rocker pivot).

The response to given wheel torques (4.2)
-----------------------------------------
:func:`planar_response` treats the wheel torques as inputs and finds the normal forces, the traction forces and
the body force ``force_x_n`` (the rover's quasi-static accelerating force: the body must apply it to hold the
side) with every wheel in one of four states (:class:`WheelState`):

* ``STICK``: ``T_i = tau_i / r``; consistent when ``|tau_i| / r <= mu_s N_i`` (hence ``N_i >= 0``).
* ``SLIP_FORWARD`` / ``SLIP_BACKWARD`` (``s = +1 / -1``): ``T_i = s mu_d N_i``; consistent when ``N_i >= 0`` and
  ``s tau_i / r >= mu_d N_i``: the net torque on the wheel, ``tau_i - r T_i``, spins it in the direction of the
  slip (so the slip has the sign of the torque and the wheel keeps slipping).
* ``LIFTED``: ``T_i = N_i = 0``; consistent when the ground would have to *pull* to keep the wheel on it: with
  the wheel put back in contact carrying no traction (the only traction a contact at vanishing load can carry),
  every other wheel in its state, the normal force found is ``<= 0``.

With a wheel lifted, a link loses a support and the four balances cannot all hold: the massless-link model
drops the moment balance of each link that is no longer held (the rocker's when the rear wheel or both bogie
wheels are off the ground, the bogie's when either of its wheels is), and the z'' force balance when no wheel
touches; the x'' balance always gives ``force_x_n``. What those links do is reported as
``unbalanced_moment_nm``; they start to rotate. The thesis's statement that the system "is still solvable"
(4.2.2) leaves this open; this is the reading used here.

Each state combination (``4**3 = 64``) is a linear system of at most three unknowns once ``force_x_n`` is
eliminated, solved exactly (Cramer's rule, batched). Uniqueness is not guaranteed: with ``mu_d < mu_s`` a wheel
between the two limits can both stick and slip, and friction complementarity problems can have several
solutions, or none, in general. The combinations are therefore examined in a fixed order of preference, the
ground holding for as long as it can: fewest lifted wheels, then fewest slipping wheels, then the
lexicographic order of the (rear, middle, front) states with ``STICK < SLIP_FORWARD < SLIP_BACKWARD < LIFTED``;
the first consistent one is the answer (``count_consistent=True`` checks every combination and reports how many
are consistent). If none is, the combination with the least total violation is returned with
``consistent = False``; this happens where the bogie cannot hold by itself (its normal forces do not meet in
its stability region, thesis 4.3.3). On the random rough-terrain sides of ``bench/bench_distribution.py``, with
``mu_s = mu_d`` 99.9 % of the answers are unique and none is missing; with ``mu_d = 0.5 < mu_s = 0.6`` about
10 % have a second consistent combination (a wheel in the stick/slip overlap) and 1 in 10^4 has none.

Unlike the thesis's algorithm (figure 4-1), which lifts a wheel as soon as the sticking solution gives it a
negative normal force, a wheel whose own traction would unload it slips first: its traction falls with its load,
so a wheel cannot lift itself.

:func:`side_response_kernel` is the same search for one side in scalars, in a form numba compiles
(:func:`compiled_side_response`) for the closed-loop simulator's compiled step; :func:`planar_response_one` checks
one side's inputs and runs it. Both give :func:`planar_response`'s answers to the last bit.

Thesis equations 4-2/4-3 (the matrix M and vector X) print ``+F_z^i z_x`` in the third row and omit ``F_z^i``
from the second; both disagree with 3-28/3-29 and B-1, which this module follows.
"""

from __future__ import annotations

import enum
import itertools
import math
from dataclasses import dataclass
from functools import partial

import numpy as np

from rover_model import validation
from rover_model.errors import StaticsError

__all__ = [
    "PlanarSide",
    "AffineSolution",
    "WheelState",
    "PlanarResponse",
    "equilibrium_matrices",
    "affine_solution",
    "planar_response",
    "SideResponse",
    "planar_response_one",
    "side_response_kernel",
    "compiled_side_response",
    "SIDE_KERNEL_OUTPUTS",
    "lever_arms_m",
]

#: Default relative tolerance of the singularity test (lever arm over the side's size).
SINGULAR_RTOL = 1e-9
#: Default relative tolerance of the consistency tests of :func:`planar_response` (over the side's force scale).
CONSISTENCY_RTOL = 1e-9
_TINY = 1e-300


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Planar cross product ``a_x b_z - a_z b_x`` over the last axis (length 2)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


# The argument checks, raising StaticsError.
_real = partial(validation.real, error=StaticsError)
_non_negative = partial(validation.non_negative, error=StaticsError)
_real_array = partial(validation.real_array, error=StaticsError)
_real_tuple = partial(validation.real_tuple, error=StaticsError)
_per_wheel = partial(validation.real_or_sequence, n=3, error=StaticsError)     # a number, or 1 or 3 numbers


def _broadcast(name: str, arr: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    try:
        return np.broadcast_to(arr, shape)
    except ValueError as exc:
        raise StaticsError(f"{name} of shape {arr.shape} does not broadcast to the batch shape {shape[:-1]}") from exc


def _load(name: str, value) -> np.ndarray:
    return _real_array(value, name)


@dataclass(frozen=True, eq=False)
class PlanarSide:
    """One rocker-bogie side as a planar problem in its side plane (x'' forward, z'' up), batchable.

    Every array may carry the same leading batch dimensions ``(...)`` (they are broadcast together); the
    stored arrays are read-only broadcast views of shape ``batch_shape + tail``.

    Attributes
    ----------
    contact_points_m : ndarray (..., 3, 2)
        Rear, middle and front wheel-ground contact points ``p_i`` (x'', z''), m.
    contact_angles_rad : ndarray (..., 3)
        Ground angle ``a_i`` under each wheel, rad: tangent ``t_i = (cos a_i, sin a_i)``, normal
        ``n_i = (-sin a_i, cos a_i)``.
    bogie_pivot_m : ndarray (..., 2)
        Rocker-bogie joint ``q``, m.
    rocker_pivot_m : ndarray (..., 2)
        Rocker-body joint ``p_r``, where the body load is applied, m.
    wheel_radius_m : float or ndarray (...)
        Wheel radius ``r``, m (> 0); converts traction forces to wheel torques, ``tau = r T``.

    Raises
    ------
    StaticsError
        If a shape is wrong, the batch shapes do not broadcast, a value is not finite or the radius is not
        positive.
    """

    contact_points_m: np.ndarray
    contact_angles_rad: np.ndarray
    bogie_pivot_m: np.ndarray
    rocker_pivot_m: np.ndarray
    wheel_radius_m: float | np.ndarray

    def __post_init__(self) -> None:
        cp = _real_array(self.contact_points_m, "PlanarSide.contact_points_m", tail=(3, 2))
        ang = _real_array(self.contact_angles_rad, "PlanarSide.contact_angles_rad", tail=(3,))
        bp = _real_array(self.bogie_pivot_m, "PlanarSide.bogie_pivot_m", tail=(2,))
        rp = _real_array(self.rocker_pivot_m, "PlanarSide.rocker_pivot_m", tail=(2,))
        rad = _real_array(self.wheel_radius_m, "PlanarSide.wheel_radius_m")
        if np.any(rad <= 0.0):
            raise StaticsError(f"PlanarSide.wheel_radius_m must be > 0; got a minimum of {rad.min()!r}")
        try:
            batch = np.broadcast_shapes(cp.shape[:-2], ang.shape[:-1], bp.shape[:-1], rp.shape[:-1], rad.shape)
        except ValueError as exc:
            raise StaticsError(
                "the batch shapes of the PlanarSide fields do not broadcast together: "
                f"contact_points {cp.shape[:-2]}, contact_angles {ang.shape[:-1]}, bogie_pivot {bp.shape[:-1]}, "
                f"rocker_pivot {rp.shape[:-1]}, wheel_radius {rad.shape}") from exc
        for name, arr, tail in (("contact_points_m", cp, (3, 2)), ("contact_angles_rad", ang, (3,)),
                                ("bogie_pivot_m", bp, (2,)), ("rocker_pivot_m", rp, (2,)),
                                ("wheel_radius_m", rad, ())):
            object.__setattr__(self, name, np.broadcast_to(arr, batch + tail))   # a read-only view

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """Leading batch dimensions ``(...)`` shared by every field."""
        return self.contact_angles_rad.shape[:-1]

    @property
    def tangents(self) -> np.ndarray:
        """Unit ground tangents ``t_i``, shape (..., 3, 2)."""
        a = self.contact_angles_rad
        return np.stack([np.cos(a), np.sin(a)], axis=-1)

    @property
    def normals(self) -> np.ndarray:
        """Unit ground normals ``n_i`` (pointing out of the ground), shape (..., 3, 2)."""
        a = self.contact_angles_rad
        return np.stack([-np.sin(a), np.cos(a)], axis=-1)

    @property
    def length_scale_m(self) -> np.ndarray:
        """Size of the side: largest distance from the bogie pivot to a contact point or the rocker pivot, m, (...)."""
        q = self.bogie_pivot_m[..., None, :]
        d = np.linalg.norm(self.contact_points_m - q, axis=-1).max(axis=-1)
        return np.maximum(d, np.linalg.norm(self.rocker_pivot_m - self.bogie_pivot_m, axis=-1))

    def select(self, index) -> "PlanarSide":
        """The sub-batch ``index``: a numpy index (integers, slices, masks; no Ellipsis) over the batch axes."""
        return PlanarSide(self.contact_points_m[index], self.contact_angles_rad[index], self.bogie_pivot_m[index],
                          self.rocker_pivot_m[index], self.wheel_radius_m[index])


def _loads(side: PlanarSide, **loads) -> tuple[tuple[int, ...], list[np.ndarray]]:
    arrays = [_load(name, value) for name, value in loads.items()]
    try:
        shape = np.broadcast_shapes(side.batch_shape, *(a.shape for a in arrays))
    except ValueError as exc:
        raise StaticsError(
            f"the loads ({', '.join(f'{n} {a.shape}' for n, a in zip(loads, arrays))}) do not broadcast with the "
            f"side's batch shape {side.batch_shape}") from exc
    return shape, [np.broadcast_to(a, shape) for a in arrays]


class _Lever:
    """Positions relative to the bogie pivot, tangents and normals of a side, broadcast to ``shape``."""

    def __init__(self, side: PlanarSide, shape: tuple[int, ...]):
        q = side.bogie_pivot_m[..., None, :]
        self.rel = np.broadcast_to(side.contact_points_m - q, shape + (3, 2))       # p_i - q
        self.rocker = np.broadcast_to(side.rocker_pivot_m - side.bogie_pivot_m, shape + (2,))  # p_r - q
        self.t = np.broadcast_to(side.tangents, shape + (3, 2))
        self.n = np.broadcast_to(side.normals, shape + (3, 2))
        self.radius = np.broadcast_to(side.wheel_radius_m, shape)
        self.scale = np.broadcast_to(side.length_scale_m, shape)
        self.arm_t = _cross(self.rel, self.t)       # (p_i - q) x t_i
        self.arm_n = _cross(self.rel, self.n)       # (p_i - q) x n_i


def lever_arms_m(side: PlanarSide) -> tuple[np.ndarray, np.ndarray]:
    """The two signed lever arms whose product is ``det B`` (thesis B-7).

    Parameters
    ----------
    side : PlanarSide

    Returns
    -------
    rear_m : ndarray (...)
        ``d_1 = (p_1 - q) x n_1``: lever arm of the rear normal force about the bogie pivot, m; zero is B-8 (the
        rear normal force passes through the bogie joint).
    middle_m : ndarray (...)
        ``d_2 = (p_2 - p_3) x n_2``: lever arm of the middle normal force about the front contact point, m; zero
        is B-9 (the middle normal force passes through the front contact).
    """
    n = side.normals
    p = side.contact_points_m
    rear = _cross(p[..., 0, :] - side.bogie_pivot_m, n[..., 0, :])
    middle = _cross(p[..., 1, :] - p[..., 2, :], n[..., 1, :])
    return rear, middle


def equilibrium_matrices(side: PlanarSide, force_x_n, force_z_n, moment_y_nm) -> tuple[np.ndarray, np.ndarray]:
    """Equilibrium equations of one side, ``A [T1 T2 T3 N1 N2 N3] = b`` (thesis 3-27 to 3-31, B-1).

    Rows: force balance along x'' and z''; moment balance of the rocker about the bogie pivot (rear wheel and
    body load); moment balance of the bogie about the bogie pivot (middle and front wheels). Moment rows are
    counter-clockwise positive in the (x'' right, z'' up) picture, so ``A`` is the thesis's matrix of
    appendix B entry for entry.

    Parameters
    ----------
    side : PlanarSide
    force_x_n, force_z_n : array_like (...)
        Force of the body on the rocker at the rocker pivot, N (``force_z_n < 0`` under gravity).
    moment_y_nm : array_like (...)
        Moment of the body on the rocker about +y'' (nose-down positive), N m.

    Returns
    -------
    A : ndarray (..., 4, 6)
        Coefficients of ``[T1, T2, T3, N1, N2, N3]`` (N); rows 3 and 4 in m.
    b : ndarray (..., 4)
        ``[-Fx, -Fz, My - (p_r - q) x (Fx, Fz), 0]``: N, N, N m, N m.

    Raises
    ------
    StaticsError
        If a load is not finite or does not broadcast with the side's batch shape.
    """
    shape, (fx, fz, my) = _loads(side, force_x_n=force_x_n, force_z_n=force_z_n, moment_y_nm=moment_y_nm)
    g = _Lever(side, shape)
    a = np.zeros(shape + (4, 6))
    a[..., 0, :3] = g.t[..., 0]
    a[..., 0, 3:] = g.n[..., 0]
    a[..., 1, :3] = g.t[..., 1]
    a[..., 1, 3:] = g.n[..., 1]
    a[..., 2, 0] = g.arm_t[..., 0]
    a[..., 2, 3] = g.arm_n[..., 0]
    a[..., 3, 1:3] = g.arm_t[..., 1:]
    a[..., 3, 4:] = g.arm_n[..., 1:]
    b = np.zeros(shape + (4,))
    b[..., 0] = -fx
    b[..., 1] = -fz
    b[..., 2] = my - (g.rocker[..., 0] * fz - g.rocker[..., 1] * fx)
    return a, b


def _solve_given_t12(g: _Lever, t1, t2, rhs) -> np.ndarray:
    """``[T3, N1, N2, N3]`` from ``T1``, ``T2`` and the right-hand side ``rhs`` (..., 4) of the four rows.

    Row 3 alone gives ``N1``; rows 1, 2 give the front wheel force ``F3 = f - N2 n2``; row 4 then gives ``N2``
    with the lever arm ``d2 = (p2 - p3) x n2``. Divisions by zero lever arms give inf/NaN, masked by callers.
    """
    t, n = g.t, g.n
    n1 = (rhs[..., 2] - g.arm_t[..., 0] * t1) / g.arm_n[..., 0]
    f = (rhs[..., :2] - t1[..., None] * t[..., 0, :] - t2[..., None] * t[..., 1, :]
         - n1[..., None] * n[..., 0, :])
    d2 = _cross(g.rel[..., 1, :] - g.rel[..., 2, :], n[..., 1, :])
    n2 = (rhs[..., 3] - g.arm_t[..., 1] * t2 - _cross(g.rel[..., 2, :], f)) / d2
    f3 = f - n2[..., None] * n[..., 1, :]
    t3 = np.sum(f3 * t[..., 2, :], axis=-1)
    n3 = np.sum(f3 * n[..., 2, :], axis=-1)
    return np.stack([t3, n1, n2, n3], axis=-1)


@dataclass(frozen=True, eq=False)
class AffineSolution:
    """``[T3, N1, N2, N3] = matrix @ [T1, T2] + offset`` for one side (thesis 3-33, 3-34).

    Attributes
    ----------
    matrix : ndarray (..., 4, 2)
        The columns ``c'`` and ``d'`` of 3-34 (dimensionless); NaN where ``singular``.
    offset : ndarray (..., 4)
        The vector ``e'`` of 3-34, N; NaN where ``singular``.
    singular : ndarray of bool (...)
        ``B`` is singular (B-7): ``rear_singular | middle_singular``.
    rear_singular : ndarray of bool (...)
        B-8: the rear normal force passes through the bogie joint (``|d_1|`` below tolerance).
    middle_singular : ndarray of bool (...)
        B-9: the middle normal force passes through the front contact point (``|d_2|`` below tolerance).
    rear_lever_arm_m, middle_lever_arm_m : ndarray (...)
        ``d_1`` and ``d_2`` (see :func:`lever_arms_m`), m.
    determinant_m2 : ndarray (...)
        ``det B = d_1 d_2`` (B-7), m^2.
    """

    matrix: np.ndarray
    offset: np.ndarray
    singular: np.ndarray
    rear_singular: np.ndarray
    middle_singular: np.ndarray
    rear_lever_arm_m: np.ndarray
    middle_lever_arm_m: np.ndarray
    determinant_m2: np.ndarray

    def solve(self, t1_n, t2_n) -> np.ndarray:
        """``[T3, N1, N2, N3]`` (..., 4), N, for rear and middle traction forces ``t1_n``, ``t2_n`` (...)."""
        x = np.stack(np.broadcast_arrays(np.asarray(t1_n, float), np.asarray(t2_n, float)), axis=-1)
        return np.einsum("...ij,...j->...i", self.matrix, x) + self.offset

    def raise_if_singular(self) -> None:
        """Raise :class:`StaticsError` naming the singular configuration if any entry is singular."""
        if not np.any(self.singular):
            return
        where = np.argwhere(np.atleast_1d(self.singular))[0]
        idx = tuple(int(i) for i in where) if np.ndim(self.singular) else ()
        parts = []
        if np.asarray(self.rear_singular)[idx]:
            parts.append("the rear normal force passes through the bogie joint (thesis B-8; lever arm "
                         f"{float(np.asarray(self.rear_lever_arm_m)[idx]):.3g} m)")
        if np.asarray(self.middle_singular)[idx]:
            parts.append("the middle normal force passes through the front contact point (thesis B-9; lever arm "
                         f"{float(np.asarray(self.middle_lever_arm_m)[idx]):.3g} m)")
        at = f" at batch index {idx}" if idx else ""
        raise StaticsError(f"the side cannot be parametrised by (T1, T2){at}: " + " and ".join(parts)
                           + "; move the wheels or the pivots so that both lever arms are non-zero")


def affine_solution(side: PlanarSide, force_x_n, force_z_n, moment_y_nm, *,
                    singular_rtol: float = SINGULAR_RTOL, raise_on_singular: bool | None = None) -> AffineSolution:
    """Express ``T3, N1, N2, N3`` as affine functions of ``T1, T2`` (thesis 3-33, 3-34, B-2 to B-9).

    Parameters
    ----------
    side : PlanarSide
    force_x_n, force_z_n, moment_y_nm : array_like (...)
        Body load on the rocker (see the module docstring), N, N, N m.
    singular_rtol : float, optional
        A lever arm ``|d_1|`` or ``|d_2|`` at most ``singular_rtol * side.length_scale_m`` makes the entry
        singular.
    raise_on_singular : bool, optional
        Raise :class:`StaticsError` for a singular entry. Default: raise for an unbatched problem (scalar
        convenience), flag in batch mode.

    Returns
    -------
    AffineSolution
        Singular entries are flagged and hold NaN.

    Raises
    ------
    StaticsError
        For a singular configuration when raising (see ``raise_on_singular``), naming which one; for
        non-finite or non-broadcasting loads; for a negative or non-finite ``singular_rtol``.
    """
    singular_rtol = _non_negative(singular_rtol, "singular_rtol")
    a, b = equilibrium_matrices(side, force_x_n, force_z_n, moment_y_nm)
    shape = b.shape[:-1]
    g = _Lever(side, shape)
    d1 = g.arm_n[..., 0]
    d2 = _cross(g.rel[..., 1, :] - g.rel[..., 2, :], g.n[..., 1, :])
    tol = singular_rtol * g.scale
    rear = np.abs(d1) <= tol
    middle = np.abs(d2) <= tol
    singular = rear | middle
    zero = np.zeros(shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        offset = _solve_given_t12(g, zero, zero, b)
        col1 = _solve_given_t12(g, zero + 1.0, zero, np.zeros_like(b))
        col2 = _solve_given_t12(g, zero, zero + 1.0, np.zeros_like(b))
    matrix = np.stack([col1, col2], axis=-1)
    matrix = np.where(singular[..., None, None], np.nan, matrix)
    offset = np.where(singular[..., None], np.nan, offset)
    sol = AffineSolution(matrix=matrix, offset=offset, singular=singular, rear_singular=rear,
                         middle_singular=middle, rear_lever_arm_m=d1, middle_lever_arm_m=d2,
                         determinant_m2=d1 * d2)
    if raise_on_singular or (raise_on_singular is None and shape == ()):
        sol.raise_if_singular()
    return sol


# ---------------------------------------------------------------------------------------------------- response
class WheelState(enum.IntEnum):
    """Contact state of a wheel in :func:`planar_response`."""

    STICK = 0          #: rolls without slipping: ``T = tau / r``
    SLIP_FORWARD = 1   #: spins forward faster than it rolls: ``T = +mu_d N``
    SLIP_BACKWARD = 2  #: spins backward: ``T = -mu_d N``
    LIFTED = 3         #: off the ground: ``T = N = 0``


@dataclass(frozen=True, eq=False)
class PlanarResponse:
    """Quasi-static response of one side to given wheel torques (thesis 4.2).

    Attributes
    ----------
    normal_forces_n : ndarray (..., 3)
        ``N_1..N_3``, N (zero on lifted wheels).
    traction_forces_n : ndarray (..., 3)
        ``T_1..T_3``, N: ``tau / r`` sticking, ``+-mu_d N`` slipping, zero lifted.
    body_force_x_n : ndarray (...)
        Force along x'' the body applies to the rocker to hold the side (the side pushes the body forward with
        ``-body_force_x_n``), N.
    wheel_states : ndarray of int8 (..., 3)
        :class:`WheelState` values.
    wheel_angular_acceleration_rad_s2 : ndarray (..., 3) or None
        ``(tau - r T) / I`` for slipping and lifted wheels, zero for sticking ones (4-5); None when no wheel
        inertia was given.
    unbalanced_moment_nm : ndarray (..., 2)
        Net moment about +y'' on the rocker and on the bogie, both about the bogie pivot, from every force on
        the link, N m: zero (to rounding) unless a wheel is lifted, when the link that lost its support starts
        to turn.
    consistent : ndarray of bool (...)
        The returned states satisfy every consistency condition (see the module docstring).
    n_consistent : ndarray of int (...) or None
        Number of consistent state combinations (1 when the answer is unique); only computed when
        :func:`planar_response` is called with ``count_consistent=True``, None otherwise.
    """

    normal_forces_n: np.ndarray
    traction_forces_n: np.ndarray
    body_force_x_n: np.ndarray
    wheel_states: np.ndarray
    wheel_angular_acceleration_rad_s2: np.ndarray | None
    unbalanced_moment_nm: np.ndarray
    consistent: np.ndarray
    n_consistent: np.ndarray | None


_LAW_LAMBDA = np.array([0.0, 1.0, -1.0, 0.0])   # traction per mu_d N: stick, slip+, slip-, contact without traction
_ZERO_LAW = 3                                      # law of a lifted wheel put back in contact (hypothesis)


def _kept_rows(contact: tuple[int, ...]) -> tuple[int, ...]:
    """Balances kept (0: z'' force, 1: rocker moment, 2: bogie moment) when only ``contact`` wheels touch."""
    c = set(contact)
    rows = []
    if c:
        rows.append(0)
    if 0 in c and (1 in c or 2 in c):
        rows.append(1)
    if {1, 2} <= c:
        rows.append(2)
    return tuple(rows)


def _det_solve(k: np.ndarray, rhs: np.ndarray):
    """Solve ``k x = rhs`` for ``k`` (m, m, ...) and ``rhs`` (m, ...), m in 1..3, by Cramer's rule.

    Returns ``x`` (m, ...) and a mask of well-posed systems (``|det|`` above ``1e-12`` times the product of the
    column norms); ill-posed entries of ``x`` are meaningless.
    """
    m = k.shape[0]
    scale = np.prod(np.sqrt(np.sum(k * k, axis=0)), axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        if m == 1:
            det = k[0, 0]
            x = rhs / det
        elif m == 2:
            det = k[0, 0] * k[1, 1] - k[0, 1] * k[1, 0]
            x = np.stack([rhs[0] * k[1, 1] - k[0, 1] * rhs[1], k[0, 0] * rhs[1] - rhs[0] * k[1, 0]]) / det
        else:
            c0 = k[1, 1] * k[2, 2] - k[1, 2] * k[2, 1]
            c1 = k[1, 2] * k[2, 0] - k[1, 0] * k[2, 2]
            c2 = k[1, 0] * k[2, 1] - k[1, 1] * k[2, 0]
            det = k[0, 0] * c0 + k[0, 1] * c1 + k[0, 2] * c2
            x0 = (rhs[0] * c0 + k[0, 1] * (k[1, 2] * rhs[2] - rhs[1] * k[2, 2])
                  + k[0, 2] * (rhs[1] * k[2, 1] - k[1, 1] * rhs[2]))
            x1 = (k[0, 0] * (rhs[1] * k[2, 2] - k[1, 2] * rhs[2]) + rhs[0] * c1
                  + k[0, 2] * (k[1, 0] * rhs[2] - rhs[1] * k[2, 0]))
            x2 = (k[0, 0] * (k[1, 1] * rhs[2] - rhs[1] * k[2, 1])
                  + k[0, 1] * (rhs[1] * k[2, 0] - k[1, 0] * rhs[2]) + rhs[0] * c2)
            x = np.stack([x0, x1, x2]) / det
    ok = np.abs(det) > 1e-12 * scale
    return x, ok


class _Coefficients:
    """Per-side coefficients of the reduced balances, batch last: ``kN N + kT T = r0`` row by row.

    Rows: z'' force, rocker moment and bogie moment about the bogie pivot, with ``force_x_n`` eliminated
    through the x'' balance. ``kN``, ``kT`` are (3 rows, 3 wheels, b); ``r0``, ``t_stick``, ``mu_s``, ``mu_d``
    are (3, b); ``eps`` is (b,).
    """

    def __init__(self, kN, kT, r0, t_stick, mu_s, mu_d, eps):
        self.kN, self.kT, self.r0, self.t_stick, self.mu_s, self.mu_d, self.eps = kN, kT, r0, t_stick, mu_s, mu_d, eps

    def take(self, idx) -> "_Coefficients":
        return _Coefficients(self.kN[..., idx], self.kT[..., idx], self.r0[..., idx], self.t_stick[..., idx],
                             self.mu_s[..., idx], self.mu_d[..., idx], self.eps[idx])

    def solve(self, contact: tuple[int, ...], laws: np.ndarray):
        """Normal forces of the ``contact`` wheels for each row of ``laws`` (L, m): returns (m, L, b), (L, b)."""
        rows = _kept_rows(contact)
        m, nlaw, b = len(contact), len(laws), self.eps.shape[0]
        lam = _LAW_LAMBDA[laws]
        stick = (laws == 0).astype(float)
        k = np.empty((m, m, nlaw, b))
        rhs = np.empty((m, nlaw, b))
        for a, e in enumerate(rows):
            rhs[a] = self.r0[e]
            for j, i in enumerate(contact):
                k[a, j] = self.kN[e, i] + lam[:, j, None] * (self.mu_d[i] * self.kT[e, i])
                rhs[a] -= stick[:, j, None] * (self.kT[e, i] * self.t_stick[i])
        return _det_solve(k, rhs)


_STATE_COMBOS = tuple(itertools.product(range(4), repeat=3))


def _preference(states) -> int:
    lifted = sum(s == WheelState.LIFTED for s in states)
    slipping = sum(s in (WheelState.SLIP_FORWARD, WheelState.SLIP_BACKWARD) for s in states)
    return 4 * lifted + slipping


def _build_groups():
    """State combinations grouped by preference (fewest lifted, then fewest slipping), in enumeration order.

    Each group is ``(combos, solves, plan)``: the combination indices; per contact set, the contact-law rows
    to solve (those of the combinations and the hypotheses of their lifted wheels: the contact set with the
    wheel added, that wheel carrying no traction); and per combination the keys to read them back.
    """
    keys = sorted({_preference(c) for c in _STATE_COMBOS})
    groups = []
    for key in keys:
        combos = [c for c in range(len(_STATE_COMBOS)) if _preference(_STATE_COMBOS[c]) == key]
        solves = {}
        plan = []
        for c in combos:
            states = tuple(int(v) for v in _STATE_COMBOS[c])
            contact = tuple(i for i in range(3) if states[i] != _LIFTED)
            laws = tuple(states[i] for i in contact)
            if contact:
                solves.setdefault(contact, set()).add(laws)
            checks = []
            for i in range(3):
                if states[i] == _LIFTED:
                    hyp = tuple(sorted(contact + (i,)))
                    hlaws = tuple(_ZERO_LAW if w == i else states[w] for w in hyp)
                    solves.setdefault(hyp, set()).add(hlaws)
                    checks.append((i, _LIFTED, (hyp, hlaws), hyp.index(i)))
                else:
                    checks.append((i, states[i], None, None))
            plan.append((contact, laws, checks))
        groups.append((combos, {k: sorted(v) for k, v in solves.items()}, plan))
    return groups


_STICK, _SLIP_FORWARD, _SLIP_BACKWARD, _LIFTED = (int(s) for s in WheelState)
_GROUPS = _build_groups()


def _group_violations(coef: _Coefficients, solves, plan):
    """Normal forces (L, 3, b) and per-wheel violations (L, 3, b), N, of the combinations of one group."""
    b = coef.eps.shape[0]
    table = {}
    for contact, laws in solves.items():
        x, ok = coef.solve(contact, np.array(laws, dtype=int).reshape(len(laws), len(contact)))
        for l, law in enumerate(laws):
            table[contact, law] = (x[:, l], ok[l])
    normal = np.zeros((len(plan), 3, b))
    violation = np.empty((len(plan), 3, b))
    for c_pos, (contact, laws, checks) in enumerate(plan):
        bad = None
        if contact:
            x, ok = table[contact, laws]
            normal[c_pos, list(contact)] = x
            bad = ~ok
        for i, s, hyp_key, hyp_pos in checks:
            ni = normal[c_pos, i]
            if s == _STICK:
                v = np.maximum(np.abs(coef.t_stick[i]) - coef.mu_s[i] * ni, -ni)
            elif s == _LIFTED:
                xh, okh = table[hyp_key]
                v = np.where(okh, xh[hyp_pos], np.inf)
            else:
                sign = 1.0 if s == _SLIP_FORWARD else -1.0
                v = np.maximum(-ni, coef.mu_d[i] * ni - sign * coef.t_stick[i])
            violation[c_pos, i] = np.maximum(v, 0.0)
        if bad is not None and bad.any():
            violation[c_pos][:, bad] = np.inf
            normal[c_pos][:, bad] = 0.0
    return normal, violation


def planar_response(side: PlanarSide, torques_nm, force_z_n, moment_y_nm, *, mu_static, mu_dynamic,
                    wheel_inertia_kgm2=None, rtol: float = CONSISTENCY_RTOL,
                    count_consistent: bool = False) -> PlanarResponse:
    """Normal and traction forces, body force and wheel states for given wheel torques (thesis 4.2, exact).

    Solves the four balances 3-27 to 3-30 with ``force_x_n`` and ``N_1..N_3`` unknown (4-1) for the
    combinations of wheel states (stick, slip forward, slip backward, lifted) in order of preference (fewest
    lifted, then fewest slipping wheels) and returns the first consistent one (module docstring). Unlike the
    thesis's algorithm, which lowers a slipping wheel's traction in small steps until ``|T| = mu N``, a
    slipping wheel here carries exactly ``mu_d N`` (the stepwise lowering can also overshoot when two slips are
    coupled, leaving a wheel inside its friction cone with a traction that is neither ``tau / r`` nor
    ``mu N``).

    Parameters
    ----------
    side : PlanarSide
    torques_nm : array_like (..., 3)
        Wheel torques ``tau_1..tau_3`` applied by the motors, N m (positive drives forward).
    force_z_n, moment_y_nm : array_like (...)
        Body load on the rocker (module docstring): force along z'' (negative under gravity), N, and moment
        about +y'', N m.
    mu_static, mu_dynamic : array_like, broadcastable to (..., 3)
        Static and kinetic friction coefficients per wheel, ``0 <= mu_dynamic <= mu_static`` (a scalar for all
        wheels; one value per side as shape (..., 1)).
    wheel_inertia_kgm2 : array_like, broadcastable to (..., 3), optional
        Wheel inertias about their axles, kg m^2 (> 0), for the angular accelerations (4-5).
    rtol : float, optional
        Consistency tolerance relative to the side's force scale ``max(|Fz|, |My| / size, |tau| / r)``.
    count_consistent : bool, optional
        Also check every combination and report how many are consistent (``n_consistent``); slower.

    Returns
    -------
    PlanarResponse

    Raises
    ------
    StaticsError
        For non-finite inputs, shapes that do not broadcast, negative friction coefficients,
        ``mu_dynamic > mu_static``, non-positive inertias or a bad ``rtol``.
    """
    rtol = _non_negative(rtol, "rtol")
    tau = _real_array(torques_nm, "torques_nm", tail=(3,))
    shape, (fz, my) = _loads(side, force_z_n=force_z_n, moment_y_nm=moment_y_nm)
    try:
        shape = np.broadcast_shapes(shape, tau.shape[:-1])
    except ValueError as exc:
        raise StaticsError(f"torques_nm of shape {tau.shape} does not broadcast with the batch shape {shape}") from exc

    def per_wheel(name, value):
        return _broadcast(name, _real_array(value, name), shape + (3,))

    mu_s = per_wheel("mu_static", mu_static)
    mu_d = per_wheel("mu_dynamic", mu_dynamic)
    if np.any(mu_d < 0.0) or np.any(mu_s < 0.0):
        raise StaticsError("friction coefficients must be >= 0")
    if np.any(mu_d > mu_s):
        raise StaticsError("mu_dynamic must not exceed mu_static (kinetic friction is at most static friction)")
    inertia = None
    if wheel_inertia_kgm2 is not None:
        inertia = per_wheel("wheel_inertia_kgm2", wheel_inertia_kgm2)
        if np.any(inertia <= 0.0):
            raise StaticsError("wheel_inertia_kgm2 must be > 0")

    g = _Lever(side, shape)
    bsize = int(np.prod(shape, dtype=int))

    def flat(arr, tail=()):
        return np.ascontiguousarray(np.broadcast_to(arr, shape + tail).reshape((bsize,) + tail))

    tau_f = flat(tau, (3,)).T                              # (3, B)
    radius = flat(g.radius)
    fz_f, my_f = flat(fz), flat(my)
    mu_s_f, mu_d_f = flat(mu_s, (3,)).T, flat(mu_d, (3,)).T
    t, n, rel, rock = flat(g.t, (3, 2)), flat(g.n, (3, 2)), flat(g.rel, (3, 2)), flat(g.rocker, (2,))
    arm_t, arm_n = flat(g.arm_t, (3,)), flat(g.arm_n, (3,))

    # Balances with force_x_n eliminated: sum_i kN[e, i] N_i + kT[e, i] T_i = r0[e].
    kN = np.zeros((3, 3, bsize))
    kT = np.zeros((3, 3, bsize))
    kN[0] = n[:, :, 1].T
    kT[0] = t[:, :, 1].T
    kN[1] = rock[:, 1] * n[:, :, 0].T
    kT[1] = rock[:, 1] * t[:, :, 0].T
    kN[1, 0] += arm_n[:, 0]
    kT[1, 0] += arm_t[:, 0]
    kN[2, 1:] = arm_n[:, 1:].T
    kT[2, 1:] = arm_t[:, 1:].T
    r0 = np.stack([-fz_f, my_f - rock[:, 0] * fz_f, np.zeros(bsize)])
    t_stick = tau_f / radius
    scale = np.maximum.reduce([np.abs(fz_f), np.abs(my_f) / np.maximum(flat(g.scale), _TINY),
                               np.max(np.abs(t_stick), axis=0)])
    coef = _Coefficients(kN, kT, r0, t_stick, mu_s_f, mu_d_f, rtol * np.maximum(scale, _TINY))

    chosen = np.full(bsize, -1)
    n_best = np.zeros((bsize, 3))
    fallback = np.zeros(bsize, dtype=int)
    fallback_n = np.zeros((bsize, 3))
    fallback_v = np.full(bsize, np.inf)
    n_consistent = np.zeros(bsize, dtype=int)
    todo = np.arange(bsize)
    for combos, solves, plan in _GROUPS:
        if todo.size == 0:
            break
        sub = coef.take(todo) if todo.size < bsize else coef
        normal, violation = _group_violations(sub, solves, plan)
        ok = np.all(violation <= sub.eps, axis=1)                     # (L, b)
        if count_consistent:
            n_consistent[todo] += ok.sum(axis=0)
        first = np.argmax(ok, axis=0)
        hit = ok[first, np.arange(todo.size)] & (chosen[todo] < 0)
        rows = todo[hit]
        chosen[rows] = np.asarray(combos)[first[hit]]
        n_best[rows] = normal[first[hit], :, np.flatnonzero(hit)]
        total = np.sum(np.minimum(violation, 1e300), axis=1)         # (L, b)
        low = np.argmin(total, axis=0)
        low_v = total[low, np.arange(todo.size)]
        better = low_v < fallback_v[todo]
        fallback[todo[better]] = np.asarray(combos)[low[better]]
        fallback_n[todo[better]] = normal[low[better], :, np.flatnonzero(better)]
        fallback_v[todo[better]] = low_v[better]
        if not count_consistent:
            todo = todo[~hit]
    consistent = chosen >= 0
    chosen = np.where(consistent, chosen, fallback)
    n_best = np.where(consistent[:, None], n_best, fallback_n)

    states_best = np.array(_STATE_COMBOS, dtype=np.int8)[chosen]           # (B, 3)
    slip_sign = np.where(states_best == WheelState.SLIP_FORWARD, 1.0,
                         np.where(states_best == WheelState.SLIP_BACKWARD, -1.0, 0.0))
    traction = np.where(states_best == WheelState.STICK, t_stick.T, slip_sign * mu_d_f.T * n_best)
    traction = np.where(states_best == WheelState.LIFTED, 0.0, traction)
    n_best = np.where(states_best == WheelState.LIFTED, 0.0, n_best)
    force = traction[..., None] * t + n_best[..., None] * n               # (B, 3, 2) ground on wheels
    fx = -np.sum(force[..., 0], axis=-1)
    rocker_ccw = _cross(rel[:, 0], force[:, 0]) + (rock[:, 0] * fz_f - rock[:, 1] * fx) - my_f
    bogie_ccw = _cross(rel[:, 1], force[:, 1]) + _cross(rel[:, 2], force[:, 2])
    unbalanced = -np.stack([rocker_ccw, bogie_ccw], axis=-1)

    accel = None
    if inertia is not None:
        accel = np.where(states_best == WheelState.STICK, 0.0,
                         (tau_f.T - radius[:, None] * traction) / flat(inertia, (3,)))
        accel = accel.reshape(shape + (3,))
    return PlanarResponse(
        normal_forces_n=n_best.reshape(shape + (3,)),
        traction_forces_n=traction.reshape(shape + (3,)),
        body_force_x_n=fx.reshape(shape),
        wheel_states=states_best.reshape(shape + (3,)),
        wheel_angular_acceleration_rad_s2=accel,
        unbalanced_moment_nm=unbalanced.reshape(shape + (2,)),
        consistent=consistent.reshape(shape),
        n_consistent=n_consistent.reshape(shape) if count_consistent else None,
    )


# ---------------------------------------------------------------------------------------------------- one side, fast
@dataclass(frozen=True, slots=True)
class SideResponse:
    """Quasi-static response of one side to given wheel torques, from :func:`planar_response_one`.

    The fields are those of :class:`PlanarResponse` for a single side, as plain Python floats and tuples
    (rear, middle, front).

    Attributes
    ----------
    normal_forces_n : tuple of 3 float
        ``N_1..N_3``, N (zero on lifted wheels).
    traction_forces_n : tuple of 3 float
        ``T_1..T_3``, N: ``tau / r`` sticking, ``+-mu_d N`` slipping, zero lifted.
    body_force_x_n : float
        Force along x'' the body applies to the rocker to hold the side, N.
    wheel_states : tuple of 3 WheelState
        States of the wheels; pass them back as ``hint`` at the next step.
    wheel_angular_acceleration_rad_s2 : tuple of 3 float or None
        ``(tau - r T) / I`` for slipping and lifted wheels, zero for sticking ones (4-5); None without inertia.
    unbalanced_moment_nm : tuple of 2 float
        Net moment about +y'' on the rocker and on the bogie, about the bogie pivot, N m.
    consistent : bool
        The returned states satisfy every consistency condition (module docstring).
    """

    normal_forces_n: tuple[float, float, float]
    traction_forces_n: tuple[float, float, float]
    body_force_x_n: float
    wheel_states: tuple[WheelState, WheelState, WheelState]
    wheel_angular_acceleration_rad_s2: tuple[float, float, float] | None
    unbalanced_moment_nm: tuple[float, float]
    consistent: bool


def _scalar_plans():
    """Per state combination, in order of preference, what :func:`planar_response_one` solves and checks.

    Returns ``(plans, specs, rank)``: ``plans[k] = (combo, states, solve_id, checks, mask)`` with ``checks``
    a tuple of ``(wheel, state, id, position)`` (for a lifted wheel, ``id`` is the solve of its hypothesis and
    ``position`` the wheel's place in it; otherwise ``position`` is its place in the combination's contact
    set); ``mask`` has bit ``2 i`` set when wheel ``i`` slips forward, ``2 i + 1`` backward;
    ``specs[id] = (rows, contact, laws, sticking)`` with ``sticking`` the wheels whose traction is ``tau / r``;
    ``rank[combo]`` the position of a combination (index into ``_STATE_COMBOS``) in ``plans``.
    """
    ids, specs = {}, []

    def solve_id(contact, laws):
        key = (contact, laws)
        if key not in ids:
            ids[key] = len(specs)
            specs.append((_kept_rows(contact), contact, laws,
                          tuple(i for i, law in zip(contact, laws) if law == _STICK)))
        return ids[key]

    plans, rank = [], {}
    for combos, _, plan in _GROUPS:
        for combo, (contact, laws, checks) in zip(combos, plan):
            sid = solve_id(contact, laws) if contact else None
            rows = []
            for i, s, hyp_key, hyp_pos in checks:
                if s == _LIFTED:
                    rows.append((i, s, solve_id(*hyp_key), hyp_pos))
                else:
                    rows.append((i, s, sid, contact.index(i)))
            states = tuple(WheelState(int(v)) for v in _STATE_COMBOS[combo])
            mask = sum(1 << (2 * i + (s == _SLIP_BACKWARD)) for i, s in enumerate(states)
                       if s in (_SLIP_FORWARD, _SLIP_BACKWARD))
            rank[combo] = len(plans)
            plans.append((combo, states, sid, tuple(rows), mask))
    return tuple(plans), tuple(specs), rank


_PLANS, _SPECS, _RANK = _scalar_plans()


def _one_side_inputs(points_m, angles_rad, bogie_pivot_m, rocker_pivot_m, radius_m, torques_nm, force_z_n,
                     moment_y_nm):
    """Check the geometry and loads of :func:`planar_response_one` and return them as 19 floats."""
    try:
        (p1x, p1z), (p2x, p2z), (p3x, p3z) = points_m
        a1, a2, a3 = angles_rad
        qx, qz = bogie_pivot_m
        rx, rz = rocker_pivot_m
        t1, t2, t3 = torques_nm
        values = (float(p1x), float(p1z), float(p2x), float(p2z), float(p3x), float(p3z), float(a1),
                  float(a2), float(a3), float(qx), float(qz), float(rx), float(rz), float(radius_m),
                  float(t1), float(t2), float(t3), float(force_z_n), float(moment_y_nm))
    except (TypeError, ValueError):
        values = None
    if values is None or not math.isfinite(math.fsum(values)):
        # Slow path: name what is wrong (a huge but finite sum that overflows passes through).
        try:
            rows = [tuple(row) for row in points_m]
        except TypeError as exc:
            raise StaticsError(f"points_m must be three (x, z) pairs; got {points_m!r}") from exc
        if len(rows) != 3:
            raise StaticsError(f"points_m must be three (x, z) pairs; got {len(rows)} rows")
        named = [_real_tuple(row, f"points_m[{k}]", 2) for k, row in enumerate(rows)]
        named += [_real_tuple(angles_rad, "angles_rad", 3),
                  _real_tuple(bogie_pivot_m, "bogie_pivot_m", 2),
                  _real_tuple(rocker_pivot_m, "rocker_pivot_m", 2),
                  (_real(radius_m, "radius_m"),),
                  _real_tuple(torques_nm, "torques_nm", 3),
                  (_real(force_z_n, "force_z_n"),),
                  (_real(moment_y_nm, "moment_y_nm"),)]
        values = tuple(v for vals in named for v in vals)
    if not values[13] > 0.0:
        raise StaticsError(f"radius_m must be > 0; got {values[13]!r}")
    return values


def planar_response_one(points_m, angles_rad, bogie_pivot_m, rocker_pivot_m, radius_m, torques_nm, force_z_n,
                        moment_y_nm, mu_static, mu_dynamic, wheel_inertia_kgm2=None, hint=None, *,
                        rtol: float = CONSISTENCY_RTOL) -> SideResponse:
    """:func:`planar_response` for one side, with plain Python floats in and out (a path for single-rover loops).

    Checks its inputs and runs :func:`side_response_kernel` (the numba-compiled one once
    :func:`compiled_side_response` has built it in this process, else the same function as Python): the same
    equations, consistency tests, tolerances and order of preference as :func:`planar_response`, with the
    arithmetic following it operation for operation, so the answers are identical. The per-side coefficients are
    formed once, each state combination's system (at most 3 x 3) is solved by Cramer's rule in scalars, a solve
    shared by several combinations is done once, and a combination whose slip opposes its wheel's torque by more
    than the tolerance is skipped, since it cannot be consistent. When no combination is consistent, every one is
    evaluated for the least-violation answer.

    Parameters
    ----------
    points_m : sequence of 3 (x, z) pairs
        Rear, middle and front contact points ``p_i`` in the side plane, m.
    angles_rad : sequence of 3 float
        Ground angles ``a_i`` under the wheels, rad.
    bogie_pivot_m, rocker_pivot_m : sequence of 2 float
        Rocker-bogie joint ``q`` and rocker-body joint ``p_r`` (x'', z''), m.
    radius_m : float
        Wheel radius, m (> 0).
    torques_nm : sequence of 3 float
        Wheel torques, N m (positive drives forward).
    force_z_n, moment_y_nm : float
        Body load on the rocker: force along z'' (negative under gravity), N, and moment about +y'', N m.
    mu_static, mu_dynamic : float or sequence of 1 or 3 float
        Static and kinetic friction coefficients, ``0 <= mu_dynamic <= mu_static``.
    wheel_inertia_kgm2 : float or sequence of 1 or 3 float, optional
        Wheel inertias about their axles, kg m^2 (> 0), for the angular accelerations.
    hint : sequence of 3 WheelState (or int), optional
        A guess of the states, typically the previous step's ``wheel_states``: that combination is examined
        first, then only those preferred to it if it is consistent, else the rest in order. The answer does
        not depend on the hint; it saves work when the hint is right and the answer is rare in the order of
        preference (slipping or lifted wheels). Default: the order of preference (all wheels sticking first).
    rtol : float, optional
        Consistency tolerance relative to the side's force scale, as in :func:`planar_response`.

    Returns
    -------
    SideResponse

    Raises
    ------
    StaticsError
        For wrong shapes, non-numbers or non-finite values, a non-positive radius or inertia, negative friction
        coefficients, ``mu_dynamic > mu_static``, a bad ``rtol`` or a ``hint`` that is not three wheel states.
    """
    (p1x, p1z, p2x, p2z, p3x, p3z, a1, a2, a3, qx, qz, rx, rz, radius, tau1, tau2, tau3, fz, my) = \
        _one_side_inputs(points_m, angles_rad, bogie_pivot_m, rocker_pivot_m, radius_m, torques_nm, force_z_n,
                         moment_y_nm)
    ms1, ms2, ms3 = _per_wheel(mu_static, "mu_static")
    md1, md2, md3 = _per_wheel(mu_dynamic, "mu_dynamic")
    mu_s = (ms1, ms2, ms3)
    mu_d = (md1, md2, md3)
    if not math.isfinite(ms1 + ms2 + ms3 + md1 + md2 + md3) and not all(map(math.isfinite, mu_s + mu_d)):
        raise StaticsError("friction coefficients must be finite")
    if md1 < 0.0 or md2 < 0.0 or md3 < 0.0 or ms1 < 0.0 or ms2 < 0.0 or ms3 < 0.0:
        raise StaticsError("friction coefficients must be >= 0")
    if md1 > ms1 or md2 > ms2 or md3 > ms3:
        raise StaticsError("mu_dynamic must not exceed mu_static (kinetic friction is at most static friction)")
    inertia = None
    if wheel_inertia_kgm2 is not None:
        inertia = _per_wheel(wheel_inertia_kgm2, "wheel_inertia_kgm2")
        if not all(math.isfinite(v) for v in inertia):
            raise StaticsError("wheel_inertia_kgm2 must be finite")
        if not (inertia[0] > 0.0 and inertia[1] > 0.0 and inertia[2] > 0.0):
            raise StaticsError("wheel_inertia_kgm2 must be > 0")
    rtol = _non_negative(rtol, "rtol")
    combo = -1
    if hint is not None:
        try:
            h1, h2, h3 = hint
            h1, h2, h3 = int(h1), int(h2), int(h3)
        except (TypeError, ValueError) as exc:
            raise StaticsError(f"hint must be three wheel states (WheelState values 0 to 3); got {hint!r}") from exc
        if not (0 <= h1 <= 3 and 0 <= h2 <= 3 and 0 <= h3 <= 3):
            raise StaticsError(f"hint must be three wheel states (WheelState values 0 to 3); got {hint!r}")
        combo = 16 * h1 + 4 * h2 + h3
    i1, i2, i3 = inertia if inertia is not None else (1.0, 1.0, 1.0)
    kernel = _compiled_state.get("kernel") or side_response_kernel
    out = kernel(p1x, p1z, p2x, p2z, p3x, p3z, a1, a2, a3, qx, qz, rx, rz, radius, tau1, tau2, tau3, fz, my,
                 ms1, ms2, ms3, md1, md2, md3, i1, i2, i3, combo, float(rtol))
    out = tuple(float(v) for v in out)
    states = (WheelState(int(out[7])), WheelState(int(out[8])), WheelState(int(out[9])))
    accel = (out[10], out[11], out[12]) if inertia is not None else None
    return SideResponse((out[0], out[1], out[2]), (out[3], out[4], out[5]), out[6], states, accel,
                        (out[13], out[14]), out[15] == 1.0)


# -------------------------------------------------------------------------------------------------- one side, compiled
def _kernel_tables():
    """:data:`_PLANS` and :data:`_SPECS` as integer arrays for :func:`side_response_kernel`.

    Returns ``(plans, checks, specs)``: ``plans[k] = (states..., solve id or -1, slip mask)`` (64, 5) in order
    of preference; ``checks[k, i] = (state, solve id, position)`` (64, 3, 3) per wheel as in ``_PLANS``;
    ``specs[sid] = (m, rows (3), contact (3), laws (3), sticking flags (3))`` (S, 13), unused places -1.
    """
    plans = np.full((len(_PLANS), 5), -1, dtype=np.int64)
    checks = np.full((len(_PLANS), 3, 3), -1, dtype=np.int64)
    for k, (_, states, sid, rows, mask) in enumerate(_PLANS):
        plans[k, :3] = [int(s) for s in states]
        plans[k, 3] = -1 if sid is None else sid
        plans[k, 4] = mask
        for i, s, cid, pos in rows:
            checks[k, i] = (s, cid, pos)
    specs = np.full((len(_SPECS), 13), -1, dtype=np.int64)
    for sid, (rows, contact, laws, sticking) in enumerate(_SPECS):
        m = len(contact)
        specs[sid, 0] = m
        specs[sid, 1:1 + len(rows)] = rows
        specs[sid, 4:4 + m] = contact
        specs[sid, 7:7 + m] = laws
        specs[sid, 10:13] = [1 if i in sticking else 0 for i in range(3)]
    rank = np.array([_RANK[c] for c in range(len(_STATE_COMBOS))], dtype=np.int64)
    for arr in (plans, checks, specs, rank):
        arr.setflags(write=False)
    return plans, checks, specs, rank


_K_PLANS, _K_CHECKS, _K_SPECS, _K_RANK = _kernel_tables()
#: Length of the tuple returned by :func:`side_response_kernel`.
SIDE_KERNEL_OUTPUTS = 16


def _kernel_solve(sid, cols, r0, stick_rhs, flag, sol):
    """Solve the system of spec ``sid`` (as ``planar_response_one``'s ``solve``) into ``sol[sid]``; ``flag[sid]``
    becomes 2 (solved) or 1 (ill-posed). Returns whether it is well posed."""
    spec = _K_SPECS[sid]
    m = spec[0]
    if m == 3:
        l0, l1, l2 = spec[7], spec[8], spec[9]
        k00, k10, k20 = cols[0, l0, 0], cols[0, l0, 1], cols[0, l0, 2]
        k01, k11, k21 = cols[1, l1, 0], cols[1, l1, 1], cols[1, l1, 2]
        k02, k12, k22 = cols[2, l2, 0], cols[2, l2, 1], cols[2, l2, 2]
        b0, b1, b2 = r0[0], r0[1], r0[2]
        for i in range(3):
            if spec[10 + i] == 1:
                b0 -= stick_rhs[i, 0]
                b1 -= stick_rhs[i, 1]
                b2 -= stick_rhs[i, 2]
        d0 = k11 * k22 - k12 * k21
        d1 = k12 * k20 - k10 * k22
        d2 = k10 * k21 - k11 * k20
        det = k00 * d0 + k01 * d1 + k02 * d2
        size = (math.sqrt(k00 * k00 + k10 * k10 + k20 * k20) * math.sqrt(k01 * k01 + k11 * k11 + k21 * k21)
                * math.sqrt(k02 * k02 + k12 * k12 + k22 * k22))
        if not abs(det) > 1e-12 * size:
            flag[sid] = 1
            return False
        sol[sid, 0] = (b0 * d0 + k01 * (k12 * b2 - b1 * k22) + k02 * (b1 * k21 - k11 * b2)) / det
        sol[sid, 1] = (k00 * (b1 * k22 - k12 * b2) + b0 * d1 + k02 * (k10 * b2 - b1 * k20)) / det
        sol[sid, 2] = (k00 * (k11 * b2 - b1 * k21) + k01 * (b1 * k20 - k10 * b2) + b0 * d2) / det
    elif m == 2:
        e0, e1 = spec[1], spec[2]
        i0, i1 = spec[4], spec[5]
        l0, l1 = spec[7], spec[8]
        k00, k10, k01, k11 = cols[i0, l0, e0], cols[i0, l0, e1], cols[i1, l1, e0], cols[i1, l1, e1]
        b0, b1 = r0[e0], r0[e1]
        for i in range(3):
            if spec[10 + i] == 1:
                b0 -= stick_rhs[i, e0]
                b1 -= stick_rhs[i, e1]
        det = k00 * k11 - k01 * k10
        size = math.sqrt(k00 * k00 + k10 * k10) * math.sqrt(k01 * k01 + k11 * k11)
        if not abs(det) > 1e-12 * size:
            flag[sid] = 1
            return False
        sol[sid, 0] = (b0 * k11 - k01 * b1) / det
        sol[sid, 1] = (k00 * b1 - b0 * k10) / det
    else:
        i0, l0 = spec[4], spec[7]
        det = cols[i0, l0, 0]
        b0 = r0[0]
        for i in range(3):
            if spec[10 + i] == 1:
                b0 -= stick_rhs[i, 0]
        if not abs(det) > 1e-12 * math.sqrt(det * det):
            flag[sid] = 1
            return False
        sol[sid, 0] = b0 / det
    flag[sid] = 2
    return True


def _kernel_holds(k, ts, mu_s, mu_d, eps, cols, r0, stick_rhs, flag, sol):
    """Whether combination ``k`` (in order of preference) is consistent, as ``planar_response_one``'s ``holds``."""
    sid = _K_PLANS[k, 3]
    if sid >= 0:
        if flag[sid] == 0:
            _kernel_solve(sid, cols, r0, stick_rhs, flag, sol)
        if flag[sid] == 1:
            return False
    for i in range(3):
        s, cid, pos = _K_CHECKS[k, i, 0], _K_CHECKS[k, i, 1], _K_CHECKS[k, i, 2]
        if s == _STICK:
            n = sol[sid, pos]
            if abs(ts[i]) - mu_s[i] * n > eps or -n > eps:
                return False
        elif s == _LIFTED:
            if flag[cid] == 0:
                _kernel_solve(cid, cols, r0, stick_rhs, flag, sol)
            if flag[cid] == 1 or sol[cid, pos] > eps:
                return False
        else:
            n = sol[sid, pos]
            if s == _SLIP_FORWARD:
                v = mu_d[i] * n - ts[i]
            else:
                v = mu_d[i] * n + ts[i]
            if -n > eps or v > eps:
                return False
    return True


def _kernel_violation(k, ts, mu_s, mu_d, cols, r0, stick_rhs, flag, sol):
    """Total violation of combination ``k``, as ``planar_response_one``'s ``total_violation``."""
    sid = _K_PLANS[k, 3]
    if sid >= 0:
        if flag[sid] == 0:
            _kernel_solve(sid, cols, r0, stick_rhs, flag, sol)
        if flag[sid] == 1:
            return 3e300
    total = 0.0
    for i in range(3):
        s, cid, pos = _K_CHECKS[k, i, 0], _K_CHECKS[k, i, 1], _K_CHECKS[k, i, 2]
        if s == _LIFTED:
            if flag[cid] == 0:
                _kernel_solve(cid, cols, r0, stick_rhs, flag, sol)
            v = math.inf if flag[cid] == 1 else sol[cid, pos]
        else:
            n = sol[sid, pos]
            if s == _STICK:
                v = max(abs(ts[i]) - mu_s[i] * n, -n)
            elif s == _SLIP_FORWARD:
                v = max(-n, mu_d[i] * n - ts[i])
            else:
                v = max(-n, mu_d[i] * n + ts[i])
        total += min(max(v, 0.0), 1e300)
    return total


def side_response_kernel(p1x, p1z, p2x, p2z, p3x, p3z, a1, a2, a3, qx, qz, rx, rz, radius, tau1, tau2, tau3, fz,
                         my, ms1, ms2, ms3, md1, md2, md3, i1, i2, i3, hint, rtol):
    """:func:`planar_response_one` without the checks, in a form that numba compiles (see :func:`compiled`).

    The same equations, search and arithmetic, operation for operation, so the answers are identical to
    :func:`planar_response_one`'s and :func:`planar_response`'s (the tests compare them bit for bit). The inputs
    are finite floats (wheel inertias > 0, ``0 <= mu_dynamic <= mu_static`` per wheel); ``hint`` is a state
    combination index ``16 h_1 + 4 h_2 + h_3`` or -1 for none.

    Returns
    -------
    tuple of 16 float
        ``N_1..N_3``, ``T_1..T_3``, ``force_x_n``, the three states (as floats), the three angular
        accelerations, the two unbalanced moments and 1.0 when consistent (0.0 otherwise).
    """
    s1, s2, s3 = math.sin(a1), math.sin(a2), math.sin(a3)
    c1, c2, c3 = math.cos(a1), math.cos(a2), math.cos(a3)
    u1x, u1z, u2x, u2z, u3x, u3z = p1x - qx, p1z - qz, p2x - qx, p2z - qz, p3x - qx, p3z - qz
    wx, wz = rx - qx, rz - qz
    length = max(max(max(math.sqrt(u1x * u1x + u1z * u1z), math.sqrt(u2x * u2x + u2z * u2z)),
                     math.sqrt(u3x * u3x + u3z * u3z)), math.sqrt(wx * wx + wz * wz))
    ns1, ns2, ns3 = -s1, -s2, -s3
    ts = np.empty(3)
    ts[0], ts[1], ts[2] = tau1 / radius, tau2 / radius, tau3 / radius
    mu_s = np.empty(3)
    mu_s[0], mu_s[1], mu_s[2] = ms1, ms2, ms3
    mu_d = np.empty(3)
    mu_d[0], mu_d[1], mu_d[2] = md1, md2, md3
    eps = rtol * max(max(max(abs(fz), abs(my) / max(length, _TINY)), max(max(abs(ts[0]), abs(ts[1])), abs(ts[2]))),
                     _TINY)
    kn = np.empty((3, 3))
    kt = np.empty((3, 3))
    kn[0, 0], kn[0, 1], kn[0, 2] = c1, wz * ns1 + (u1x * c1 - u1z * ns1), 0.0
    kn[1, 0], kn[1, 1], kn[1, 2] = c2, wz * ns2, u2x * c2 - u2z * ns2
    kn[2, 0], kn[2, 1], kn[2, 2] = c3, wz * ns3, u3x * c3 - u3z * ns3
    kt[0, 0], kt[0, 1], kt[0, 2] = s1, wz * c1 + (u1x * s1 - u1z * c1), 0.0
    kt[1, 0], kt[1, 1], kt[1, 2] = s2, wz * c2, u2x * s2 - u2z * c2
    kt[2, 0], kt[2, 1], kt[2, 2] = s3, wz * c3, u3x * s3 - u3z * c3
    r0 = np.empty(3)
    r0[0], r0[1], r0[2] = -fz, my - wx * fz, 0.0
    stick_rhs = np.empty((3, 3))
    cols = np.empty((3, 4, 3))                             # wheel, law (stick, slip+, slip-, no traction), row
    for i in range(3):
        for e in range(3):
            stick_rhs[i, e] = kt[i, e] * ts[i]
            g = mu_d[i] * kt[i, e]
            cols[i, _STICK, e] = kn[i, e]
            cols[i, _SLIP_FORWARD, e] = kn[i, e] + g
            cols[i, _SLIP_BACKWARD, e] = kn[i, e] - g
            cols[i, _LIFTED, e] = kn[i, e]
    forbidden = 0
    margin = eps * 1.000001
    bound = (1.0 + md1) * margin
    forbidden |= 2 if ts[0] > bound else 1 if ts[0] < -bound else 0
    bound = (1.0 + md2) * margin
    forbidden |= 8 if ts[1] > bound else 4 if ts[1] < -bound else 0
    bound = (1.0 + md3) * margin
    forbidden |= 32 if ts[2] > bound else 16 if ts[2] < -bound else 0
    nspec = _K_SPECS.shape[0]
    flag = np.zeros(nspec, dtype=np.int64)
    sol = np.zeros((nspec, 3))

    nplan = _K_PLANS.shape[0]
    first = _K_RANK[hint] if hint >= 0 else 0
    chosen = -1
    last = nplan
    if first > 0:
        if not (_K_PLANS[first, 4] & forbidden) and _kernel_holds(first, ts, mu_s, mu_d, eps, cols, r0, stick_rhs,
                                                                  flag, sol):
            chosen, last = first, first
    if _kernel_holds(0, ts, mu_s, mu_d, eps, cols, r0, stick_rhs, flag, sol):
        chosen = 0
    else:
        for k in range(1, last):
            if k != first and not (_K_PLANS[k, 4] & forbidden) and _kernel_holds(k, ts, mu_s, mu_d, eps, cols, r0,
                                                                                 stick_rhs, flag, sol):
                chosen = k
                break
    consistent = chosen >= 0
    if not consistent:
        best = math.inf
        for k in range(nplan):
            total = _kernel_violation(k, ts, mu_s, mu_d, cols, r0, stick_rhs, flag, sol)
            if total < best:
                best, chosen = total, k

    sid = _K_PLANS[chosen, 3]
    n1 = n2 = n3 = 0.0
    if sid >= 0 and flag[sid] == 2:
        if _K_CHECKS[chosen, 0, 0] != _LIFTED:
            n1 = sol[sid, _K_CHECKS[chosen, 0, 2]]
        if _K_CHECKS[chosen, 1, 0] != _LIFTED:
            n2 = sol[sid, _K_CHECKS[chosen, 1, 2]]
        if _K_CHECKS[chosen, 2, 0] != _LIFTED:
            n3 = sol[sid, _K_CHECKS[chosen, 2, 2]]
    w1, w2, w3 = _K_PLANS[chosen, 0], _K_PLANS[chosen, 1], _K_PLANS[chosen, 2]
    f1 = ts[0] if w1 == _STICK else md1 * n1 if w1 == _SLIP_FORWARD else -md1 * n1 if w1 == _SLIP_BACKWARD else 0.0
    f2 = ts[1] if w2 == _STICK else md2 * n2 if w2 == _SLIP_FORWARD else -md2 * n2 if w2 == _SLIP_BACKWARD else 0.0
    f3 = ts[2] if w3 == _STICK else md3 * n3 if w3 == _SLIP_FORWARD else -md3 * n3 if w3 == _SLIP_BACKWARD else 0.0
    f1x, f1z = f1 * c1 + n1 * ns1, f1 * s1 + n1 * c1
    f2x, f2z = f2 * c2 + n2 * ns2, f2 * s2 + n2 * c2
    f3x, f3z = f3 * c3 + n3 * ns3, f3 * s3 + n3 * c3
    fx = -(f1x + f2x + f3x)
    rocker_ccw = (u1x * f1z - u1z * f1x) + (wx * fz - wz * fx) - my
    bogie_ccw = (u2x * f2z - u2z * f2x) + (u3x * f3z - u3z * f3x)
    acc1 = 0.0 if w1 == _STICK else (tau1 - radius * f1) / i1
    acc2 = 0.0 if w2 == _STICK else (tau2 - radius * f2) / i2
    acc3 = 0.0 if w3 == _STICK else (tau3 - radius * f3) / i3
    return (n1, n2, n3, f1, f2, f3, fx, float(w1), float(w2), float(w3), acc1, acc2, acc3, -rocker_ccw, -bogie_ccw,
            1.0 if consistent else 0.0)


_KERNEL_FUNCTIONS = ("_kernel_solve", "_kernel_holds", "_kernel_violation", "side_response_kernel")
_compiled_state: dict = {}


def compiled_side_response():
    """The numba-compiled :func:`side_response_kernel`, or None when numba is not installed.

    The first call in a process imports numba and compiles the kernel and its helpers, or loads them from
    numba's on-disk cache (``__pycache__`` beside this file, invalidated when the file changes); later calls
    return the same dispatcher. Compiled code can call it (e.g. the closed-loop simulator's step).
    """
    if "kernel" not in _compiled_state:
        try:
            import numba
        except ImportError:
            _compiled_state["kernel"] = None
        else:
            namespace = globals()
            for name in _KERNEL_FUNCTIONS:                 # callees first: the callers look them up when compiled
                if not hasattr(namespace[name], "py_func"):
                    namespace[name] = numba.njit(cache=True, nogil=True)(namespace[name])
            _compiled_state["kernel"] = namespace["side_response_kernel"]
    return _compiled_state["kernel"]
