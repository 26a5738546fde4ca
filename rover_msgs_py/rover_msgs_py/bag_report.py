"""``bag report``: a recorded run as PNG plots against simulated time and a JSON summary; two runs side by side.

From the suite's topics (:mod:`rover_msgs_py.interface`) a run gives, per wheel, the estimated normal forces
(``/wheel_contacts/*``, ``force.z``), the slip ratios (``/wheel_slip``), the torque commands
(``/wheel_effort_controller/commands``) and their saturation ratio ``|tau| / tau_sat`` (thesis 3-47, with
:func:`rover_model.distribution.torque_saturation_ratio` and the geometry the controller reports), the wheel
speeds (``/joint_states``); for the rover, the force-angle stability margin (the force estimator's and the
simulator's statuses on ``/diagnostics``), the distance along the start heading (``/sim/ground_truth/pose``, or
``/odom`` on a real rover) and the motors' winding energy (the measured torques of ``/joint_states`` through
:func:`rover_model.motor.power_for_output_torques_w` of the lab rover's motors, held between samples, as the
force estimator integrates it).  Controller switches come from ``/parameter_events`` (else from the
controller's status) and are drawn as dashed lines in every panel.

Time is simulated time: header stamps where messages have them, and for the others (and for the log time of a
bag without headers) the recorded ``/clock`` interpolated at the log time; a bag without ``/clock`` is drawn
against its log time from its start.  Decoding is rosbags' (:class:`rover_msgs_py.bag_types.MessageDecoder`),
the plots matplotlib's object interface (no pyplot state); nothing here needs a ROS graph.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from rover_model.attitude import yaw_roll_pitch_rad
from rover_msgs_py.bag_reader import open_bag
from rover_msgs_py.bag_types import MessageDecoder
from rover_msgs_py.conversions import seconds_from_stamp
from rover_msgs_py.errors import BagError
from rover_msgs_py.interface import (CLOCK_TOPIC, DIAGNOSTICS_TOPIC, GROUND_TRUTH_POSE_TOPIC, JOINT_STATES_TOPIC,
                                     ODOM_TOPIC, POSTURE_TOPIC, TORQUE_WARN_RATIO, WHEEL_CONTACT_TOPICS,
                                     WHEEL_EFFORT_COMMAND_TOPIC, WHEEL_JOINTS, WHEEL_SLIP_TOPIC)

__all__ = ["Series", "Run", "load_run", "run_summary", "comparison", "plot_runs", "Report", "write_report",
           "PLOTS", "EstimateComparison", "compare_estimates", "IDENTICAL_N"]

#: The figures written, ``name -> (title, panels)``; a panel is one quantity (see :data:`_PANELS`).
PLOTS = {
    "normal_forces": ("Normal force per wheel (estimated)", ("normal_force",)),
    "slip_ratios": ("Slip ratio per wheel (estimated)", ("slip",)),
    "torques": ("Torque commands and saturation", ("torque", "saturation")),
    "wheel_speeds": ("Wheel speeds (tachometers)", ("wheel_speed",)),
    "stability_margin": ("Force-angle stability margin", ("stability_margin",)),
    "distance_energy": ("Distance and energy", ("distance", "energy")),
    "overview": ("Run overview", ("normal_force", "slip", "torque", "saturation", "wheel_speed", "stability_margin",
                                  "distance", "energy")),
}
# quantity -> (attribute of Run, y label, per-wheel)
_PANELS = {
    "normal_force": ("normal_force_n", "normal force, N", True),
    "slip": ("slip_ratio", "slip ratio", True),
    "torque": ("torque_command_nm", "torque command, N m", True),
    "saturation": ("torque_saturation", "|tau| / tau_sat", True),
    "wheel_speed": ("wheel_speed_rad_s", "wheel speed, rad/s", True),
    "stability_margin": ("stability_margin", "stability margin", False),
    "distance": ("distance_m", "distance, m", False),
    "energy": ("energy_j", "energy, J", False),
}
_WHEEL_LABELS = tuple(j.removeprefix("wheel_").replace("_", " ") for j in WHEEL_JOINTS)
_PARAMETER_EVENTS = "/parameter_events"


@dataclass(frozen=True)
class Series:
    """Samples of one quantity against time.

    Attributes
    ----------
    t_s : ndarray (n,)
        Simulated time, s.
    values : ndarray (n,) or (n, 6)
        The samples (per wheel: wheel order).
    """

    t_s: np.ndarray
    values: np.ndarray

    def __len__(self) -> int:
        return len(self.t_s)


def _empty(per_wheel: bool) -> Series:
    return Series(np.zeros(0), np.zeros((0, 6)) if per_wheel else np.zeros(0))


@dataclass(frozen=True)
class Run:
    """The time series of one recorded run.

    Attributes
    ----------
    name : str
        The bag folder's name.
    normal_force_n, slip_ratio, torque_command_nm, torque_saturation, wheel_speed_rad_s : Series
        Per wheel, values (n, 6).
    stability_margin, distance_m, energy_j : Series
        Values (n,).
    switches : tuple of (float, str)
        ``(time s, controller)`` of each controller switch, the first controller at the run's start.
    outcome : str
        The simulator's last outcome ("" without simulator).
    counts : dict
        Messages per topic.
    duration_s : float
        The bag's duration (log time), s.
    """

    name: str
    normal_force_n: Series
    slip_ratio: Series
    torque_command_nm: Series
    torque_saturation: Series
    wheel_speed_rad_s: Series
    stability_margin: Series
    distance_m: Series
    energy_j: Series
    switches: tuple[tuple[float, str], ...] = ()
    outcome: str = ""
    counts: dict = field(default_factory=dict)
    duration_s: float = 0.0


def _status_values(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def _number(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def _series(rows: list[tuple[float, object]], per_wheel: bool) -> Series:
    if not rows:
        return _empty(per_wheel)
    rows = sorted(rows, key=lambda r: r[0])
    return Series(np.array([r[0] for r in rows], dtype=float), np.array([r[1] for r in rows], dtype=float))


def load_run(path: str | os.PathLike[str]) -> Run:
    """Read the time series of the run recorded in the bag folder ``path``.

    Raises
    ------
    BagError
        The bag cannot be opened, or holds none of the suite's run topics.
    """
    from rover_model.distribution import torque_saturation_ratio
    from rover_model.geometry import preset
    from rover_model.motor import FSRL_MOTORS, power_for_output_torques_w

    decoder = MessageDecoder()
    with open_bag(path) as bag:
        meta = bag.metadata
        types = {t.name: t.type for t in meta.topics}
        wanted = [t for t in (CLOCK_TOPIC, DIAGNOSTICS_TOPIC, GROUND_TRUTH_POSE_TOPIC, JOINT_STATES_TOPIC, ODOM_TOPIC,
                              WHEEL_EFFORT_COMMAND_TOPIC, WHEEL_SLIP_TOPIC, _PARAMETER_EVENTS, *WHEEL_CONTACT_TOPICS)
                  if t in types]
        if not any(t in types for t in (JOINT_STATES_TOPIC, WHEEL_EFFORT_COMMAND_TOPIC, *WHEEL_CONTACT_TOPICS)):
            raise BagError(f"{path} holds none of the suite's run topics (/joint_states, "
                           "/wheel_effort_controller/commands, /wheel_contacts/*); it is not a recorded run")
        raw: dict[str, list] = {t: [] for t in wanted}
        for message in bag.messages(wanted):
            raw[message.topic].append((message.log_time_ns, message.data))
        definitions = {t: bag.definition(t)[1] for t in wanted}
        start_ns = meta.starting_time_ns

    def decoded(topic):
        return [(stamp, decoder.decode(types[topic], data, definitions[topic])) for stamp, data in raw.get(topic, [])]

    clock = decoded(CLOCK_TOPIC)
    if clock:
        clock_log = np.array([s for s, _ in clock], dtype=float)
        clock_sim = np.array([seconds_from_stamp(m.clock) for _, m in clock])

        def sim_time(log_ns: int, header=None) -> float:
            return seconds_from_stamp(header.stamp) if header is not None else float(np.interp(log_ns, clock_log,
                                                                                               clock_sim))
    else:
        def sim_time(log_ns: int, header=None) -> float:
            return (log_ns - start_ns) * 1e-9

    # Per-wheel normal forces from the six contact topics, joined on the stamps they share.
    forces: dict[float, np.ndarray] = {}
    for wheel, topic in enumerate(WHEEL_CONTACT_TOPICS):
        for stamp, msg in decoded(topic):
            forces.setdefault(sim_time(stamp, msg.header), np.full(6, np.nan))[wheel] = msg.wrench.force.z
    normal = _series(list(forces.items()), True)
    slip = _series([(sim_time(s), m.data[:6]) for s, m in decoded(WHEEL_SLIP_TOPIC) if len(m.data) >= 6], True)
    commands = _series([(sim_time(s), m.data[:6]) for s, m in decoded(WHEEL_EFFORT_COMMAND_TOPIC)
                        if len(m.data) >= 6], True)

    speeds, efforts = [], []
    for stamp, msg in decoded(JOINT_STATES_TOPIC):
        index = {name: i for i, name in enumerate(msg.name)}
        if not all(j in index for j in WHEEL_JOINTS):
            continue
        t = sim_time(stamp, msg.header)
        order = [index[j] for j in WHEEL_JOINTS]
        if len(msg.velocity) == len(msg.name):
            speeds.append((t, np.asarray(msg.velocity)[order]))
        if len(msg.effort) == len(msg.name):
            efforts.append((t, np.asarray(msg.effort)[order]))
    wheel_speed = _series(speeds, True)
    measured = _series(efforts, True)
    if len(measured):
        power = np.asarray(power_for_output_torques_w(FSRL_MOTORS, np.nan_to_num(measured.values)),
                           dtype=float).sum(axis=1)
        held = np.concatenate([[0.0], power[:-1] * np.diff(measured.t_s).clip(min=0.0)])
        energy = Series(measured.t_s, np.cumsum(held))
    else:
        energy = _empty(False)

    poses = decoded(GROUND_TRUTH_POSE_TOPIC) or [(s, m.pose) for s, m in decoded(ODOM_TOPIC)]
    if poses:
        first = poses[0][1].pose if hasattr(poses[0][1], "pose") else poses[0][1]
        q = first.orientation
        heading = float(yaw_roll_pitch_rad([q.x, q.y, q.z, q.w])[0])
        rows = []
        for stamp, msg in poses:
            pose = msg.pose if hasattr(msg, "pose") else msg
            dx, dy = pose.position.x - first.position.x, pose.position.y - first.position.y
            rows.append((sim_time(stamp, msg.header if hasattr(msg, "header") else None),
                         dx * math.cos(heading) + dy * math.sin(heading)))
        distance = _series(rows, False)
    else:
        distance = _empty(False)

    margins, status_switches, outcome, geometry = [], [], "", "fsrl"
    for stamp, msg in decoded(DIAGNOSTICS_TOPIC):
        t = sim_time(stamp, msg.header)
        for status in msg.status:
            values = _status_values(status)
            if status.name.endswith(": rover") and math.isfinite(_number(values.get("stability_margin"))):
                margins.append((t, _number(values["stability_margin"])))
            elif status.name.endswith(": simulator"):
                outcome = values.get("outcome", outcome)
            elif status.name.endswith(": traction controller") and values.get("controller"):
                geometry = values.get("geometry", geometry)
                if not status_switches or status_switches[-1][1] != values["controller"]:
                    status_switches.append((t, values["controller"]))
    switches = _parameter_switches(decoded(_PARAMETER_EVENTS), status_switches)

    try:
        tau_sat = preset(geometry).max_wheel_torque_nm
    except Exception:  # noqa: BLE001 - an unknown geometry name: the lab rover's
        tau_sat = preset("fsrl").max_wheel_torque_nm
    saturation = Series(commands.t_s, np.asarray(torque_saturation_ratio(commands.values, tau_sat), dtype=float)
                        if len(commands) else np.zeros((0, 6)))
    return Run(name=Path(path).name, normal_force_n=normal, slip_ratio=slip, torque_command_nm=commands,
               torque_saturation=saturation, wheel_speed_rad_s=wheel_speed, stability_margin=_series(margins, False),
               distance_m=distance, energy_j=energy, switches=tuple(switches), outcome=outcome,
               counts={t.name: t.message_count for t in meta.topics}, duration_s=meta.duration_ns * 1e-9)


def _parameter_switches(events, status_switches):
    """Switches of the traction controller's ``controller``: from ``/parameter_events``, else its status."""
    changes = []
    for _, event in events:
        if not event.node.endswith("traction_controller"):
            continue
        for parameter in list(event.new_parameters) + list(event.changed_parameters):
            if parameter.name == "controller":
                changes.append((seconds_from_stamp(event.stamp), parameter.value.string_value))
    if not changes:
        return status_switches
    first = status_switches[:1] if status_switches and status_switches[0][0] < changes[0][0] else []
    return first + changes


