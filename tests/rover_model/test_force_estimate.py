"""rover_model.force_estimate: the planar response for measured torques, with the thesis's ratios and power."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rover_model import terrain as terrain_mod
from rover_model.errors import StaticsError
from rover_model.force_estimate import SLIP_RATIO_CAP, capped_slip_ratios, estimate_forces, motor_power_w
from rover_model.geometry import preset
from rover_model.kinematics import solve_posture
from rover_model.motor import FSRL_MOTORS, power_for_output_torques_w
from rover_model.planar import WheelState
from rover_model.stability import stability_margin
from rover_model.statics import planar_response

MU_STATIC, MU_DYNAMIC = 0.6, 0.5


@pytest.fixture(scope="module")
def flat_case():
    """The lab rover on flat ground and its posture."""
    g = preset("fsrl")
    t = terrain_mod.flat(1.5, 1.2, spacing_m=0.05)
    return g, solve_posture(t, g, 0.5, 0.4, 0.2)


def test_estimate_forces_is_the_planar_response_with_thesis_ratios(flat_case):
    g, p = flat_case
    tau = np.array([0.0, 0.0, 0.65, 0.4, 0.0, 0.0])
    e = estimate_forces(g, p, tau, mu_static=MU_STATIC, mu_dynamic=MU_DYNAMIC)
    r = planar_response(g, p, tau, mu_static=MU_STATIC, mu_dynamic=MU_DYNAMIC)
    assert_allclose(e.normal_forces_n, r.normal_forces_n, rtol=0, atol=0)
    assert_allclose(e.traction_forces_n, r.traction_forces_n, rtol=0, atol=0)
    assert_allclose(e.lateral_forces_n, r.loads.lateral_forces_n[0], rtol=0, atol=0)
    assert list(e.wheel_states) == list(r.wheel_states)
    # 3-48 with the static friction, 3-47 with the geometry's saturation torque.
    assert_allclose(e.slip_ratios, np.abs(r.traction_forces_n) / (MU_STATIC * r.normal_forces_n), rtol=1e-15)
    assert_allclose(e.torque_ratios, np.abs(tau) / g.max_wheel_torque_nm, rtol=1e-15)
    assert_allclose(e.power_w, np.sum(power_for_output_torques_w(FSRL_MOTORS, tau)), rtol=1e-15)
    assert_allclose(e.motor_power_w, motor_power_w(tau), rtol=0, atol=0)
    assert e.power_w > 0.0
    m = stability_margin(p, g)
    assert e.stability_margin == float(m.force_angle_margin)
    assert e.support_margin == float(m.support_margin)
    assert_allclose(e.stability_margin, 1.0, atol=1e-9)        # flat ground is the nominal case
    # The front right wheel slips (the motor near saturation), the rear left is near the limit.
    assert e.wheel_states[2] == WheelState.SLIP_FORWARD
    assert 0.8 <= e.slip_ratios[3] < 1.0 and e.torque_ratios[3] < 0.9


def test_zero_torques_on_flat_ground_carry_the_weight_without_slip(flat_case):
    g, p = flat_case
    e = estimate_forces(g, p, np.zeros(6), mu_static=MU_STATIC, mu_dynamic=MU_DYNAMIC)
    assert_allclose(e.normal_forces_n.sum(), g.total_mass_kg * 9.80665, rtol=1e-9)
    assert np.all(e.normal_forces_n > 1.0)
    assert_allclose(e.slip_ratios, 0.0, atol=1e-12)
    assert_allclose(e.torque_ratios, 0.0, atol=0)
    assert e.power_w == 0.0 and e.consistent
    assert list(e.wheel_states) == [WheelState.STICK] * 6


def test_invalid_friction_is_refused(flat_case):
    g, p = flat_case
    with pytest.raises(StaticsError):
        estimate_forces(g, p, np.zeros(6), mu_static=0.5, mu_dynamic=0.6)


def test_capped_slip_ratios_reference_values():
    traction = [3.0, -3.0, 2.0, 1e-12, 0.0, 5.0]
    normal = [10.0, 10.0, 1e-12, 0.0, 1e-12, 1e-6]
    # |T| / (0.5 N); a wheel at N <= 1e-9 is unloaded: 0 without traction (|T| <= 1e-9), the cap with it; the
    # last wheel is loaded, its ratio 1e7 capped.
    assert_allclose(capped_slip_ratios(traction, normal, 0.5, 1e-9), [0.6, 0.6, SLIP_RATIO_CAP, 0.0, 0.0,
                                                                        SLIP_RATIO_CAP], rtol=1e-15)
    assert SLIP_RATIO_CAP == 1e3
