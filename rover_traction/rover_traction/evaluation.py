"""``rover-eval``: compare traction controllers in closed-loop simulation (thesis section 5.3.2).

The thesis compares its fuzzy traction controller with a wheel speed PI
controller on two tasks: an 18 degree slope with static friction 0.33 (the PI
controller climbed it 60 % of the time, the fuzzy controller 85 %) and a step
followed by a slope (27 % against 63 %).  This module repeats such experiments
on the ROS-free simulator :mod:`rover_traction.simulation`: every (task,
controller) combination is simulated for many randomised trials and summarised
by its success rate with a Wilson score interval, the time to the goal, the
wheel slip and the energy drawn.

Pure functions do the work (:func:`wilson_interval`, :func:`summarise`,
:func:`summary_table`, :func:`write_json` / :func:`read_json`,
:func:`trace_figure`, :func:`plot_trace`); :func:`main` is the command line.  Every combination uses
the same seed, so the controllers face the same randomised trials (common
random numbers), which sharpens the comparison.

Examples
--------
``rover-eval`` (both thesis tasks, fuzzy and PI, 200 trials each),
``rover-eval --task slope18 --controller fuzzy pi off --trials 50 --json out.json --plot-dir plots``,
``rover-eval --task custom --custom-slope-deg 20 --custom-step-height-m 0.05 --custom-mu-static 0.5 --jobs 2``,
``rover-eval --plant mujoco --task slope18_verge --trials 20`` (the dynamic plant,
:mod:`rover_traction.plants`).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import math
import statistics
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rover_model import validation
from rover_model.errors import GeometryError, RoverModelError
from rover_model.geometry import PRESETS, RoverGeometry, load_geometry
from rover_model.kinematics import WHEEL_NAMES
from rover_traction.plants import DEFAULT_PLANT, PLANT_NAMES, PLANTS, plant_factory
from rover_traction.registry import CONTROLLER_NAMES, make_controller
from rover_traction.simulation import TASK_NAMES, Outcome, Randomisation, SensorParams, Task, make_task, simulate

__all__ = [
    "PROG",
    "JSON_FORMAT",
    "CUSTOM_TASK",
    "EvaluationError",
    "EvaluationSummary",
    "EvaluationJob",
    "JobResult",
    "wilson_interval",
    "summarise",
    "summary_table",
    "format_table",
    "task_settings",
    "write_json",
    "read_json",
    "trace_figure",
    "plot_trace",
    "run_job",
    "main",
]

#: Name of the command.
PROG = "rover-eval"
#: Value of the ``"format"`` key of the JSON files written by :func:`write_json`.
JSON_FORMAT = "rover-eval/1"
#: Task name that :func:`rover_traction.simulation.make_task` builds from the ``--custom-*`` options.
CUSTOM_TASK = "custom"
#: The tasks of thesis section 5.3.2, run when ``--task`` is not given.
DEFAULT_TASKS: tuple[str, ...] = ("slope18", "step_then_slope")
#: The controllers compared in thesis section 5.3.2, run when ``--controller`` is not given.
DEFAULT_CONTROLLERS: tuple[str, ...] = ("fuzzy", "pi")

_SUCCESS = Outcome.REACHED


class EvaluationError(RoverModelError):
    """An evaluation was asked with invalid inputs (counts, confidence, result arrays, files)."""


# --- statistics ---------------------------------------------------------------

def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion.

    With ``p = successes / n`` and ``z`` the two-sided standard normal quantile
    of ``confidence``, the interval is

    .. code-block:: text

        (p + z^2 / 2n  -+  z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n).

    Unlike the normal (Wald) interval it stays within [0, 1] and does not
    collapse to a point at 0 or n successes: for 0 of 10 at 95 % it is
    [0, 0.2775], for 5 of 10 [0.2366, 0.7634].

    Parameters
    ----------
    successes : int
        Number of successes, 0 <= successes <= n.
    n : int
        Number of trials (>= 1).
    confidence : float
        Confidence level, 0 < confidence < 1.

    Returns
    -------
    tuple of float
        ``(low, high)``, 0 <= low <= successes / n <= high <= 1.

    Raises
    ------
    EvaluationError
        If a count is not a non-negative integer, ``n`` is 0, ``successes > n``
        or ``confidence`` is not strictly between 0 and 1.
    """
    successes = validation.integer(successes, "successes", low=0, error=EvaluationError)
    n = validation.integer(n, "n", low=0, error=EvaluationError)
    if n == 0:
        raise EvaluationError("the Wilson interval needs n >= 1 trials, got n = 0")
    if successes > n:
        raise EvaluationError(f"successes must be <= n, got {successes} successes in {n} trials")
    confidence = validation.bounded(confidence, "confidence", low=0, high=1, low_open=True, high_open=True,
                                    error=EvaluationError)
    z = statistics.NormalDist().inv_cdf(0.5 + confidence / 2.0)
    p = successes / n
    z2n = z * z / n
    centre = (p + z2n / 2.0) / (1.0 + z2n)
    half = z / (1.0 + z2n) * math.sqrt(p * (1.0 - p) / n + z2n / (4.0 * n))
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