# ------------------------------------------------------------------------------------------------- summary
def _finite(values: np.ndarray, reduce):
    """``reduce`` over the samples (axis 0) ignoring non-finite ones; None for no sample (per wheel or all)."""
    if values.size == 0:
        return None
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)      # a wheel without any finite sample
        result = np.asarray(reduce(np.where(np.isfinite(values), values, np.nan), axis=0), dtype=float)
    if result.ndim == 0:
        return float(result) if math.isfinite(result) else None
    return [float(v) if math.isfinite(v) else None for v in result]


def _worst(values) -> float | None:
    finite = [v for v in (values or []) if v is not None]
    return max(finite) if finite else None


def run_summary(run: Run) -> dict:
    """The JSON summary of one run (per-wheel lists in wheel order; None where the bag lacks the topic)."""
    saturated = (run.torque_saturation.values >= TORQUE_WARN_RATIO) if len(run.torque_saturation) else None
    t_all = [s.t_s for s in (run.normal_force_n, run.slip_ratio, run.torque_command_nm, run.wheel_speed_rad_s,
                             run.distance_m, run.energy_j) if len(s)]
    return {
        "bag": run.name,
        "bag_duration_s": run.duration_s,
        "sim_time_s": [float(min(t[0] for t in t_all)), float(max(t[-1] for t in t_all))] if t_all else None,
        "outcome": run.outcome,
        "controllers": [{"t_s": t, "controller": c} for t, c in run.switches],
        "wheels": list(WHEEL_JOINTS),
        "distance_m": float(run.distance_m.values[-1]) if len(run.distance_m) else None,
        "energy_j": float(run.energy_j.values[-1]) if len(run.energy_j) else None,
        "min_stability_margin": _finite(run.stability_margin.values, np.nanmin),
        "max_slip_ratio": _finite(run.slip_ratio.values, np.nanmax),
        "normal_force_n": {"min": _finite(run.normal_force_n.values, np.nanmin),
                           "mean": _finite(run.normal_force_n.values, np.nanmean),
                           "max": _finite(run.normal_force_n.values, np.nanmax)},
        "max_abs_torque_command_nm": _finite(np.abs(run.torque_command_nm.values), np.nanmax),
        "max_torque_saturation": _finite(run.torque_saturation.values, np.nanmax),
        "saturated_fraction": saturated.mean(axis=0).tolist() if saturated is not None else None,
        "mean_wheel_speed_rad_s": _finite(run.wheel_speed_rad_s.values, np.nanmean),
        "message_counts": run.counts,
    }


