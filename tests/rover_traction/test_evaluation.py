"""Tests of the controller evaluation (thesis 5.3.2): Wilson interval, summaries, JSON, plots and ``rover-eval``."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model.errors import RoverModelError
from rover_model.kinematics import WHEEL_NAMES
from rover_traction.evaluation import (JSON_FORMAT, EvaluationError, EvaluationSummary, format_table, main,
                                       read_json, summarise, summary_table, trace_figure, wilson_interval,
                                       write_json)
from rover_traction.plants import PLANT_NAMES
from rover_traction.simulation import Outcome

REPO_ROOT = Path(__file__).resolve().parents[2]
Z95 = 1.959963984540054            # two-sided 95 % standard normal quantile
HAS_MATPLOTLIB = importlib.util.find_spec("matplotlib") is not None
needs_matplotlib = pytest.mark.skipif(not HAS_MATPLOTLIB, reason="matplotlib is not installed")


# --- Wilson interval ------------------------------------------------------------

@pytest.mark.parametrize("successes, n, expected", [
    # 0 of n: [0, z^2 / (n + z^2)]; n of n: [n / (n + z^2), 1].
    (0, 10, (0.0, Z95 ** 2 / (10 + Z95 ** 2))),
    (10, 10, (10 / (10 + Z95 ** 2), 1.0)),
    # 5 of 10, by hand: centre 1/2, half-width z / (1 + z^2/10) sqrt(1/40 + z^2/400) = 0.263407.
    (5, 10, (0.236593, 0.763407)),
    (0, 10, (0.0, 0.277533)),
    (10, 10, (0.722467, 1.0)),
    # 1 of 1: [1 / (1 + z^2), 1] = [0.206549, 1].
    (1, 1, (0.206549, 1.0)),
])
def test_wilson_interval_hand_values(successes, n, expected):
    assert_allclose(wilson_interval(successes, n), expected, atol=1e-6)


@pytest.mark.parametrize("successes, n, confidence", [
    (0, 10, 0.95), (5, 10, 0.95), (10, 10, 0.95), (17, 20, 0.95), (12, 20, 0.95),
    (170, 200, 0.95), (120, 200, 0.95), (54, 200, 0.95), (126, 200, 0.95),
    (3, 7, 0.90), (1, 2, 0.99), (199, 200, 0.5),
])
def test_wilson_interval_matches_scipy(successes, n, confidence):
    stats = pytest.importorskip("scipy.stats")
    ci = stats.binomtest(successes, n).proportion_ci(confidence_level=confidence, method="wilson")
    assert_allclose(wilson_interval(successes, n, confidence), (ci.low, ci.high), atol=1e-12)


@pytest.mark.parametrize("n", [1, 2, 10, 200])
def test_wilson_interval_contains_rate_and_narrows_with_confidence(n):
    for k in range(n + 1):
        low95, high95 = wilson_interval(k, n, 0.95)
        low50, high50 = wilson_interval(k, n, 0.50)
        assert 0.0 <= low95 <= low50 <= k / n <= high50 <= high95 <= 1.0
        # The interval of k failures mirrors that of k successes.
        assert_allclose(wilson_interval(n - k, n), (1 - high95, 1 - low95), atol=1e-12)


@pytest.mark.parametrize("successes, n, confidence", [
    (11, 10, 0.95), (0, 0, 0.95), (-1, 10, 0.95), (2.0, 10, 0.95), (True, 10, 0.95), (1, 10.0, 0.95),
    (1, 10, 0.0), (1, 10, 1.0), (1, 10, float("nan")), (1, 10, "0.95"),
])
def test_wilson_interval_rejects_bad_inputs(successes, n, confidence):
    with pytest.raises(EvaluationError):
        wilson_interval(successes, n, confidence)
    assert issubclass(EvaluationError, RoverModelError)


# --- summaries ------------------------------------------------------------------

R, ST, SB, TI, TO, NP = (int(o) for o in (Outcome.REACHED, Outcome.STALLED, Outcome.SLID_BACK, Outcome.TIPPED,
                                          Outcome.TIMEOUT, Outcome.NO_POSTURE))


def synthetic_result(**changes):
    """Eight trials: four reached the goal (at 10, 12, 14, 20 s), the others failed four ways."""
    trials = dict(
        outcome=np.array([R, R, SB, R, TO, ST, R, NP]),
        time_s=np.array([10.0, 12.0, 30.0, 14.0, 60.0, 8.5, 20.0, 0.01]),
        distance_m=np.array([0.5, 0.5, -0.02, 0.5, 0.3, 0.1, 0.5, 0.0]),
        mean_slip=np.array([0.1, 0.2, 0.6, 0.1, 0.3, 0.5, 0.2, 0.0]),
        max_slip=np.array([0.4, 0.5, 1.0, 0.3, 0.7, 0.9, 0.6, 0.0]),
        energy_j=np.array([2.0, 2.5, 4.0, 2.0, 6.0, 1.5, 3.0, 0.0]),
    )
    trials.update(changes)
    return SimpleNamespace(trials=SimpleNamespace(**trials))


def test_summary_of_synthetic_trials():
    s = summarise(synthetic_result(), "slope18", "fuzzy")
    assert (s.task, s.controller, s.n_trials, s.successes) == ("slope18", "fuzzy", 8, 4)
    assert s.success_rate == 0.5
    assert_allclose((s.success_ci_low, s.success_ci_high), wilson_interval(4, 8), atol=0.0)
    assert s.confidence == 0.95
    # Successful times 10, 12, 14, 20: mean 14, sample variance (16 + 4 + 0 + 36) / 3.
    assert_allclose(s.mean_time_s, 14.0, atol=1e-12)
    assert_allclose(s.sd_time_s, math.sqrt(56.0 / 3.0), atol=1e-12)
    assert_allclose(s.mean_slip, 2.0 / 8.0, atol=1e-12)
    assert s.max_slip == 1.0
    assert_allclose(s.mean_energy_j, 21.0 / 8.0, atol=1e-12)
    assert s.counts == {"REACHED": 4, "STALLED": 1, "SLID_BACK": 1, "TIPPED": 0, "TIMEOUT": 1, "NO_POSTURE": 1}
    assert [name for name, _ in s.outcome_counts] == [o.name for o in Outcome]
    assert sum(s.counts.values()) == s.n_trials


def test_summary_without_successes_has_no_time():
    failed = synthetic_result(outcome=np.full(8, SB))
    s = summarise(failed, "step_then_slope", "pi", confidence=0.9)
    assert s.successes == 0 and s.success_rate == 0.0
    assert s.mean_time_s is None and s.sd_time_s is None
    assert_allclose((s.success_ci_low, s.success_ci_high), wilson_interval(0, 8, 0.9), atol=0.0)
    one = summarise(synthetic_result(outcome=np.array([R] + [TO] * 7)), "t", "c")
    assert one.mean_time_s == 10.0 and one.sd_time_s is None


def test_summary_ignores_times_of_failed_trials_only():
    # A failed trial's time may be anything; a successful one's must be finite.
    times = np.array([10.0, 12.0, np.nan, 14.0, np.inf, 8.5, 20.0, 0.01])
    assert summarise(synthetic_result(time_s=times), "t", "c").mean_time_s == 14.0
    with pytest.raises(EvaluationError, match="time to the goal"):
        summarise(synthetic_result(time_s=np.where(np.arange(8) == 0, np.nan, 1.0)), "t", "c")


@pytest.mark.parametrize("changes, match", [
    ({"outcome": np.array([R, 9, R, R, R, R, R, R])}, "unknown outcome codes"),
    ({"outcome": np.zeros(8)}, "integer outcome codes"),
    ({"outcome": np.array([], dtype=int)}, "without trials"),
    ({"time_s": np.ones(7)}, r"shape \(8,\)"),
    ({"mean_slip": np.ones((8, 1))}, r"shape \(8,\)"),
    ({"max_slip": np.full(8, np.nan)}, "max_slip must be finite"),
    ({"energy_j": np.array([1, 1, 1, 1, 1, 1, 1, np.inf])}, "energy_j must be finite"),
])
def test_summary_rejects_bad_results(changes, match):
    with pytest.raises(EvaluationError, match=match):
        summarise(synthetic_result(**changes), "t", "c")


def test_summary_needs_trials():
    with pytest.raises(EvaluationError, match="trials"):
        summarise(object(), "t", "c")
    del_energy = SimpleNamespace(trials=SimpleNamespace(outcome=np.array([R]), time_s=np.ones(1),
                                                        mean_slip=np.zeros(1), max_slip=np.zeros(1)))
    with pytest.raises(EvaluationError, match="energy_j"):
        summarise(del_energy, "t", "c")


def test_summary_table_keeps_order_and_rejects_repeats():
    good, bad = synthetic_result(), synthetic_result(outcome=np.full(8, TI))
    rows = summary_table({("slope18", "pi"): bad, ("slope18", "fuzzy"): good, ("flat", "pi"): good})
    assert [(r.task, r.controller, r.successes) for r in rows] == [
        ("slope18", "pi", 0), ("slope18", "fuzzy", 4), ("flat", "pi", 4)]
    with pytest.raises(EvaluationError, match="appears twice"):
        summary_table([(("flat", "pi"), good), (("flat", "pi"), bad)])
    text = format_table(rows)
    lines = text.splitlines()
    assert len(lines) == 2 + 3 + 1
    assert lines[2].split()[:5] == ["slope18", "pi", "8", "0.0%", "["]
    assert "TIPPED=8" in lines[2] and "REACHED=4" in lines[3]
    assert "14.00 +- 4.32" in lines[3]            # sqrt(56 / 3) = 4.32
    assert "Wilson" in lines[-1]


# --- JSON -----------------------------------------------------------------------

def test_json_round_trip(tmp_path):
    rows = summary_table({("slope18", "fuzzy"): synthetic_result(),
                          ("slope18", "pi"): synthetic_result(outcome=np.full(8, TO))})
    settings = {"seed": 3, "trials": 8, "tasks": {"slope18": {"mu_static": 0.33}}}
    records = [{"task": "slope18", "controller": "fuzzy", "time_s": [1.0, None]}]
    path = write_json(tmp_path / "eval.json", rows, settings=settings, trials=records)
    back, doc = read_json(path)
    assert back == rows
    assert back[1].mean_time_s is None and back[1].counts["TIMEOUT"] == 8
    assert doc["format"] == JSON_FORMAT
    assert doc["settings"] == settings and doc["trials"] == records
    raw = json.loads(path.read_text())
    assert raw["summaries"][0]["outcome_counts"]["REACHED"] == 4
    assert raw["summaries"][1]["sd_time_s"] is None


def test_read_json_rejects_other_documents(tmp_path):
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(EvaluationError, match=JSON_FORMAT):
        read_json(other)
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    with pytest.raises(EvaluationError, match="cannot read"):
        read_json(broken)
    doc = summarise(synthetic_result(), "t", "c").to_dict()
    doc["extra"] = 1
    with pytest.raises(EvaluationError, match="unknown"):
        EvaluationSummary.from_dict(doc)


# --- plots ----------------------------------------------------------------------

def synthetic_trace(samples=50):
    t = np.linspace(0.01, 0.5, samples)
    ramp = np.outer(t, np.arange(1.0, 7.0))
    return SimpleNamespace(time_s=t, normal_forces_n=10.0 + ramp, torques_nm=0.1 * ramp,
                           wheel_speeds_rad_s=ramp, measured_wheel_speeds_rad_s=ramp + 0.01)


@needs_matplotlib
def test_trace_figure_has_three_labelled_panels():
    figure = trace_figure(synthetic_trace(), title="slope18, fuzzy")
    forces, torques, speeds = figure.axes[:3]
    assert forces.get_ylabel() == "normal force (N)"
    assert torques.get_ylabel() == "torque (N m)"
    assert speeds.get_ylabel() == "wheel speed (rad/s)"
    assert speeds.get_xlabel() == "time (s)"
    for axis in (forces, torques):
        assert [text.get_text() for text in axis.get_legend().get_texts()] == list(WHEEL_NAMES)
    assert [text.get_text() for text in speeds.get_legend().get_texts()] == [*WHEEL_NAMES, "true", "measured"]
    # Six true and six measured speed lines; the data are drawn as given.
    assert len(speeds.get_lines()) == 12
    assert_allclose(forces.get_lines()[2].get_ydata(), 10.0 + 3.0 * synthetic_trace().time_s, atol=1e-12)
    assert figure.get_suptitle() == "slope18, fuzzy"


@needs_matplotlib
@pytest.mark.parametrize("name, value, match", [
    ("time_s", np.array([0.0, np.nan]), "time_s"),
    ("torques_nm", np.zeros((50, 5)), r"shape \(50, 6\)"),
    ("normal_forces_n", None, "no 'normal_forces_n'"),
    ("wheel_speeds_rad_s", np.full((50, 6), np.inf), "finite"),
])
def test_trace_figure_rejects_bad_traces(name, value, match):
    trace = synthetic_trace()
    setattr(trace, name, value)
    with pytest.raises(EvaluationError, match=match):
        trace_figure(trace)


# --- command line ---------------------------------------------------------------

def test_help(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: rover-eval")
    for option in ("--task", "--controller", "--trials", "--seed", "--jobs", "--json", "--plot-dir",
                   "--custom-slope-deg", "--custom-step-height-m", "--custom-mu-static", "--geometry",
                   "--control-rate-hz", "--plant"):
        assert option in out


@pytest.mark.parametrize("argv, message", [
    (["--task", "moon"], "invalid choice: 'moon'"),
    (["--controller", "pid"], "invalid choice: 'pid'"),
    (["--trials", "0"], "expected a whole number >= 1"),
    (["--trials", "many"], "expected a whole number >= 1"),
    (["--seed", "-1"], "expected a whole number >= 0"),
    (["--jobs", "1.5"], "expected a whole number >= 1"),
    (["--control-rate-hz", "nan"], "expected a finite number"),
    (["--control-rate-hz", "-10"], "expected a number > 0"),
    (["--custom-mu-static", "0"], "expected a number > 0"),
    (["--custom-step-height-m", "-0.01"], "expected a number >= 0"),
    (["--time-limit-s", "inf"], "expected a finite number"),
    (["--unknown-option"], "unrecognized arguments"),
    (["--plant", "gazebo"], "invalid choice: 'gazebo'"),
])
def test_argument_errors_exit_2(argv, message, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert message in captured.err
    assert captured.out == ""


@pytest.mark.parametrize("argv, message", [
    (["--task", "flat", "--custom-slope-deg", "20"], "--custom-slope-deg describe the custom task"),
    (["--task", "flat", "--geometry", "rover9"], "neither a preset"),
    (["--task", "custom", "--custom-mu-static", "0.3", "--custom-mu-dynamic", "0.4"], "mu_dynamic"),
])
def test_input_errors_exit_2(argv, message, capsys, tmp_path):
    assert main([*argv, "--trials", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rover-eval: error: ")
    assert message in err


def test_json_folder_must_exist(capsys, tmp_path):
    assert main(["--task", "flat", "--json", str(tmp_path / "missing" / "out.json")]) == 2
    assert "does not exist" in capsys.readouterr().err


SHORT_FLAT = ["--task", "flat", "--goal-distance-m", "0.03", "--time-limit-s", "2", "--trials", "2", "--seed", "1"]


@needs_matplotlib
def test_end_to_end_run_writes_json_and_plots(tmp_path, capsys):
    out = tmp_path / "eval.json"
    plots = tmp_path / "plots"
    code = main([*SHORT_FLAT, "--controller", "pi", "off", "--control-rate-hz", "50",
                 "--json", str(out), "--plot-dir", str(plots)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    # Progress on stderr, per combination, in percent, up to 100 %.
    for label in ("flat/pi", "flat/off"):
        lines = [line for line in captured.err.splitlines() if label in line]
        assert any(line.rstrip().endswith("0 %") for line in lines)
        assert any(line.rstrip().endswith("100 %") for line in lines)
    table = [line.split() for line in captured.out.splitlines() if line.startswith("flat ")]
    assert [row[1] for row in table] == ["pi", "off"]
    summaries, doc = read_json(out)
    assert [(s.task, s.controller, s.n_trials) for s in summaries] == [("flat", "pi", 2), ("flat", "off", 2)]
    # With no torque the rover cannot move: the "off" controller never reaches the goal.
    off = summaries[1]
    assert off.successes == 0 and off.counts["REACHED"] == 0
    for s in summaries:
        assert sum(s.counts.values()) == 2
        assert 0.0 <= s.success_ci_low <= s.success_rate <= s.success_ci_high <= 1.0
    assert doc["settings"]["seed"] == 1 and doc["settings"]["control_rate_hz"] == 50.0
    task = doc["settings"]["tasks"]["flat"]
    assert task["goal_distance_m"] == 0.03 and task["time_limit_s"] == 2.0
    assert [(r["task"], r["controller"], len(r["outcome"])) for r in doc["trials"]] == [
        ("flat", "pi", 2), ("flat", "off", 2)]
    for name in ("flat_pi.png", "flat_off.png"):
        data = (plots / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_plant_option_chooses_the_plant(tmp_path, capsys):
    """A tiny run on each plant: the JSON and the heading name the plant, and the two plants' trials differ (the
    same randomised trials, driven by different physics)."""
    distances = {}
    for plant in PLANT_NAMES:
        out = tmp_path / f"{plant}.json"
        code = main([*SHORT_FLAT, "--controller", "pi", "--plant", plant, "--quiet", "--json", str(out)])
        captured = capsys.readouterr()
        assert code == 0, captured.err
        assert f"on the {plant} plant" in captured.out
        summaries, doc = read_json(out)
        assert doc["settings"]["plant"] == plant
        assert [(s.task, s.controller, s.n_trials) for s in summaries] == [("flat", "pi", 2)]
        distances[plant] = doc["trials"][0]["distance_m"]
        assert all(d > 0.0 for d in distances[plant])        # the PI controller drives the rover on both
    assert distances["quasi_static"] != distances["mujoco"]


def test_custom_task_options_reach_the_task(tmp_path, capsys):
    out = tmp_path / "custom.json"
    code = main(["--task", "custom", "--custom-slope-deg", "10", "--custom-step-height-m", "0",
                 "--custom-mu-static", "0.5", "--goal-distance-m", "0.02", "--time-limit-s", "1.5",
                 "--trials", "2", "--controller", "fuzzy", "--no-randomisation", "--quiet", "--json", str(out)])
    assert code == 0, capsys.readouterr().err
    summaries, doc = read_json(out)
    assert [(s.task, s.controller, s.n_trials) for s in summaries] == [("custom", "fuzzy", 2)]
    task = doc["settings"]["tasks"]["custom"]
    # Without --custom-mu-dynamic the dynamic friction keeps the default ratio 0.5 / 0.6.
    assert_allclose((task["mu_static"], task["mu_dynamic"]), (0.5, 0.5 * 0.5 / 0.6), atol=1e-12)
    assert doc["settings"]["randomisation"] == {"mu_rel_sd": 0.0, "start_sd_m": 0.0, "motor_rel_sd": 0.0,
                                                "sensor_noise": False}
    # Without randomisation the two trials are identical.
    trials = doc["trials"][0]
    assert trials["outcome"][0] == trials["outcome"][1]
    assert trials["time_s"][0] == trials["time_s"][1] and trials["energy_j"][0] == trials["energy_j"][1]


def test_worker_processes_give_the_same_results(tmp_path, capsys):
    serial, parallel = tmp_path / "serial.json", tmp_path / "parallel.json"
    common = [*SHORT_FLAT, "--controller", "pi", "off", "--control-rate-hz", "50", "--quiet"]
    assert main([*common, "--json", str(serial)]) == 0
    assert main([*common, "--jobs", "2", "--json", str(parallel)]) == 0
    capsys.readouterr()
    rows_serial, doc_serial = read_json(serial)
    rows_parallel, doc_parallel = read_json(parallel)
    assert rows_serial == rows_parallel
    assert doc_serial["trials"] == doc_parallel["trials"]


def test_console_script_is_registered():
    setup_py = (REPO_ROOT / "rover_traction" / "setup.py").read_text()
    assert "'rover-eval = rover_traction.evaluation:main'" in setup_py