# --- summaries ----------------------------------------------------------------

@dataclass(frozen=True)
class EvaluationSummary:
    """Statistics of one (task, controller) combination over its trials.

    Parameters
    ----------
    task : str
        Task name.
    controller : str
        Controller name.
    n_trials : int
        Number of trials.
    successes : int
        Trials that reached the goal (:attr:`Outcome.REACHED`).
    success_rate : float
        ``successes / n_trials``.
    success_ci_low, success_ci_high : float
        Wilson score interval of the success rate at ``confidence``.
    confidence : float
        Confidence level of the interval.
    mean_time_s : float or None
        Mean time to the goal over the successful trials, s; None without success.
    sd_time_s : float or None
        Sample standard deviation (``ddof = 1``) of that time, s; None with
        fewer than two successes.
    mean_slip : float
        Mean over all trials of each trial's mean wheel slip ratio (1).
    max_slip : float
        Largest wheel slip ratio seen in any trial (1).
    mean_energy_j : float
        Mean over all trials of the energy drawn by the six motors, J
        (failed trials included: it is the cost of an attempt).
    outcome_counts : tuple of (str, int)
        Number of trials ending in each :class:`Outcome`, in the enumeration's
        order, zero counts included.  :attr:`counts` gives it as a dict.
    """

    task: str
    controller: str
    n_trials: int
    successes: int
    success_rate: float
    success_ci_low: float
    success_ci_high: float
    confidence: float
    mean_time_s: float | None
    sd_time_s: float | None
    mean_slip: float
    max_slip: float
    mean_energy_j: float
    outcome_counts: tuple[tuple[str, int], ...]

    @property
    def counts(self) -> dict[str, int]:
        """Outcome counts as ``{outcome name: number of trials}``."""
        return dict(self.outcome_counts)

    def to_dict(self) -> dict[str, Any]:
        """The summary as a JSON-ready dict (outcome counts as an object)."""
        doc = dataclasses.asdict(self)
        doc["outcome_counts"] = self.counts
        return doc

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> "EvaluationSummary":
        """Inverse of :meth:`to_dict`.

        Raises
        ------
        EvaluationError
            If keys are missing or unknown.
        """
        names = {f.name for f in dataclasses.fields(cls)}
        missing, unknown = names - set(doc), set(doc) - names
        if missing or unknown:
            raise EvaluationError(
                f"a summary needs exactly the keys {sorted(names)}; missing {sorted(missing)}, unknown {sorted(unknown)}"
            )
        values = dict(doc)
        values["outcome_counts"] = tuple((str(k), int(v)) for k, v in doc["outcome_counts"].items())
        return cls(**values)


def _trial_array(trials: Any, name: str, n: int | None, *, integer: bool = False) -> np.ndarray:
    try:
        raw = getattr(trials, name)
    except AttributeError:
        raise EvaluationError(f"the result's trials have no {name!r} array") from None
    array = np.asarray(raw)
    if array.ndim != 1 or (n is not None and array.shape[0] != n):
        expected = "(n_trials,)" if n is None else f"({n},)"
        raise EvaluationError(f"trials.{name} must have shape {expected}, got shape {array.shape}")
    if integer:
        if not np.issubdtype(array.dtype, np.integer):
            raise EvaluationError(f"trials.{name} must hold integer outcome codes, got dtype {array.dtype}")
        return array.astype(np.int64)
    return array.astype(float)


