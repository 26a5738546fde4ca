"""The estimators against the MuJoCo plant (``estimator-check``): error statistics, the flat ground's documented
normal-force discrepancy (the statics lump every weight at the centre of mass), the posture on flat ground, the
odometry's drift where wheels slip, and the command line."""

from __future__ import annotations

import functools
import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model.errors import RoverModelError
from rover_traction.estimator_check import CHECK_TASKS, QUANTITIES, check_course, error_stats, main
from rover_traction.mujoco_model import MujocoSettings
from rover_traction.mujoco_plant import MujocoPlant
from rover_traction.simulation import Randomisation
from rover_traction.tasks import make_task

QUIET = Randomisation(mu_rel_sd=0.0, start_sd_m=0.0, motor_rel_sd=0.0, sensor_noise=False)


def test_error_stats_reference_values():
    s = error_stats("normal_force", "N", ("a", "b"), [[1.0, -2.0], [-1.0, 0.0], [1.0, 2.0]])
    assert_allclose(s.rms, [1.0, math.sqrt(8.0 / 3.0)])
    assert s.max_abs == (1.0, 2.0) and s.samples == 3
    assert_allclose(s.mean, [1.0 / 3.0, 0.0])
    assert math.isclose(s.rms_all, math.sqrt((1.0 + 8.0 / 3.0) / 2.0)) and s.max_all == 2.0
    empty = error_stats("x", "m", ("a",), np.zeros((0, 1)))
    assert empty.samples == 0 and math.isnan(empty.rms_all) and math.isnan(empty.rms[0])


def _lumping_error_n(task) -> np.ndarray:
    """MuJoCo's per-wheel normal forces at rest with the weight lumped at the centre of mass (the statics' model,
    equal to the statics within 0.05 N, test_mujoco_plant) less those with every mass where it is, N."""
    normal = {}
    for weight_at in ("centre_of_mass", "parts"):
        plant = MujocoPlant(task, randomisation=QUIET, settings=MujocoSettings(weight_at=weight_at))
        for _ in range(50):
            plant.advance(plant.initial_torques_nm)
        normal[weight_at] = plant.normal[0]
    return normal["centre_of_mass"] - normal["parts"]


def test_flat_ground_normal_force_error_is_the_lumping_error():
    """Driving on flat ground with the true pose, the force estimate's mean error per wheel is the statics' lumping
    error (about -1.44 N at each end wheel, +2.88 N at each middle one: thesis 3.2 routes the weight of wheels,
    bogies and rockers through the centre of mass) plus what driving adds in the world of the statics' own
    masses; the latter is measured with MuJoCo's weight lumped as well, so the difference of the two runs is the
    lumping error alone, to 0.01 N (the same trial, seed and controller)."""
    task = make_task("flat", time_limit_s=3.0)
    checks = {w: check_course(task, pose="truth", plant=functools.partial(MujocoPlant,
                                                                          settings=MujocoSettings(weight_at=w)))
              for w in ("parts", "centre_of_mass")}
    lumping = _lumping_error_n(task)
    assert_allclose(lumping, [-1.44, 2.88, -1.44, -1.44, 2.88, -1.44], atol=0.01)
    parts, lumped = (np.array(checks[w].error("normal_force").mean) for w in ("parts", "centre_of_mass"))
    assert_allclose(parts - lumped, lumping, atol=0.01)
    # In the statics' own world the driving error is small: the soft wheels' rolling shifts about 0.3 N from the
    # front wheels to the rear ones; the middle wheels agree to 0.05 N.
    assert np.abs(lumped).max() < 0.35 and np.abs(lumped[[1, 4]]).max() < 0.05
    for c in checks.values():
        assert c.samples >= 50 and c.no_posture == 0 and c.inconsistent == 0


def test_flat_ground_posture_is_exact_but_for_the_contacts_give():
    """On flat ground with the true pose the posture estimate matches MuJoCo's to the soft contacts' penetration
    (the body sits about 0.01 mm lower than on rigid wheels): height within 0.02 mm, angles within 0.01 deg."""
    c = check_course(make_task("flat", time_limit_s=2.0), pose="truth")
    assert c.error("body_position").max_abs[2] < 2e-5
    assert c.error("body_attitude").max_all < math.radians(0.01)
    assert c.error("suspension").max_all < math.radians(0.01)


@pytest.mark.slow
def test_odometry_runs_ahead_where_the_wheels_slip():
    """On the thesis's 18 degree slope at mu_s 0.33 the wheels slip and the rover stalls: wheel odometry overstates
    the distance, so the posture estimated from it is tens of centimetres ahead, on the slope where the rover is not;
    from the true pose the same posture errors are small.  Two 29 s trials: 1-2 min."""
    task = make_task("slope18")
    odometry, truth = (check_course(task, pose=pose) for pose in ("odometry", "truth"))
    assert odometry.outcome != "REACHED"
    assert odometry.error("body_position").mean[0] > 0.05
    assert odometry.error("body_position").max_abs[0] > 0.2
    assert truth.error("body_position").max_abs[0] < 1e-9
    assert truth.error("body_attitude").max_all < 0.1 * odometry.error("body_attitude").max_all


def test_unknown_pose_source():
    with pytest.raises(RoverModelError, match="unknown pose source 'gps'; choose one of odometry, truth"):
        check_course(make_task("flat"), pose="gps")


def test_help(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: estimator-check")
    for option in ("--course", "--pose", "--plant-seed", "--every", "--json", "--mu-static", "--time-limit-s"):
        assert option in out
    for name in CHECK_TASKS:
        assert name in out


@pytest.mark.parametrize("argv, message", [
    (["--course", "moon"], "invalid choice: 'moon'"),
    (["--plant-seed", "-1"], "expected a whole number >= 0"),
    (["--every", "0"], "expected a whole number >= 1"),
])
def test_argument_errors_exit_2(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_command_writes_json(tmp_path, capsys):
    out = tmp_path / "check.json"
    assert main(["--course", "flat", "--time-limit-s", "1", "--plant-seed", "3", "--mu-static", "0.5",
                 "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert text.startswith("flat: pose from odometry, plant seed 3, mu_s 0.5")
    doc = json.loads(out.read_text())
    (check,) = doc["checks"]
    assert check["task"] == "flat" and check["plant_seed"] == 3 and check["mu_static_nominal"] == 0.5
    assert [e["quantity"] for e in check["errors"]] == [q for q, _, _ in QUANTITIES]
    assert check["samples"] == len(range(0, 100, 5))
