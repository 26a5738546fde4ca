"""Closed-loop quasi-static simulator: steady rolling, friction limits, energy bookkeeping, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model.errors import RoverModelError
from rover_traction.registry import make_controller
from rover_traction.simulation import (Outcome, Randomisation, SensorParams, Task, make_task, simulate,
                                       wheel_inertia_kgm2)

QUIET = Randomisation(mu_rel_sd=0.0, start_sd_m=0.0, motor_rel_sd=0.0, sensor_noise=False)
EXACT_SENSORS = SensorParams(tach_noise_sd_rad_s=0.0, tach_resolution_rad_s=0.0)


def test_flat_ground_pi_rolls_at_the_desired_speed_without_slip():
    task = make_task("flat", goal_distance_m=0.2, time_limit_s=20.0)
    res = simulate(task, make_controller("pi"), n_trials=2, seed=3, randomisation=QUIET, sensors=EXACT_SENSORS,
                   trace=True)
    assert np.all(res.trials.outcome == Outcome.REACHED)
    tr = res.trace
    late = tr.time_s > 3.0
    r = task.geometry.wheel_radius_m
    # Steady state: every wheel at the asked speed, the rover at w r, no wheel slipping, none lifted.
    assert_allclose(tr.wheel_speeds_rad_s[late], task.desired_wheel_speed_rad_s, atol=0.02)
    assert_allclose(tr.speed_m_s[late], task.desired_wheel_speed_rad_s * r, rtol=0.04)
    assert np.all(tr.wheel_states[late] == 0)
    assert res.trials.mean_slip.max() < 0.02
    # Time to goal: distance over the steady speed, plus the short start-up.
    expected = 0.2 / (task.desired_wheel_speed_rad_s * r)
    assert expected < res.trials.time_s[0] < expected + 2.0


@pytest.mark.parametrize("controller", ["pi", "fuzzy"])
def test_slope_steeper_than_the_friction_angle_is_never_climbed(controller):
    mu = 0.3
    slope = math.degrees(math.atan(mu)) + 4.0
    task = make_task("custom", slope_deg=slope, step_height_m=0.0, mu_static=mu, mu_dynamic=0.25,
                     time_limit_s=20.0)
    # Start on the slope itself.
    task = Task(**{**task.__dict__, "start_x_m": 0.6 + 0.15 + 0.1, "goal_distance_m": 0.15})
    res = simulate(task, make_controller(controller), n_trials=8, seed=4)
    assert np.all(res.trials.outcome != Outcome.REACHED)
    assert np.all(res.trials.distance_m < 0.15)


def test_energy_is_the_winding_power_of_the_currents():
    """Energy = sum over steps of R i^2 dt, recomputed from the trace's commanded torques."""
    task = make_task("flat", goal_distance_m=0.05, time_limit_s=10.0)
    res = simulate(task, make_controller("pi"), n_trials=1, seed=0, randomisation=QUIET, sensors=EXACT_SENSORS,
                   trace=True)
    k_out = np.array([m.output_torque_constant_nm_per_a for m in task.motors])
    i_max = np.array([m.max_current_a for m in task.motors])
    resistance = np.array([m.resistance_ohm for m in task.motors])
    current = np.clip(res.trace.commanded_torques_nm / k_out, -i_max, i_max)
    energy = np.sum(resistance * current ** 2) / res.control_rate_hz
    assert_allclose(res.trials.energy_j[0], energy, rtol=1e-9)
    # The distance travelled is the integral of the speed.
    assert_allclose(res.trials.distance_m[0], np.sum(res.trace.speed_m_s) / res.control_rate_hz, rtol=1e-9,
                    atol=1e-9)


def test_runs_are_deterministic_for_a_seed():
    task = make_task("flat", goal_distance_m=0.03, time_limit_s=5.0)
    a = simulate(task, make_controller("fuzzy"), n_trials=3, seed=9)
    b = simulate(task, make_controller("fuzzy"), n_trials=3, seed=9)
    c = simulate(task, make_controller("fuzzy"), n_trials=3, seed=10)
    for field in ("outcome", "time_s", "distance_m", "energy_j", "mu_static"):
        assert np.array_equal(getattr(a.trials, field), getattr(b.trials, field))
    assert not np.array_equal(a.trials.mu_static, c.trials.mu_static)


def test_controller_off_stays_parked_on_flat_ground_and_stalls():
    task = make_task("flat", time_limit_s=10.0, stall_time_s=3.0)
    res = simulate(task, make_controller("off"), n_trials=2, seed=1)
    assert np.all(res.trials.outcome == Outcome.STALLED)
    assert_allclose(res.trials.distance_m, 0.0, atol=1e-12)


def test_bad_inputs():
    with pytest.raises(RoverModelError, match="unknown task"):
        make_task("moon")
    with pytest.raises(RoverModelError, match="mu_dynamic"):
        make_task("flat", mu_static=0.3, mu_dynamic=0.5)
    with pytest.raises(RoverModelError, match="n_trials"):
        simulate(make_task("flat"), make_controller("pi"), n_trials=0)
    with pytest.raises(RoverModelError, match="control_rate_hz"):
        simulate(make_task("flat"), make_controller("pi"), control_rate_hz=0.0)