def summarise(result: Any, task: str, controller: str, *, confidence: float = 0.95) -> EvaluationSummary:
    """Summarise the trials of one simulation.

    Parameters
    ----------
    result : SimulationResult or alike
        Anything with a ``trials`` attribute holding the arrays ``outcome``
        (n,) int (:class:`Outcome` codes), ``time_s`` (n,), ``mean_slip`` (n,),
        ``max_slip`` (n,) and ``energy_j`` (n,).
    task, controller : str
        Names recorded in the summary.
    confidence : float
        Confidence level of the success-rate interval.

    Returns
    -------
    EvaluationSummary

    Raises
    ------
    EvaluationError
        If there is no trial, an array has the wrong shape, an outcome code is
        unknown, the time of a successful trial is not finite, or a slip or
        energy is not finite.
    """
    trials = getattr(result, "trials", None)
    if trials is None:
        raise EvaluationError(f"summarise needs a simulation result with trials, got {type(result).__name__}")
    outcome = _trial_array(trials, "outcome", None, integer=True)
    n = outcome.shape[0]
    if n == 0:
        raise EvaluationError("cannot summarise a simulation without trials")
    codes = {int(member) for member in Outcome}
    unknown = sorted(set(outcome.tolist()) - codes)
    if unknown:
        raise EvaluationError(f"unknown outcome codes {unknown}; valid codes are {sorted(codes)}")
    time_s = _trial_array(trials, "time_s", n)
    mean_slip = _trial_array(trials, "mean_slip", n)
    max_slip = _trial_array(trials, "max_slip", n)
    energy_j = _trial_array(trials, "energy_j", n)

    success = outcome == int(_SUCCESS)
    successes = int(success.sum())
    times = time_s[success]
    if not np.all(np.isfinite(times)):
        raise EvaluationError("the time to the goal of a successful trial is not finite")
    for name, values in (("mean_slip", mean_slip), ("max_slip", max_slip), ("energy_j", energy_j)):
        if not np.all(np.isfinite(values)):
            raise EvaluationError(f"trials.{name} must be finite, got {values.tolist()}")

    low, high = wilson_interval(successes, n, confidence)
    return EvaluationSummary(
        task=str(task),
        controller=str(controller),
        n_trials=n,
        successes=successes,
        success_rate=successes / n,
        success_ci_low=low,
        success_ci_high=high,
        confidence=float(confidence),
        mean_time_s=float(times.mean()) if successes else None,
        sd_time_s=float(times.std(ddof=1)) if successes >= 2 else None,
        mean_slip=float(mean_slip.mean()),
        max_slip=float(max_slip.max()),
        mean_energy_j=float(energy_j.mean()),
        outcome_counts=tuple((member.name, int((outcome == int(member)).sum())) for member in Outcome),
    )


def summary_table(
    results: Mapping[tuple[str, str], Any] | Iterable[tuple[tuple[str, str], Any]],
    *,
    confidence: float = 0.95,
) -> tuple[EvaluationSummary, ...]:
    """Summaries of several simulations, one per (task, controller), in the given order.

    Parameters
    ----------
    results : mapping or iterable of pairs
        ``{(task, controller): result}`` (or the pairs of such a mapping);
        each result as accepted by :func:`summarise`.
    confidence : float
        Confidence level of the success-rate intervals.

    Returns
    -------
    tuple of EvaluationSummary

    Raises
    ------
    EvaluationError
        If a (task, controller) key repeats or a result is invalid.
    """
    items = results.items() if isinstance(results, Mapping) else results
    seen: set[tuple[str, str]] = set()
    rows = []
    for key, result in items:
        task, controller = key
        if (task, controller) in seen:
            raise EvaluationError(f"the combination task {task!r}, controller {controller!r} appears twice")
        seen.add((task, controller))
        rows.append(summarise(result, task, controller, confidence=confidence))
    return tuple(rows)


