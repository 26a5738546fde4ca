"""Odometry and IMU conversions: round trips, the sensor_msgs "not provided" convention, validation errors."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

pytestmark = pytest.mark.ros


@pytest.fixture
def conv():
    from rover_msgs_py import conversions
    return conversions


@pytest.fixture
def MessageError():
    from rover_msgs_py.errors import MessageError
    return MessageError


def _unit(q):
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q)


# ---------------------------------------------------------------------------------------------------- odometry
def test_odometry_round_trip_and_layout(conv):
    position = [1.25, -0.5, 0.19]
    q = _unit([0.01, -0.02, 0.3, 0.95])
    linear, angular = [0.05, 0.001, -0.002], [0.0, 0.01, 0.2]
    pose_cov = np.diag([1e-4, 1e-4, 1e-6, 1e-5, 1e-5, 1e-3])
    msg = conv.odometry_message(position, q, linear, angular, 12.5, pose_covariance=pose_cov,
                                twist_covariance=np.arange(36.0))
    assert msg.header.frame_id == "odom" and msg.child_frame_id == "base_link"
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 500_000_000)
    assert (msg.pose.pose.position.x, msg.pose.pose.orientation.w) == (1.25, q[3])
    assert msg.twist.twist.linear.x == 0.05 and msg.twist.twist.angular.z == 0.2
    assert_array_equal(np.asarray(msg.pose.covariance).reshape(6, 6), pose_cov)   # row-major
    assert_array_equal(msg.twist.covariance, np.arange(36.0))
    p, o, v, w = conv.odometry_to_arrays(msg)
    assert_array_equal(p, position)
    assert_allclose(o, q, atol=1e-15)
    assert_array_equal(v, linear)
    assert_array_equal(w, angular)
    for arr in (p, o, v, w):
        assert arr.dtype == np.float64


def test_odometry_defaults_and_renormalisation(conv):
    msg = conv.odometry_message([0, 0, 0], [0, 0, 0, 1.0005], [0, 0, 0], [0, 0, 0], 0.0, frame_id="map",
                                child_frame_id="rover")
    assert msg.header.frame_id == "map" and msg.child_frame_id == "rover"
    assert list(msg.pose.covariance) == [0.0] * 36 and list(msg.twist.covariance) == [0.0] * 36
    assert msg.pose.pose.orientation.w == 1.0   # renormalised
    _, o, _, _ = conv.odometry_to_arrays(msg, frame_id="map", child_frame_id="rover")
    assert_array_equal(o, [0, 0, 0, 1])
    assert conv.odometry_to_arrays(msg, frame_id=None)[0].shape == (3,)


@pytest.mark.parametrize("kwargs, words", [
    (dict(position_m=[0, 0]), ["position", "3 values"]),
    (dict(position_m=[0, math.nan, 0]), ["position", "finite"]),
    (dict(orientation_xyzw=[0, 0, 0, 0.9]), ["norm 0.9", "unit quaternion"]),
    (dict(orientation_xyzw=[0, 0, 1]), ["orientation", "4 values"]),
    (dict(linear_velocity_m_s=[math.inf, 0, 0]), ["linear velocity", "finite"]),
    (dict(angular_velocity_rad_s="fast"), ["angular velocity"]),
    (dict(pose_covariance=np.eye(3)), ["pose covariance", "(6, 6) or (36,)"]),
    (dict(twist_covariance=np.full(36, math.nan)), ["twist covariance", "finite"]),
    (dict(stamp=-1.0), ["stamp"]),
])
def test_odometry_message_refuses(conv, MessageError, kwargs, words):
    args = dict(position_m=[0, 0, 0], orientation_xyzw=[0, 0, 0, 1], linear_velocity_m_s=[0, 0, 0],
                angular_velocity_rad_s=[0, 0, 0], stamp=1.0)
    args.update(kwargs)
    with pytest.raises(MessageError) as info:
        conv.odometry_message(**args)
    assert all(w in str(info.value) for w in words), str(info.value)


def test_odometry_to_arrays_refuses(conv, MessageError):
    good = conv.odometry_message([1, 2, 0], [0, 0, 0, 1], [0, 0, 0], [0, 0, 0], 1.0)
    for change, words in [(lambda m: setattr(m.header, "frame_id", "map"), ["frame 'map'", "'odom'"]),
                          (lambda m: setattr(m.pose.pose.position, "y", math.nan), ["position", "finite"]),
                          (lambda m: setattr(m.pose.pose.orientation, "w", 0.5), ["norm 0.5"]),
                          (lambda m: setattr(m.twist.twist.angular, "z", -math.inf), ["angular", "finite"])]:
        msg = conv.odometry_message([1, 2, 0], [0, 0, 0, 1], [0, 0, 0], [0, 0, 0], 1.0)
        change(msg)
        with pytest.raises(MessageError) as info:
            conv.odometry_to_arrays(msg)
        assert all(w in str(info.value) for w in words), str(info.value)
    with pytest.raises(MessageError, match="child frame 'base_link'; child frame 'rover' is expected"):
        conv.odometry_to_arrays(good, child_frame_id="rover")


# --------------------------------------------------------------------------------------------------------- IMU
def test_imu_acceleration_only_marks_the_rest_unknown(conv):
    msg = conv.imu_message([0.1, -0.2, 9.8], 3.25)
    assert msg.header.frame_id == "base_link"
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (3, 250_000_000)
    # sensor_msgs/Imu: covariance[0] = -1 says the quantity is not provided.
    assert list(msg.orientation_covariance) == [-1.0] + [0.0] * 8
    assert list(msg.angular_velocity_covariance) == [-1.0] + [0.0] * 8
    assert list(msg.linear_acceleration_covariance) == [0.0] * 9
    assert (msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w) == (0, 0, 0, 1)
    acceleration = conv.imu_to_acceleration(msg)
    assert_array_equal(acceleration, [0.1, -0.2, 9.8])
    assert acceleration.dtype == np.float64


def test_imu_full_message(conv):
    q = _unit([0.1, 0.0, 0.0, 1.0])
    msg = conv.imu_message([0, 0, 9.81], 1.0, angular_velocity_rad_s=[0.01, 0.02, 0.03], orientation_xyzw=q,
                           frame_id="imu_link", linear_acceleration_covariance=np.eye(3) * 0.01,
                           angular_velocity_covariance=np.eye(3).ravel() * 1e-4, orientation_covariance=np.eye(3))
    assert msg.header.frame_id == "imu_link"
    assert_allclose([msg.orientation.x, msg.orientation.w], [q[0], q[3]], atol=1e-15)
    assert (msg.angular_velocity.x, msg.angular_velocity.z) == (0.01, 0.03)
    assert_array_equal(msg.linear_acceleration_covariance, (np.eye(3) * 0.01).ravel())
    assert_array_equal(msg.angular_velocity_covariance, np.eye(3).ravel() * 1e-4)
    assert_array_equal(msg.orientation_covariance, np.eye(3).ravel())
    assert_array_equal(conv.imu_to_acceleration(msg, frame_id="imu_link"), [0, 0, 9.81])
    assert_array_equal(conv.imu_to_acceleration(msg, frame_id=None), [0, 0, 9.81])


@pytest.mark.parametrize("kwargs, words", [
    (dict(linear_acceleration_m_s2=[0, 0]), ["linear acceleration", "3 values"]),
    (dict(linear_acceleration_m_s2=[0, 0, math.nan]), ["linear acceleration", "finite"]),
    (dict(angular_velocity_rad_s=[0, math.inf, 0]), ["angular velocity", "finite"]),
    (dict(orientation_xyzw=[0, 0, 0, 2]), ["norm 2", "unit quaternion"]),
    (dict(orientation_covariance=np.eye(3)), ["orientation covariance is given but the orientation is not"]),
    (dict(linear_acceleration_covariance=np.eye(2)), ["(3, 3) or (9,)"]),
])
def test_imu_message_refuses(conv, MessageError, kwargs, words):
    args = dict(linear_acceleration_m_s2=[0, 0, 9.81], stamp=0.0)
    args.update(kwargs)
    with pytest.raises(MessageError) as info:
        conv.imu_message(**args)
    assert all(w in str(info.value) for w in words), str(info.value)


def test_imu_to_acceleration_refuses(conv, MessageError):
    msg = conv.imu_message([0, 0, 9.81], 0.0)
    msg.linear_acceleration.y = math.nan
    with pytest.raises(MessageError, match="linear acceleration must be finite"):
        conv.imu_to_acceleration(msg)
    msg = conv.imu_message([0, 0, 9.81], 0.0, frame_id="imu_link")
    with pytest.raises(MessageError, match="frame 'imu_link'; frame 'base_link' is expected"):
        conv.imu_to_acceleration(msg)
    msg = conv.imu_message([0, 0, 9.81], 0.0)
    msg.linear_acceleration_covariance[0] = -1.0
    with pytest.raises(MessageError, match="does not provide a linear acceleration"):
        conv.imu_to_acceleration(msg)


def test_names_are_exported(conv):
    for name in ("odometry_message", "odometry_to_arrays", "imu_message", "imu_to_acceleration"):
        assert name in conv.__all__ and callable(getattr(conv, name))