def test_wheel_inertia_includes_the_rotor_through_the_gear_head():
    task = make_task("flat")
    inertia = wheel_inertia_kgm2(task.geometry, task.motors)
    g = task.geometry
    assert np.all(inertia > 0.5 * g.mass.wheel_mass_kg * g.wheel_radius_m ** 2 * 100)


# ---------------------------------------------------------------------------------------------------- compiled step
from rover_traction import simulation as simulation_module  # noqa: E402

TRIAL_FIELDS = ("outcome", "time_s", "distance_m", "mean_slip", "max_slip", "max_traction_ratio", "energy_j")
STATE_FIELDS = ("s", "v", "acc", "omega", "wheel_angle", "tau_out", "command", "normal", "traction", "states",
                "kinematic_slip", "stability_margin", "slipping", "done", "outcome", "t_end", "energy_j", "ok",
                "odometry_distance_m")


def _run(monkeypatch, compiled: bool, task, controller: str, n: int, seed: int, trace: bool = False):
    monkeypatch.setattr(simulation_module, "_COMPILED_STEP", compiled)
    return simulate(task, make_controller(controller), n_trials=n, seed=seed, trace=trace)


def test_numba_compiles_the_step():
    assert simulation_module._compiled_advance() is not None


@pytest.mark.parametrize("controller", ["fuzzy", "pi"])
@pytest.mark.parametrize("name, seed, time_limit_s", [("flat", 3, 4.0), ("slope18", 4, 4.0),
                                                      ("step_then_slope", 5, 8.0), ("mars", 6, 3.0)])
def test_compiled_step_gives_the_numpy_batch_results(monkeypatch, name, seed, time_limit_s, controller):
    """The compiled per-trial step and the numpy batch step do the same arithmetic: the same results."""
    task = make_task(name, time_limit_s=time_limit_s)
    n = 1 if name == "step_then_slope" else 2
    ref = _run(monkeypatch, False, task, controller, n, seed, trace=True)
    out = _run(monkeypatch, True, task, controller, n, seed, trace=True)
    assert out.steps == ref.steps
    for f in TRIAL_FIELDS:
        expected, got = getattr(ref.trials, f), getattr(out.trials, f)
        if f in ("outcome", "time_s"):
            np.testing.assert_array_equal(got, expected, err_msg=f)
        else:
            assert_allclose(got, expected, rtol=1e-9, atol=0.0, err_msg=f)
    for f in ("position_m", "wheel_speeds_rad_s", "normal_forces_n", "wheel_states", "acceleration_m_s2"):
        assert_allclose(getattr(out.trace, f), getattr(ref.trace, f), rtol=1e-9, atol=1e-12, err_msg=f)
    if name == "step_then_slope":
        # The step is climbed or stalled at depending on the last bit: this case only agrees when the two paths
        # agree exactly (a relative change of 4e-16 in the friction moves the end by seconds).
        assert ref.steps > 400


def test_compiled_and_numpy_simulators_agree_attribute_by_attribute(monkeypatch):
    task = make_task("slope18", time_limit_s=2.0)
    sims = []
    for compiled in (False, True):
        monkeypatch.setattr(simulation_module, "_COMPILED_STEP", compiled)
        sims.append(simulation_module.RoverSimulator(task, n_trials=3, seed=8))
    assert sims[0]._kernel is None and sims[1]._kernel is not None
    rng = np.random.default_rng(0)
    for k in range(120):
        held = [sim.sample_tachometers() for sim in sims]
        np.testing.assert_array_equal(held[0], held[1])
        command = rng.uniform(-0.8, 0.8, (3, 6)) if k % 3 else rng.uniform(-0.8, 0.8, 6)
        for sim in sims:
            sim.advance(command)
        for f in STATE_FIELDS:
            a, b = getattr(sims[0], f), getattr(sims[1], f)
            assert a.dtype == b.dtype and a.shape == b.shape, f
            np.testing.assert_array_equal(a, b, err_msg=f"{f} at step {k}")
    ra, rb = sims[0].readings(), sims[1].readings()
    for f in ("wheel_speeds_rad_s", "body_position_m", "suspension_angles_rad", "acceleration_m_s2", "distance_m"):
        np.testing.assert_array_equal(getattr(ra, f), getattr(rb, f), err_msg=f)