def _fmt(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def format_table(summaries: Sequence[EvaluationSummary]) -> str:
    """A fixed-width text table of summaries, one line per (task, controller), with a header.

    Columns: task, controller, trials, success rate (%) with its interval,
    mean +- sd time to the goal (s), mean and max slip, mean energy (J) and the
    non-zero outcome counts.
    """
    header = (f"{'task':<16} {'controller':<10} {'trials':>6} {'success':>8} {'interval':>15} "
              f"{'time to goal s':>15} {'mean slip':>9} {'max slip':>9} {'energy J':>9}  outcomes")
    lines = [header, "-" * len(header)]
    for s in summaries:
        interval = f"[{100 * s.success_ci_low:5.1f}, {100 * s.success_ci_high:5.1f}]"
        if s.mean_time_s is None:
            when = "-"
        else:
            when = f"{s.mean_time_s:.2f} +- {_fmt(s.sd_time_s, '.2f')}"
        outcomes = " ".join(f"{name}={count}" for name, count in s.outcome_counts if count)
        lines.append(
            f"{s.task:<16} {s.controller:<10} {s.n_trials:>6d} {100 * s.success_rate:>7.1f}% {interval:>15} "
            f"{when:>15} {s.mean_slip:>9.3f} {s.max_slip:>9.3f} {s.mean_energy_j:>9.2f}  {outcomes}"
        )
    if summaries:
        lines.append(f"interval: {100 * summaries[0].confidence:g} % Wilson score interval of the success rate")
    return "\n".join(lines)


# --- JSON ---------------------------------------------------------------------

def _jsonable(value: Any, depth: int = 0) -> Any:
    """Plain JSON value of a setting.

    Numbers, strings and short sequences as such (non-finite numbers as None);
    objects with a ``name`` (terrain, geometry) by their name; other
    dataclasses (motor parameters) as dicts of their fields; anything else None.
    """
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.ndarray) and value.size <= 16:
        return [_jsonable(v, depth + 1) for v in value.tolist()]
    if isinstance(value, (list, tuple)) and len(value) <= 16:
        return [_jsonable(v, depth + 1) for v in value]
    name = getattr(value, "name", None)
    if isinstance(name, str):
        return name
    if dataclasses.is_dataclass(value) and not isinstance(value, type) and depth < 3:
        return {f.name: _jsonable(getattr(value, f.name), depth + 1) for f in dataclasses.fields(value)}
    return None


def task_settings(task: Task) -> dict[str, Any]:
    """The fields of a task as a JSON-ready dict (terrain and geometry by name).

    Parameters
    ----------
    task : Task
        A task of :mod:`rover_traction.simulation`.

    Returns
    -------
    dict
        ``{field name: value}``; numbers as numbers, objects by their ``name``.
    """
    return {f.name: _jsonable(getattr(task, f.name)) for f in dataclasses.fields(task)}


def write_json(
    path: str | Path,
    summaries: Sequence[EvaluationSummary],
    *,
    settings: Mapping[str, Any] | None = None,
    trials: Sequence[Mapping[str, Any]] | None = None,
) -> Path:
    """Write summaries (and optionally settings and per-trial data) to a JSON file.

    The document is ``{"format": JSON_FORMAT, "settings": {...},
    "summaries": [...], "trials": [...]}``; missing values are ``null``.

    Parameters
    ----------
    path : str or Path
        File to write (its folder must exist).
    summaries : sequence of EvaluationSummary
        The table.
    settings : mapping, optional
        JSON-serialisable description of the run (seed, rates, tasks).
    trials : sequence of mapping, optional
        JSON-serialisable per-trial records.

    Returns
    -------
    Path
        The path written.
    """
    path = Path(path)
    doc = {
        "format": JSON_FORMAT,
        "settings": dict(settings or {}),
        "summaries": [s.to_dict() for s in summaries],
        "trials": list(trials or []),
    }
    path.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return path