def comparison(first: dict, second: dict) -> dict:
    """Second run minus first, for the scalar results both have."""
    keys = ("distance_m", "energy_j", "min_stability_margin")
    out = {k: second[k] - first[k] for k in keys
           if isinstance(first.get(k), float) and isinstance(second.get(k), float)}
    for key in ("max_slip_ratio", "max_torque_saturation"):
        a, b = _worst(first.get(key)), _worst(second.get(key))
        if a is not None and b is not None:
            out[f"{key}_worst_wheel"] = b - a
    return out


# ------------------------------------------------------------------------------------------------- plots
def plot_runs(runs: Sequence[Run], folder: Path) -> list[Path]:
    """Write the figures of :data:`PLOTS` for one run, or two side by side (shared axes), into ``folder``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    paths = []
    colours = [f"C{i}" for i in range(6)]
    for name, (title, panels) in PLOTS.items():
        figure = Figure(figsize=(7.0 * len(runs), 2.3 * len(panels) + 0.8), layout="constrained")
        FigureCanvasAgg(figure)
        axes = figure.subplots(len(panels), len(runs), sharex="col", sharey="row", squeeze=False)
        figure.suptitle(title if len(runs) == 1 else f"{title}: {' vs '.join(r.name for r in runs)}")
        for column, run in enumerate(runs):
            for row, panel in enumerate(panels):
                attribute, label, per_wheel = _PANELS[panel]
                series: Series = getattr(run, attribute)
                ax = axes[row][column]
                if len(series) == 0:
                    ax.text(0.5, 0.5, "not in the bag", ha="center", va="center", transform=ax.transAxes)
                elif per_wheel:
                    for wheel in range(6):
                        ax.plot(series.t_s, series.values[:, wheel], color=colours[wheel], lw=0.9,
                                label=_WHEEL_LABELS[wheel])
                else:
                    ax.plot(series.t_s, series.values, color="k", lw=1.0,
                            marker="." if panel == "stability_margin" else None)
                if panel == "saturation":
                    ax.axhline(TORQUE_WARN_RATIO, color="grey", lw=0.8, ls=":")
                for t, controller in run.switches[1:]:
                    ax.axvline(t, color="r", ls="--", lw=1.0)
                    if row == 0:
                        ax.text(t, 1.0, f" {controller}", color="r", va="bottom", fontsize=8,
                                transform=ax.get_xaxis_transform())
                if column == 0:
                    ax.set_ylabel(label)
                if row == 0:
                    first = run.switches[0][1] if run.switches else "?"
                    ax.set_title(f"{run.name} (controller {first})", fontsize=9, loc="left")
                ax.grid(True, lw=0.3)
            axes[-1][column].set_xlabel("simulated time, s")
        if any(_PANELS[p][2] for p in panels):
            axes[0][0].legend(fontsize=7, ncol=3, loc="best")
        path = folder / f"{name}.png"
        figure.savefig(path, dpi=100)
        paths.append(path)
    return paths


# ------------------------------------------------------------------------------------------------- report
@dataclass(frozen=True)
class Report:
    """What :func:`write_report` wrote.

    Attributes
    ----------
    folder : Path
    plots : tuple of Path
    summary_path : Path
    summary : dict
    """

    folder: Path
    plots: tuple[Path, ...]
    summary_path: Path
    summary: dict

    def text(self) -> str:
        """Lines for the user: the main figures of each run, then where the files are."""
        lines = []
        for run in self.summary["runs"]:
            controllers = " -> ".join(c["controller"] for c in run["controllers"]) or "?"
            margin = run["min_stability_margin"]
            lines.append(f"{run['bag']}: controller {controllers}, outcome {run['outcome'] or '?'}, distance "
                         f"{_fmt(run['distance_m'])} m, energy {_fmt(run['energy_j'])} J, min stability margin "
                         f"{_fmt(margin)}, max slip {_fmt(_worst(run['max_slip_ratio']))}")
        lines.append(f"report: {len(self.plots)} plots and {self.summary_path.name} in {self.folder}")
        return "\n".join(lines)


def _fmt(value) -> str:
    return "?" if value is None or (isinstance(value, float) and not math.isfinite(value)) else f"{value:.3f}"


def write_report(bags: Sequence[str | os.PathLike[str]], output: str | os.PathLike[str] | None = None) -> Report:
    """Plots and ``summary.json`` of one run, or of two side by side, into the new folder ``output``.

    Parameters
    ----------
    bags : sequence of path
        One bag folder, or two to compare.
    output : path, optional
        Folder to create (default ``<first bag>_report``); it must not exist.

    Raises
    ------
    BagError
        Not one or two bags, a bag that cannot be read, or ``output`` exists.
    """
    if not 1 <= len(bags) <= 2:
        raise BagError(f"a report takes one bag, or two to compare; got {len(bags)}")
    folder = Path(output) if output is not None else Path(f"{Path(bags[0])}_report")
    if folder.exists():
        raise BagError(f"{folder} exists already; not overwriting it (give another --output)")
    runs = [load_run(b) for b in bags]
    folder.mkdir(parents=True)
    plots = plot_runs(runs, folder)
    summaries = [run_summary(r) for r in runs]
    summary = {"runs": summaries}
    if len(runs) == 2:
        summary["second_minus_first"] = comparison(*summaries)
    path = folder / "summary.json"
    path.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    return Report(folder, tuple(plots), path, summary)


# ------------------------------------------------------------------------------------------------- replay
#: Two force estimates within this of each other, N, are the same computation (rounding aside).
IDENTICAL_N = 1e-6


@dataclass(frozen=True)
class EstimateComparison:
    """Estimates of a replay against those recorded in the run, at the stamps both have.

    The estimators stamp each estimate with its input's stamp (the odometry's for the posture, the joint
    state's for the forces), so the same input gives the same stamp in both; estimates are compared stamp by
    stamp.  Errors are the largest over the matched stamps (``nan`` when none matched).

    Attributes
    ----------
    posture_recorded, posture_matched : int
        ``/posture`` estimates in the run, and how many the replay has at the same stamp.
    position_error_m, orientation_error_rad : float
        Largest distance between the two body positions, largest angle between the two orientations.
    forces_recorded, forces_matched : int
        Wheel contact estimates (``/wheel_contacts/*``, all wheels) in the run, and matched.
    forces_identical : int
        Matched ones equal to :data:`IDENTICAL_N` in normal and traction force (the same posture was used: the
        force estimator pairs each joint state with the newest posture, which may differ between run and replay).
    normal_force_error_n, traction_force_error_n : float
        Largest difference of ``force.z`` (normal) and ``force.x`` (traction).
    normal_force_error_p95_n : float
        95th percentile of the normal force differences.
    """

    posture_recorded: int
    posture_matched: int
    position_error_m: float
    orientation_error_rad: float
    forces_recorded: int
    forces_matched: int
    forces_identical: int
    normal_force_error_n: float
    traction_force_error_n: float
    normal_force_error_p95_n: float

    def text(self) -> str:
        """Two lines for the user."""
        return "\n".join([
            f"posture: {self.posture_matched} of {self.posture_recorded} recorded estimates replayed at their stamp; "
            f"largest position error {self.position_error_m:.3g} m, orientation {self.orientation_error_rad:.3g} rad",
            f"forces:  {self.forces_matched} of {self.forces_recorded} recorded wheel estimates replayed at their "
            f"stamp, {self.forces_identical} identical; normal force error 95th percentile "
            f"{self.normal_force_error_p95_n:.3g} N, largest {self.normal_force_error_n:.3g} N, traction "
            f"{self.traction_force_error_n:.3g} N"])


def _stamped(path, topics) -> dict[str, dict[int, object]]:
    decoder = MessageDecoder()
    out: dict[str, dict[int, object]] = {t: {} for t in topics}
    with open_bag(path) as bag:
        types = {t.name: t.type for t in bag.topics}
        present = [t for t in topics if t in types]
        for message in bag.messages(present):
            msg = decoder.decode(types[message.topic], message.data, bag.definition(message.topic)[1])
            out[message.topic][msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = msg
    return out


def _largest(values: list[float]) -> float:
    return max(values) if values else math.nan


def compare_estimates(original: str | os.PathLike[str], replay: str | os.PathLike[str]) -> EstimateComparison:
    """Compare the posture and force estimates of ``replay`` with those recorded in ``original``.

    Raises
    ------
    BagError
        A bag cannot be opened.
    """
    topics = (POSTURE_TOPIC, *WHEEL_CONTACT_TOPICS)
    before, after = _stamped(original, topics), _stamped(replay, topics)
    position, angle = [], []
    for stamp, old in before[POSTURE_TOPIC].items():
        new = after[POSTURE_TOPIC].get(stamp)
        if new is None:
            continue
        a, b = old.pose, new.pose
        position.append(math.dist((a.position.x, a.position.y, a.position.z), (b.position.x, b.position.y,
                                                                               b.position.z)))
        dot = abs(sum(getattr(a.orientation, k) * getattr(b.orientation, k) for k in "xyzw"))
        angle.append(2.0 * math.acos(min(1.0, dot)))
    normal, traction, recorded = [], [], 0
    for topic in WHEEL_CONTACT_TOPICS:
        recorded += len(before[topic])
        for stamp, old in before[topic].items():
            new = after[topic].get(stamp)
            if new is not None:
                normal.append(abs(new.wrench.force.z - old.wrench.force.z))
                traction.append(abs(new.wrench.force.x - old.wrench.force.x))
    identical = sum(1 for n, t in zip(normal, traction) if n <= IDENTICAL_N and t <= IDENTICAL_N)
    return EstimateComparison(posture_recorded=len(before[POSTURE_TOPIC]), posture_matched=len(position),
                              position_error_m=_largest(position), orientation_error_rad=_largest(angle),
                              forces_recorded=recorded, forces_matched=len(normal), forces_identical=identical,
                              normal_force_error_n=_largest(normal), traction_force_error_n=_largest(traction),
                              normal_force_error_p95_n=float(np.percentile(normal, 95)) if normal else math.nan)