def test_simulator_state_reads_as_copies_and_assigns_in_place():
    sim = simulation_module.RoverSimulator(make_task("flat", time_limit_s=2.0), n_trials=2, seed=1)
    assert sim.omega.shape == (2, 6) and sim.states.dtype == np.int8 and sim.done.dtype == bool
    before = sim.s
    sim.sample_tachometers()
    sim.advance(np.full(6, 0.3))
    kept = sim.omega
    sim.sample_tachometers()
    sim.advance(np.full(6, 0.3))
    assert np.array_equal(before, sim.start_offset_m)                 # a copy kept from before is unchanged
    assert not np.array_equal(kept, sim.omega)
    moved = sim.s + 0.01
    sim.s = moved
    np.testing.assert_array_equal(sim.s, moved)
    sim.reset()
    assert np.array_equal(sim.s, sim.start_offset_m) and sim.step_count == 0 and not sim.done.any()
    with pytest.raises(RoverModelError, match="finite"):
        sim.advance([0.0, np.nan, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(RoverModelError, match="shape"):
        sim.advance(np.zeros((3, 6)))


def test_path_tables_are_reused_for_the_same_task_and_range():
    task = make_task("flat", time_limit_s=2.0)
    a = simulation_module.RoverSimulator(task, n_trials=1, seed=3)
    b = simulation_module.RoverSimulator(task, n_trials=1, seed=3)
    c = simulation_module.RoverSimulator(task, n_trials=1, seed=4)                  # another start offset
    other = simulation_module.RoverSimulator(make_task("flat", time_limit_s=2.0), n_trials=1, seed=3)
    assert a._table is b._table
    assert c._table is not a._table and other._table is not a._table
    assert not a._table.rows.flags.writeable
    np.testing.assert_array_equal(other._table.rows, a._table.rows)
    key = id(task)
    del a, b, c, task
    import gc
    gc.collect()
    assert key not in simulation_module._TABLE_CACHE


@pytest.mark.parametrize("rate_hz", [50.0, 100.0, 200.0])
@pytest.mark.parametrize("compiled", ["1", "0"])
def test_zero_torque_after_driving_brings_the_rover_to_rest(rate_hz, compiled, monkeypatch):
    """The drive train's Coulomb friction stops a coasting rover on flat ground, and it then stays at rest (no
    creeping either way from an explicit step overshooting zero speed)."""
    import rover_traction.simulation as simulation

    monkeypatch.setattr(simulation, "_COMPILED_STEP", simulation._COMPILED_STEP and compiled == "1")
    sim = simulation.RoverSimulator(make_task("flat"), control_rate_hz=rate_hz, randomisation=QUIET,
                                    sensors=EXACT_SENSORS, hold_start=False)
    n = int(rate_hz)
    for _ in range(n):
        sim.sample_tachometers()
        sim.advance(np.full(6, 0.12))
    assert sim.v[0] > 0.005
    for _ in range(n):
        sim.sample_tachometers()
        sim.advance(np.zeros(6))
    s_rest = sim.s.copy()
    for _ in range(n):
        sim.sample_tachometers()
        sim.advance(np.zeros(6))
    assert sim.v[0] == 0.0
    assert_allclose(sim.omega, 0.0, atol=0.0)
    assert_allclose(sim.s, s_rest, atol=0.0)


@pytest.mark.parametrize("compiled", ["1", "0"])
def test_a_rover_driven_at_the_speed_limit_settles(compiled, monkeypatch):
    """Large constant torques drive the wheels into the supply-voltage envelope (8 rpm); the motors' torque falls
    with speed there as steeply as a viscous friction, and the rover must settle at one speed below the limit, not
    jump between two speeds every period."""
    import rover_traction.simulation as simulation

    monkeypatch.setattr(simulation, "_COMPILED_STEP", simulation._COMPILED_STEP and compiled == "1")
    task = make_task("flat")
    sim = simulation.RoverSimulator(task, control_rate_hz=100.0, randomisation=QUIET, sensors=EXACT_SENSORS,
                                    hold_start=False)
    torques = np.array([0.30, 0.32, 0.28, 0.31, 0.29, 0.33])
    speeds, outputs = [], []
    for _ in range(300):
        sim.sample_tachometers()
        sim.advance(torques)
        speeds.append(sim.omega[0].copy())
        outputs.append(sim.tau_out[0].copy())
    speeds, outputs = np.array(speeds[-50:]), np.array(outputs[-50:])
    assert_allclose(speeds, np.broadcast_to(speeds[-1], speeds.shape), atol=1e-9)
    assert_allclose(outputs, np.broadcast_to(outputs[-1], outputs.shape), atol=1e-9)
    omega_max = min(m.max_output_speed_rad_s for m in task.motors)
    assert 0.5 * omega_max < speeds[-1].min() and speeds[-1].max() < omega_max


@pytest.mark.parametrize("name", ["flat", "slope18", "step_then_slope"])
def test_interpolating_one_trial_equals_the_batch_interpolation(name):
    """One trial's path-table lookup runs with Python floats; it gives the batch lookup's values bit for bit,
    also off the table's ends."""
    task = make_task(name)
    table = simulation_module._path_table(task, -0.05, task.goal_distance_m + 0.05, 0.002)
    abscissae = np.concatenate([np.linspace(table.s[0] - 0.03, table.s[-1] + 0.03, 701), table.s[::7]])
    for s in abscissae:
        ok_batch, lerp_batch = simulation_module._interp(table, np.array([s, s]))
        ok_one, lerp_one = simulation_module._interp(table, np.array([s]))
        assert ok_one.dtype == bool and ok_one.shape == (1,) and ok_one[0] == ok_batch[0]
        for column in (table.sensors, table.points, table.rows, table.suspension):
            assert np.array_equal(lerp_one(column), lerp_batch(column)[:1])