def read_json(path: str | Path) -> tuple[tuple[EvaluationSummary, ...], dict[str, Any]]:
    """Read a file written by :func:`write_json`.

    Returns
    -------
    summaries : tuple of EvaluationSummary
    document : dict
        The whole parsed document (settings, trials).

    Raises
    ------
    EvaluationError
        If the file is not a ``rover-eval`` JSON document.
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise EvaluationError(f"cannot read {path} as JSON: {error}") from error
    if not isinstance(doc, dict) or doc.get("format") != JSON_FORMAT:
        raise EvaluationError(f"{path} is not a {JSON_FORMAT!r} document")
    return tuple(EvaluationSummary.from_dict(s) for s in doc["summaries"]), doc


# --- plots --------------------------------------------------------------------

_TRACE_FIELDS = ("normal_forces_n", "torques_nm", "wheel_speeds_rad_s", "measured_wheel_speeds_rad_s")


def trace_figure(trace: Any, *, title: str | None = None):
    """Draw one simulated run like thesis figures 4-12 / 4-13.

    Three stacked panels against time: the normal forces of the six wheels
    (N), the wheel torques at the axle (N m), and the wheel angular speeds
    (rad/s), true (solid) and as measured by the tachometers (dotted steps,
    same colour).  Matplotlib is imported here and draws on its Agg canvas;
    no global backend is changed and no window opens.

    Parameters
    ----------
    trace : Trace or alike
        With ``time_s`` (T,) and ``normal_forces_n``, ``torques_nm``,
        ``wheel_speeds_rad_s``, ``measured_wheel_speeds_rad_s``, each (T, 6) in
        :data:`rover_model.kinematics.WHEEL_NAMES` order.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        Its three axes are ``figure.axes`` (forces, torques, speeds).

    Raises
    ------
    EvaluationError
        If an array is missing, has the wrong shape or a value is not finite.
    """
    time_s = np.asarray(getattr(trace, "time_s", None), dtype=float)
    if time_s.ndim != 1 or time_s.size < 1 or not np.all(np.isfinite(time_s)):
        raise EvaluationError(f"trace.time_s must be a finite array of shape (T,), T >= 1, got shape {time_s.shape}")
    data = {}
    for name in _TRACE_FIELDS:
        value = getattr(trace, name, None)
        if value is None:
            raise EvaluationError(f"the trace has no {name!r} array")
        array = np.asarray(value, dtype=float)
        if array.shape != (time_s.size, len(WHEEL_NAMES)):
            raise EvaluationError(
                f"trace.{name} must have shape ({time_s.size}, {len(WHEEL_NAMES)}), got shape {array.shape}"
            )
        if not np.all(np.isfinite(array)):
            raise EvaluationError(f"trace.{name} must be finite")
        data[name] = array

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    figure = Figure(figsize=(9.0, 9.0), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(3, 1, sharex=True)
    colours = [f"C{k}" for k in range(len(WHEEL_NAMES))]
    panels = (
        (axes[0], "normal_forces_n", "normal force (N)", "Wheel normal forces"),
        (axes[1], "torques_nm", "torque (N m)", "Wheel torques"),
    )
    for axis, name, label, heading in panels:
        for k, wheel in enumerate(WHEEL_NAMES):
            axis.plot(time_s, data[name][:, k], color=colours[k], label=wheel, linewidth=1.2)
        axis.set_ylabel(label)
        axis.set_title(heading, fontsize="medium")
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize="small", loc="center left", bbox_to_anchor=(1.01, 0.5))
    axis = axes[2]
    for k, wheel in enumerate(WHEEL_NAMES):
        axis.plot(time_s, data["wheel_speeds_rad_s"][:, k], color=colours[k], linewidth=1.2, label=wheel)
        axis.plot(time_s, data["measured_wheel_speeds_rad_s"][:, k], color=colours[k], linewidth=0.9,
                  linestyle=":", drawstyle="steps-post")
    handles, labels = axis.get_legend_handles_labels()
    handles += [Line2D([], [], color="k", linewidth=1.2), Line2D([], [], color="k", linewidth=0.9, linestyle=":")]
    labels += ["true", "measured"]
    axis.legend(handles, labels, fontsize="small", loc="center left", bbox_to_anchor=(1.01, 0.5))
    axis.set_ylabel("wheel speed (rad/s)")
    axis.set_title("Wheel angular speeds, true and measured", fontsize="medium")
    axis.set_xlabel("time (s)")
    axis.grid(True, alpha=0.3)
    if title:
        figure.suptitle(title)
    return figure


def plot_trace(trace: Any, path: str | Path, *, title: str | None = None, dpi: float = 100.0) -> Path:
    """Draw a run with :func:`trace_figure` and save it.

    Parameters
    ----------
    trace : Trace or alike
        As for :func:`trace_figure`.
    path : str or Path
        Image file; the format follows the suffix (``.png``, ``.pdf``, ``.svg``).
    title : str, optional
        Figure title.
    dpi : float
        Resolution of raster formats, dots per inch.

    Returns
    -------
    Path
        The path written.
    """
    path = Path(path)
    trace_figure(trace, title=title).savefig(path, dpi=dpi)
    return path


# --- jobs ---------------------------------------------------------------------

@dataclass(frozen=True)
class EvaluationJob:
    """One simulation to run: a task with one controller.

    Parameters
    ----------
    task : Task
        The task (built by :func:`rover_traction.simulation.make_task`).
    controller : str
        Controller name, one of :data:`rover_traction.registry.CONTROLLER_NAMES`
        (default parameters).
    n_trials : int
        Number of randomised trials.
    seed : int
        Seed of the trials' random draws.
    control_rate_hz : float
        Controller rate, Hz.
    randomisation : Randomisation
        Trial-to-trial variations.
    trace : bool
        Record trial 0 for a plot.
    show_progress : bool
        Write progress lines to stderr.
    plant : str
        The plant, one of :data:`rover_traction.plants.PLANT_NAMES`.
    """

    task: Task
    controller: str
    n_trials: int
    seed: int
    control_rate_hz: float
    randomisation: Randomisation
    trace: bool = False
    show_progress: bool = True
    plant: str = DEFAULT_PLANT

    @property
    def label(self) -> str:
        """``"task/controller"``."""
        return f"{self.task.name}/{self.controller}"


@dataclass(frozen=True)
class JobResult:
    """What :func:`run_job` hands back (picklable, without the simulator's objects).

    Parameters
    ----------
    summary : EvaluationSummary
    trials : dict
        Per-trial data, JSON-ready: outcome names and the numeric arrays as lists
        (non-finite values as None).
    trace : dict of numpy.ndarray or None
        The trace arrays of trial 0 when asked, else None.
    elapsed_s : float
        Wall time of the simulation, s.
    """

    summary: EvaluationSummary
    trials: dict[str, Any]
    trace: dict[str, np.ndarray] | None
    elapsed_s: float


class _Progress:
    """Writes ``rover-eval: task/controller  40 %`` lines on stderr every 10 %."""

    def __init__(self, label: str, enabled: bool) -> None:
        self.label = label
        self.enabled = enabled
        self.last_decile = -1

    def write(self, text: str) -> None:
        if self.enabled:
            sys.stderr.write(f"{PROG}: {self.label:<28} {text}\n")
            sys.stderr.flush()

    def __call__(self, fraction: float) -> None:
        if not (isinstance(fraction, (int, float, np.floating)) and math.isfinite(fraction)):
            return
        decile = int(math.floor(10.0 * min(max(float(fraction), 0.0), 1.0) + 1e-9))
        if decile > self.last_decile:
            self.last_decile = decile
            self.write(f"{10 * decile:3d} %")


def _trial_records(trials: Any) -> dict[str, Any]:
    outcome = np.asarray(trials.outcome).astype(int)
    names = {int(m): m.name for m in Outcome}
    doc: dict[str, Any] = {"outcome": [names.get(int(code), str(int(code))) for code in outcome]}
    for name in ("time_s", "distance_m", "mean_slip", "max_slip", "max_traction_ratio", "energy_j",
                 "mu_static", "mu_dynamic"):
        values = getattr(trials, name, None)
        if values is not None:
            doc[name] = [float(v) if math.isfinite(v) else None for v in np.asarray(values, dtype=float).tolist()]
    return doc


def run_job(job: EvaluationJob) -> JobResult:
    """Simulate one (task, controller) combination and summarise it.

    Runs in the calling process or in a worker of ``--jobs``.

    Parameters
    ----------
    job : EvaluationJob

    Returns
    -------
    JobResult
    """
    progress = _Progress(job.label, job.show_progress)
    progress(0.0)
    controller = make_controller(job.controller)
    start = time.perf_counter()
    result = simulate(
        job.task, controller, n_trials=job.n_trials, seed=job.seed, control_rate_hz=job.control_rate_hz,
        sensors=SensorParams(), randomisation=job.randomisation, trace=job.trace, progress=progress,
        plant=plant_factory(job.plant),
    )
    elapsed = time.perf_counter() - start
    if progress.last_decile < 10:
        progress(1.0)
    summary = summarise(result, job.task.name, job.controller)
    progress.write(f"done in {elapsed:.1f} s: {summary.successes}/{summary.n_trials} reached the goal")
    trace = None
    if job.trace and getattr(result, "trace", None) is not None:
        trace = {}
        for name in ("time_s", "position_m", "speed_m_s", "wheel_states", *_TRACE_FIELDS):
            value = getattr(result.trace, name, None)
            if value is not None:
                trace[name] = np.asarray(value)
    return JobResult(summary=summary, trials=_trial_records(result.trials), trace=trace, elapsed_s=elapsed)


# --- command line -------------------------------------------------------------

_positive_int = validation.argument(int, low=1)
_seed = validation.argument(int, low=0)
_finite = validation.argument(float)
_positive = validation.argument(float, low=0, low_open=True)
_non_negative = validation.argument(float, low=0)


#: ``--custom-*`` option destinations and the :class:`Task` fields they set.
_CUSTOM_OPTIONS = {
    "custom_slope_deg": "slope_deg",
    "custom_step_height_m": "step_height_m",
    "custom_mu_static": "mu_static",
    "custom_mu_dynamic": "mu_dynamic",
}


def _parser() -> argparse.ArgumentParser:
    tasks = tuple(dict.fromkeys((*TASK_NAMES, CUSTOM_TASK)))
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Compare traction controllers in closed-loop simulation (thesis 5.3.2): success rate with "
                    "Wilson interval, time to goal, wheel slip and energy per task and controller.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--task", nargs="+", choices=tasks, default=list(DEFAULT_TASKS), metavar="TASK",
                   help=f"tasks to run: {', '.join(tasks)}")
    p.add_argument("--controller", nargs="+", choices=CONTROLLER_NAMES, default=list(DEFAULT_CONTROLLERS),
                   metavar="CONTROLLER", help=f"controllers to compare: {', '.join(CONTROLLER_NAMES)}")
    p.add_argument("--plant", choices=PLANT_NAMES, default=DEFAULT_PLANT,
                   help="the rover the controllers drive: " + "; ".join(f"{e.name}, {e.summary}" for e in PLANTS))
    p.add_argument("--trials", type=_positive_int, default=200, help="randomised trials per task and controller")
    p.add_argument("--seed", type=_seed, default=0,
                   help="seed of the random draws (the same for every combination)")
    p.add_argument("--jobs", type=_positive_int, default=1,
                   help="worker processes; each (task, controller) combination is one job")
    p.add_argument("--geometry", default="fsrl",
                   help=f"geometry preset ({', '.join(sorted(PRESETS))}) or a ROS 2 parameter file (.yaml)")
    p.add_argument("--control-rate-hz", type=_positive, default=100.0, help="controller rate, Hz")
    p.add_argument("--time-limit-s", type=_positive, default=None,
                   help="time limit of every task, s (default: the task's own)")
    p.add_argument("--goal-distance-m", type=_positive, default=None,
                   help="distance to the goal of every task, m (default: the task's own)")
    p.add_argument("--friction-margin", type=_positive, default=None,
                   help="set every task's static friction to this multiple of the most the rover needs to stand "
                        "anywhere on its path (static torque distribution of least slip ratio); the thesis's 18 "
                        "degree slope had 1.016 (mu_s = 0.33 against tan 18 deg); default: each task's own friction")
    p.add_argument("--no-randomisation", action="store_true",
                   help="identical trials: no friction, start or motor variations and no sensor noise")
    custom = p.add_argument_group("custom task", "course of --task custom")
    custom.add_argument("--custom-slope-deg", type=_finite, default=None, help="slope angle, degrees")
    custom.add_argument("--custom-step-height-m", type=_non_negative, default=None,
                        help="height of the step before the slope, m")
    custom.add_argument("--custom-mu-static", type=_positive, default=None, help="static friction coefficient")
    custom.add_argument("--custom-mu-dynamic", type=_positive, default=None,
                        help="dynamic friction coefficient (default: the static one times the default ratio)")
    p.add_argument("--json", type=Path, default=None, help="write summaries and per-trial data to this JSON file")
    p.add_argument("--plot-dir", type=Path, default=None,
                   help="write a plot of trial 0 of every combination (TASK_CONTROLLER.png) to this folder")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    return p


def _load_geometry(spec: str) -> RoverGeometry:
    try:
        return load_geometry(spec)
    except GeometryError as error:
        raise EvaluationError(f"--geometry: {error}") from None


def _build_tasks(args: argparse.Namespace, geometry: RoverGeometry) -> list[Task]:
    custom = {field: getattr(args, dest) for dest, field in _CUSTOM_OPTIONS.items() if getattr(args, dest) is not None}
    if custom and CUSTOM_TASK not in args.task:
        given = ", ".join("--" + dest.replace("_", "-") for dest in _CUSTOM_OPTIONS if getattr(args, dest) is not None)
        raise EvaluationError(f"{given} describe the custom task; add 'custom' to --task or drop them")
    if "mu_static" in custom and "mu_dynamic" not in custom:
        # Keep the default ratio of dynamic to static friction.
        defaults = {f.name: f.default for f in dataclasses.fields(Task)}
        custom["mu_dynamic"] = custom["mu_static"] * defaults["mu_dynamic"] / defaults["mu_static"]
    if args.friction_margin is not None and ("mu_static" in custom or "mu_dynamic" in custom):
        raise EvaluationError("--friction-margin sets the friction itself; drop --custom-mu-static/--custom-mu-dynamic")
    overrides = {}
    if args.friction_margin is not None:
        overrides["friction_margin"] = args.friction_margin
    if args.time_limit_s is not None:
        overrides["time_limit_s"] = args.time_limit_s
    if args.goal_distance_m is not None:
        overrides["goal_distance_m"] = args.goal_distance_m
    tasks = []
    for name in dict.fromkeys(args.task):        # drop repeats, keep order
        extra = custom if name == CUSTOM_TASK else {}
        tasks.append(make_task(name, geometry=geometry, **extra, **overrides))
    return tasks


def _run_jobs(jobs: list[EvaluationJob], workers: int) -> list[JobResult]:
    if workers == 1 or len(jobs) == 1:
        return [run_job(job) for job in jobs]
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs))) as pool:
        return list(pool.map(run_job, jobs))


def run(args: argparse.Namespace, say: Callable[[str], None] = print) -> tuple[EvaluationSummary, ...]:
    """Run the evaluation described by parsed arguments; print the table; return the summaries.

    Raises
    ------
    RoverModelError
        If an option is invalid for the simulator or a file cannot be written.
    """
    geometry = _load_geometry(args.geometry)
    tasks = _build_tasks(args, geometry)
    if args.no_randomisation:
        randomisation = Randomisation(mu_rel_sd=0.0, start_sd_m=0.0, motor_rel_sd=0.0, sensor_noise=False)
    else:
        randomisation = Randomisation()
    if args.plot_dir is not None:
        if importlib.util.find_spec("matplotlib") is None:
            raise EvaluationError("--plot-dir needs matplotlib, which this interpreter cannot import")
        if args.plot_dir.exists() and not args.plot_dir.is_dir():
            raise EvaluationError(f"--plot-dir {args.plot_dir} exists and is not a folder")
        args.plot_dir.mkdir(parents=True, exist_ok=True)
    if args.json is not None and not args.json.parent.is_dir():
        raise EvaluationError(f"--json {args.json}: the folder {args.json.parent} does not exist")
    jobs = [
        EvaluationJob(task=task, controller=controller, n_trials=args.trials, seed=args.seed,
                      control_rate_hz=args.control_rate_hz, randomisation=randomisation,
                      trace=args.plot_dir is not None, show_progress=not args.quiet, plant=args.plant)
        for task in tasks for controller in dict.fromkeys(args.controller)
    ]
    say(f"{PROG}: {geometry.name} rover on the {args.plant} plant, {len(tasks)} task(s) x {len(jobs) // len(tasks)} controller(s), "
        f"{args.trials} trials each, seed {args.seed}, control at {args.control_rate_hz:g} Hz, "
        f"{min(args.jobs, len(jobs))} worker(s)")
    results = _run_jobs(jobs, args.jobs)
    summaries = tuple(r.summary for r in results)
    say(format_table(summaries))
    if args.plot_dir is not None:
        for job, result in zip(jobs, results):
            if result.trace is None:
                say(f"  no plot of {job.label}: its trial 0 recorded no time step")
                continue
            trace = argparse.Namespace(**result.trace)
            path = plot_trace(trace, args.plot_dir / f"{job.task.name}_{job.controller}.png",
                              title=f"{job.task.name}, {job.controller} controller, trial 0 (seed {args.seed})")
            say(f"  wrote {path}")
    if args.json is not None:
        settings = {
            "geometry": geometry.name, "plant": args.plant, "trials": args.trials, "seed": args.seed,
            "control_rate_hz": args.control_rate_hz,
            "randomisation": {f.name: _jsonable(getattr(randomisation, f.name))
                              for f in dataclasses.fields(randomisation)},
            "tasks": {task.name: task_settings(task) for task in tasks},
            "elapsed_s": {job.label: result.elapsed_s for job, result in zip(jobs, results)},
        }
        records = [{"task": job.task.name, "controller": job.controller, **result.trials}
                   for job, result in zip(jobs, results)]
        write_json(args.json, summaries, settings=settings, trials=records)
        say(f"  wrote {args.json}")
    return summaries


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``rover-eval``; returns the process exit code.

    0 on success (whatever the trials' outcomes), 2 for invalid arguments or
    inputs the simulator rejects, 130 when interrupted.
    """
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:          # --help (0) and argument errors (2), already reported by argparse
        return int(stop.code or 0)
    try:
        run(args)
    except (RoverModelError, OSError) as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
