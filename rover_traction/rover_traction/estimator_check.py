"""``estimator-check``: the posture and force estimators against the MuJoCo plant's ground truth, free of ROS.

The estimators run the quasi-static model of :mod:`rover_model`; the MuJoCo plant (:mod:`rover_traction.mujoco_plant`)
is a world they do not model (masses where they are, soft contacts, dynamics).  :func:`check_course` drives the
plant over a task with the PI controller and, every ``every`` control periods, feeds the estimators what the nodes
feed them: the posture estimator's body pose (x, y and heading) from the plant's wheel odometry (``pose="odometry"``,
as the stack runs) or from its true body pose (``pose="truth"``, the model's error alone), solved on the task's
terrain by :class:`rover_model.pose_tracking.PoseTracker`; the force estimator's normal and traction forces and slip
ratios from that posture and the measured wheel torques (:func:`rover_model.force_estimate.estimate_forces`, the
task's nominal friction, as the node's parameters).  It compares them with the plant's ground truth: body position
and roll/pitch, rocker and bogie angles, each wheel's contact normal and traction force (mean over the control
period) and the slip ratio ``|T| / (mu_s N)`` of those forces at the trial's own friction.  Errors are estimate
minus truth; :class:`ErrorStats` keeps their rms, largest magnitude and mean per column.  The README's
"Estimators against the dynamic plant" shows the measured table.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from rover_model import validation
from rover_model.attitude import yaw_roll_pitch_rad
from rover_model.errors import RoverModelError
from rover_model.force_estimate import capped_slip_ratios, estimate_forces
from rover_model.kinematics import WHEEL_NAMES, quaternion_xyzw, rotation_matrix
from rover_model.pose_tracking import PoseTracker
from rover_model.stability import EARTH_GRAVITY_M_S2
from rover_traction.controller import WheelMeasurements
from rover_traction.registry import make_controller
from rover_traction.simulation import Outcome, Randomisation, SensorParams
from rover_traction.tasks import TASK_NAMES, Task, make_task

__all__ = ["PROG", "CHECK_TASKS", "POSE_SOURCES", "QUANTITIES", "ErrorStats", "CourseCheck", "error_stats",
           "check_course", "format_report", "main"]

PROG = "estimator-check"
#: The named tasks checked by default (every one with a course of its own).
CHECK_TASKS: tuple[str, ...] = tuple(name for name in TASK_NAMES if name != "custom")
#: Where the posture estimator's pose comes from.
POSE_SOURCES = ("odometry", "truth")
#: Compared quantities: name, unit, column names.
QUANTITIES: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("body_position", "m", ("x", "y", "z")),
    ("body_attitude", "rad", ("roll", "pitch")),
    ("suspension", "rad", ("right_rocker", "right_bogie", "left_rocker", "left_bogie")),
    ("normal_force", "N", WHEEL_NAMES),
    ("traction_force", "N", WHEEL_NAMES),
    ("slip_ratio", "", WHEEL_NAMES),
)
#: Sensors without potentiometer and accelerometer noise: the suspension angles read are the true ones.
_TRUE_SENSORS = SensorParams(pot_noise_sd_rad=0.0, accel_noise_sd_m_s2=0.0)


@dataclass(frozen=True)
class ErrorStats:
    """Errors (estimate minus truth) of one quantity over the samples of a course.

    Attributes
    ----------
    quantity, unit : str
    columns : tuple of str
        Column names (wheels, joints, axes).
    rms, max_abs, mean : tuple of float
        Per column: root mean square, largest magnitude and mean (the bias), in ``unit``.
    samples : int
    """

    quantity: str
    unit: str
    columns: tuple[str, ...]
    rms: tuple[float, ...]
    max_abs: tuple[float, ...]
    mean: tuple[float, ...]
    samples: int

    @property
    def rms_all(self) -> float:
        """Rms over every column and sample."""
        return float(math.sqrt(np.mean(np.square(self.rms)))) if self.samples else math.nan

    @property
    def max_all(self) -> float:
        """Largest magnitude over every column and sample."""
        return float(max(self.max_abs)) if self.samples else math.nan


@dataclass(frozen=True)
class CourseCheck:
    """The estimators against the plant on one task.

    Attributes
    ----------
    task : str
    pose : str
        One of :data:`POSE_SOURCES`.
    plant_seed : int
    mu_static_nominal, mu_static_trial : float
        The friction the estimator assumes (the task's) and the trial's own.
    outcome : str
        How the trial ended (:class:`~rover_traction.simulation.Outcome` name).
    distance_m, time_s : float
        Distance travelled and time simulated.
    samples, no_posture, inconsistent : int
        Estimate instants compared; those with no posture (not compared); compared ones where the statics found no
        consistent contact state.
    errors : tuple of ErrorStats
        In the order of :data:`QUANTITIES`.
    """

    task: str
    pose: str
    plant_seed: int
    mu_static_nominal: float
    mu_static_trial: float
    outcome: str
    distance_m: float
    time_s: float
    samples: int
    no_posture: int
    inconsistent: int
    errors: tuple[ErrorStats, ...]

    def error(self, quantity: str) -> ErrorStats:
        """The :class:`ErrorStats` of a quantity of :data:`QUANTITIES`."""
        for stats in self.errors:
            if stats.quantity == quantity:
                return stats
        raise RoverModelError(f"no quantity {quantity!r}; choose one of {', '.join(q for q, _, _ in QUANTITIES)}")

    def to_dict(self) -> dict:
        """JSON-ready (non-finite values as None)."""
        doc = asdict(self)
        doc["errors"] = [{**asdict(s), "rms_all": s.rms_all, "max_all": s.max_all} for s in self.errors]
        return _finite_or_none(doc)


def _finite_or_none(value):
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def error_stats(quantity: str, unit: str, columns: Sequence[str], errors) -> ErrorStats:
    """Rms, largest magnitude and mean per column of errors.

    Parameters
    ----------
    quantity, unit : str
    columns : sequence of str, length k
    errors : array_like, shape (m, k)
        Estimate minus truth, m samples (m may be 0: every statistic is then nan).

    Returns
    -------
    ErrorStats
    """
    e = np.asarray(errors, dtype=float).reshape(-1, len(columns))
    if e.shape[0] == 0:
        nan = (math.nan,) * len(columns)
        return ErrorStats(quantity, unit, tuple(columns), nan, nan, nan, 0)
    return ErrorStats(quantity, unit, tuple(columns), tuple(np.sqrt(np.mean(e * e, axis=0)).tolist()),
                      tuple(np.abs(e).max(axis=0).tolist()), tuple(e.mean(axis=0).tolist()), int(e.shape[0]))


def check_course(task: Task, *, plant_seed: int = 0, pose: str = "odometry", every: int = 5,
                 control_rate_hz: float = 100.0, plant=None) -> CourseCheck:
    """Drive the MuJoCo plant over a task with the PI controller and compare the estimators with its ground truth.

    Parameters
    ----------
    task : Task
    plant_seed : int
        Seed of the plant's randomisation (friction, start, motors, tachometer noise).
    pose : {"odometry", "truth"}
        The posture estimator's pose: the plant's wheel odometry, or its true body pose.
    every : int
        Estimate every ``every`` control periods (the estimator nodes' 20 Hz at 100 Hz control: 5).
    control_rate_hz : float
    plant : callable, optional
        Plant class or factory (default :class:`rover_traction.mujoco_plant.MujocoPlant`).

    Returns
    -------
    CourseCheck

    Raises
    ------
    rover_model.errors.RoverModelError
        For an unknown pose source or a non-positive ``every``.
    """
    if pose not in POSE_SOURCES:
        raise RoverModelError(f"unknown pose source {pose!r}; choose one of {', '.join(POSE_SOURCES)}")
    every = int(validation.positive(every, "every"))
    if plant is None:
        from rover_traction.mujoco_plant import MujocoPlant as plant
    sim = plant(task, n_trials=1, seed=plant_seed, control_rate_hz=control_rate_hz, sensors=_TRUE_SENSORS,
                randomisation=Randomisation(), hold_start=True)
    g = task.geometry
    zero_force = 1e-9 * g.total_mass_kg * EARTH_GRAVITY_M_S2
    mu_trial = float(sim.mu_static[0])
    controller = make_controller("pi")
    controller.reset(sim.initial_torques_nm)
    omega_d = np.full((1, 6), task.desired_wheel_speed_rad_s)
    tracker = PoseTracker(g)
    rows: dict[str, list] = {name: [] for name, _, _ in QUANTITIES}
    no_posture = inconsistent = 0
    n_steps = int(math.ceil(task.time_limit_s / sim.dt_s - 1e-9))
    for step in range(n_steps):
        if sim.finished:
            break
        held = sim.sample_tachometers()
        sim.advance(controller.step(WheelMeasurements(held, omega_d, time_s=sim.time_s), sim.dt_s))
        if step % every:
            continue
        rd = sim.readings()
        true_position, true_quaternion = rd.body_position_m[0], rd.body_quaternion_xyzw[0]
        if pose == "truth":
            position, quaternion = true_position, true_quaternion
        else:
            position, quaternion = rd.odometry_position_m[0], quaternion_xyzw(rotation_matrix(rd.heading_rad, 0, 0))
        tracker.update(task.terrain, position, quaternion)
        posture = tracker.posture
        if posture is None:
            no_posture += 1
            continue
        try:
            estimate = estimate_forces(g, posture, rd.wheel_efforts_nm[0], mu_static=task.mu_static,
                                       mu_dynamic=task.mu_dynamic)
        except RoverModelError:
            no_posture += 1
            continue
        inconsistent += not estimate.consistent
        _, roll, pitch = yaw_roll_pitch_rad(true_quaternion)
        normal, traction = sim.normal[0], sim.traction[0]
        rows["body_position"].append(posture.body_position_m - true_position)
        rows["body_attitude"].append([posture.roll_rad - float(roll), posture.pitch_rad - float(pitch)])
        rows["suspension"].append(posture.suspension_angles_rad - rd.suspension_angles_rad[0])
        rows["normal_force"].append(estimate.normal_forces_n - normal)
        rows["traction_force"].append(estimate.traction_forces_n - traction)
        rows["slip_ratio"].append(estimate.slip_ratios - capped_slip_ratios(traction, normal, mu_trial, zero_force))
    errors = tuple(error_stats(name, unit, columns, rows[name]) for name, unit, columns in QUANTITIES)
    return CourseCheck(task=task.name, pose=pose, plant_seed=int(plant_seed), mu_static_nominal=float(task.mu_static),
                       mu_static_trial=mu_trial, outcome=Outcome(int(sim.outcome[0])).name,
                       distance_m=float(sim.results().distance_m[0]), time_s=float(sim.time_s),
                       samples=errors[0].samples, no_posture=no_posture, inconsistent=inconsistent, errors=errors)


def _scale(unit: str) -> tuple[float, str]:
    return {"m": (1e3, "mm"), "rad": (180.0 / math.pi, "deg")}.get(unit, (1.0, unit or "-"))


def format_report(checks: Sequence[CourseCheck]) -> str:
    """A plain-text report: per course, each quantity's rms and max error over all columns, then per column."""
    lines = []
    for c in checks:
        lines.append(f"{c.task}: pose from {c.pose}, plant seed {c.plant_seed}, mu_s {c.mu_static_nominal:.3g} "
                     f"(trial {c.mu_static_trial:.3g}), {c.outcome} after {c.distance_m:.3f} m in {c.time_s:.1f} s; "
                     f"{c.samples} estimates compared, {c.no_posture} without posture, {c.inconsistent} "
                     "inconsistent")
        for s in c.errors:
            k, unit = _scale(s.unit)
            per = "  ".join(f"{name} {k * r:.3g}/{k * m:.3g}" for name, r, m in zip(s.columns, s.rms, s.max_abs))
            lines.append(f"  {s.quantity:<15} rms {k * s.rms_all:8.3g}  max {k * s.max_all:8.3g} {unit:<3}  "
                         f"(rms/max) {per}")
    return "\n".join(lines)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG, formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        description="Drive the MuJoCo plant over named tasks with the PI controller and compare the posture and "
                    "force estimators (fed as the ROS nodes feed them) with MuJoCo's ground truth: body pose, "
                    "rocker/bogie angles, per-wheel normal and traction forces, slip ratios (rms and max errors).")
    p.add_argument("--course", nargs="+", choices=CHECK_TASKS, default=list(CHECK_TASKS), metavar="TASK",
                   help=f"tasks to drive: {', '.join(CHECK_TASKS)}")
    p.add_argument("--pose", choices=POSE_SOURCES, default="odometry",
                   help="the posture estimator's pose: wheel odometry (as the stack) or the true body pose")
    p.add_argument("--plant-seed", type=validation.argument(int, low=0), default=0,
                   help="seed of the plant's randomisation (friction, start, motors, tachometer noise)")
    p.add_argument("--every", type=validation.argument(int, low=1), default=5,
                   help="estimate every this many control periods (100 Hz control)")
    p.add_argument("--time-limit-s", type=validation.argument(float, low=0, low_open=True), default=None,
                   help="time limit of every task, s (default: the task's own)")
    p.add_argument("--goal-distance-m", type=validation.argument(float, low=0, low_open=True), default=None,
                   help="distance to the goal of every task, m (default: the task's own)")
    p.add_argument("--mu-static", type=validation.argument(float, low=0, low_open=True), default=None,
                   help="static friction of every task (the dynamic one keeps its ratio); default: the task's own")
    p.add_argument("--json", type=Path, default=None, help="write the checks to this JSON file")
    return p


def _task(name: str, args: argparse.Namespace) -> Task:
    overrides = {f: getattr(args, f) for f in ("time_limit_s", "goal_distance_m") if getattr(args, f) is not None}
    task = make_task(name, **overrides)
    if args.mu_static is not None:
        task = replace(task, mu_static=args.mu_static, mu_dynamic=args.mu_static * task.mu_dynamic / task.mu_static)
    return task


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``estimator-check``; the exit code (0, or 2 for invalid arguments or inputs)."""
    try:
        args = _parser().parse_args(argv)
    except SystemExit as stop:
        return int(stop.code or 0)
    try:
        if args.json is not None and not args.json.parent.is_dir():
            raise RoverModelError(f"--json {args.json}: the folder {args.json.parent} does not exist")
        checks = []
        for name in dict.fromkeys(args.course):
            checks.append(check_course(_task(name, args), plant_seed=args.plant_seed, pose=args.pose,
                                       every=args.every))
            print(format_report(checks[-1:]), flush=True)
        if args.json is not None:
            args.json.write_text(json.dumps({"checks": [c.to_dict() for c in checks]}, indent=1, allow_nan=False)
                                 + "\n")
            print(f"  wrote {args.json}")
    except (RoverModelError, OSError) as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
