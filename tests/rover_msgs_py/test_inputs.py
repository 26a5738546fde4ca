"""rover_msgs_py.inputs on a real rclpy node: the limits of the topic table, stamps, frames, counts, the /clock guard;
then property-based fuzzing (hypothesis) of every input type: whatever a message holds, the gate either refuses it
(counted once, with one of the reasons) or returns values that are finite and within the table's ranges."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytestmark = pytest.mark.ros

FUZZ = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def ros():
    import os

    import rclpy
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from rover_msgs_py import conversions, inputs, interface

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=101)
    yield type("Ros", (), dict(rclpy=rclpy, Node=Node, Parameter=Parameter, context=context, conv=conversions,
                                inputs=inputs, iface=interface))
    rclpy.try_shutdown(context=context)


@pytest.fixture(scope="module")
def wall_node(ros):
    n = ros.Node("inputs_probe", context=ros.context)
    yield n
    n.destroy_node()


@pytest.fixture
def node(ros, wall_node):
    """``make(sim_time=False) -> (node, a new InputGate of it)``; a node of its own on sim time."""
    nodes = []

    def make(sim_time=False):
        if not sim_time:
            return wall_node, ros.inputs.InputGate(wall_node)
        n = ros.Node("inputs_probe_sim", context=ros.context,
                     parameter_overrides=[ros.Parameter("use_sim_time", value=True)])
        nodes.append(n)
        return n, ros.inputs.InputGate(n)

    yield make
    for n in nodes:
        n.destroy_node()


def _joints(ros, stamp_s=1.0, velocity=0.5, effort=0.2):
    msg = ros.conv.rover_joint_state(np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(4), stamp_s)
    msg.velocity = [float(velocity)] * 6 + [math.nan] * 4
    msg.effort = [float(effort)] * 6 + [math.nan] * 4
    return msg


# ------------------------------------------------------------------------------------------------ limits, table
def test_every_subscribed_topic_states_its_ranges_with_units(ros):
    t = ros.iface
    for topic in (t.TERRAIN_TOPIC, t.JOINT_STATES_TOPIC, t.IMU_TOPIC, t.ODOM_TOPIC, t.CMD_VEL_TOPIC,
                  t.WHEEL_EFFORT_COMMAND_TOPIC, t.POSTURE_TOPIC, *t.WHEEL_CONTACT_TOPICS):
        spec = t.topic_spec(topic)
        assert spec.limits, topic
        assert all(lim.unit and lim.low < lim.high for lim in spec.limits)
    assert t.topic_spec(t.WHEEL_CONTACT_TOPICS[2]).frame == "wheel_front_right_contact"
    assert t.topic_spec(t.WHEEL_EFFORT_COMMAND_TOPIC).limit("torque_nm").high == t.PLAUSIBLE_TORQUE_NM
    with pytest.raises(ros.conv.MessageError):
        t.topic_spec(t.CLOCK_TOPIC).limit("torque_nm")


def test_check_limits_refuses_absurd_finite_values(ros):
    topic = ros.iface.WHEEL_EFFORT_COMMAND_TOPIC
    ros.inputs.check_limits(topic, {"torque_nm": [0.0, 9.99, -10.0, 1, 2, 3]})
    for bad in (1e308, -10.01, math.nan):
        with pytest.raises(ros.inputs.Refusal) as info:
            ros.inputs.check_limits(topic, {"torque_nm": [0.0, bad]})
        assert info.value.reason == "implausible" and "torque_nm" in str(info.value)


# ------------------------------------------------------------------------------------------------ the gate
def test_gate_refuses_counts_and_keeps_the_last_valid_value(ros, node):
    n, gate = node()
    topic = ros.iface.JOINT_STATES_TOPIC
    good = gate.admit(topic, _joints(ros, 1.0), ros.inputs.read_wheels)
    assert good is not None and gate.last(topic).stamp_s == 1.0
    cases = {
        "implausible": _joints(ros, 2.0, effort=1e308),
        "malformed": _joints(ros, 2.0, velocity=math.nan),
        "stamp_backwards": _joints(ros, 0.5),
    }
    negative = _joints(ros, 2.0)
    negative.header.stamp.sec = -5
    cases["stamp_negative"] = negative
    future = _joints(ros, 2.0)
    future.header.stamp.sec = 2**31 - 1
    cases["stamp_future"] = future
    for reason, msg in cases.items():
        assert gate.admit(topic, msg, ros.inputs.read_wheels) is None, reason
        assert gate.counts()[(topic, reason)] == 1
    assert gate.rejected == len(cases)
    assert gate.last(topic).stamp_s == 1.0          # the last valid one stays
    assert gate.age_s(topic) >= 0.0
    values = gate.status_values()
    assert values["rejected_messages"] == 5 and values[f"rejected:{topic}:implausible"] == 1
    # A backward stamp is the controller's own business when it asks so.
    assert gate.admit(topic, _joints(ros, 0.5), ros.inputs.read_wheel_velocities, monotonic=False) is not None


def test_gate_checks_frames(ros, node):
    n, gate = node()
    msg = ros.conv.imu_message([0.0, 0.0, 9.8], 1.0, frame_id="map")
    assert gate.admit(ros.iface.IMU_TOPIC, msg, ros.inputs.read_imu) is None
    assert gate.counts() == {(ros.iface.IMU_TOPIC, "frame"): 1}
    huge = ros.conv.imu_message([0.0, 0.0, 1e308], 1.0)
    assert gate.admit(ros.iface.IMU_TOPIC, huge, ros.inputs.read_imu) is None
    assert gate.counts()[(ros.iface.IMU_TOPIC, "implausible")] == 1


def test_clock_guard_refuses_a_negative_clock_and_reports_jumps(ros, node):
    from rosgraph_msgs.msg import Clock

    n, gate = node(sim_time=True)
    deliver = n._time_source._clock_sub.callback        # what the executor calls for each /clock message
    bad = Clock()
    bad.clock.sec = -5
    deliver(bad)                                        # rclpy's own callback raises ValueError on this
    assert gate.counts() == {("/clock", "stamp_negative"): 1}
    deliver(ros.conv.clock_message(10.0))
    assert n.get_clock().now().nanoseconds == 10 * 10**9
    deliver(ros.conv.clock_message(4.0))                # back: passed on, reported
    assert gate.clock_jumps == 1 and n.get_clock().now().nanoseconds == 4 * 10**9
    assert gate.clock_fault()[0] == "ERROR" and "back" in gate.clock_fault()[1]
    deliver(ros.conv.clock_message(100.0))              # forward by more than MAX_CLOCK_STEP_S
    assert gate.clock_jumps == 2 and "forward" in gate.clock_fault()[1]
    far = Clock()
    far.clock.sec = 2**31 - 1                           # beyond the wall clock: refused
    deliver(far)
    assert gate.counts()[("/clock", "stamp_future")] == 1
    level, message, values = gate.annotate(b"\x00", "fine", {"a": 1})
    assert level == b"\x02" and message.endswith("fine") and values["a"] == 1 and values["clock_jumps"] == 2


def test_latched_terrain_may_carry_a_wall_clock_stamp(ros, node):
    import time

    from rover_model.terrain import Terrain

    n, gate = node(sim_time=True)
    n._time_source._clock_sub.callback(ros.conv.clock_message(10.0))
    cloud = ros.conv.terrain_to_pointcloud(Terrain(np.zeros((3, 3)), 0.1, (0.0, 0.0)), time.time())
    assert gate.admit(ros.iface.TERRAIN_TOPIC, cloud, ros.inputs.read_terrain) is not None
    joints = _joints(ros, time.time())       # a sample is on the node's clock: 1.8e9 s is far ahead of 10 s
    assert gate.admit(ros.iface.JOINT_STATES_TOPIC, joints, ros.inputs.read_wheels) is None
    cloud.header.stamp.sec = 2**31 - 1
    assert gate.admit(ros.iface.TERRAIN_TOPIC, cloud, ros.inputs.read_terrain) is None
    assert gate.counts() == {(ros.iface.JOINT_STATES_TOPIC, "stamp_future"): 1,
                             (ros.iface.TERRAIN_TOPIC, "stamp_future"): 1}


def test_clock_stopped_is_stale_on_the_steady_clock(ros, node, monkeypatch):
    n, gate = node(sim_time=True)
    n._time_source._clock_sub.callback(ros.conv.clock_message(1.0))
    assert gate.clock_fault() == ("", "")
    monkeypatch.setattr(ros.inputs, "CLOCK_TIMEOUT_S", 0.0)
    import time
    time.sleep(0.01)
    level, text = gate.clock_fault()
    assert level == "STALE" and "stopped" in text


# ------------------------------------------------------------------------------------------------ fuzzing
HOSTILE = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e308, -1e308, 1e6, -0.0]))
SEC = st.one_of(st.integers(-2**31, 2**31 - 1), st.just(1))
NANOSEC = st.one_of(st.integers(0, 2**32 - 1), st.just(0))


def _stamp(msg, sec, nanosec):
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    return msg


def _fuzz_one(ros, gate, topic, msg, reader):
    """Admit ``msg``: refused and counted once, or accepted with finite, in-range values and a sound stamp."""
    before = gate.rejected
    value = gate.admit(topic, msg, reader)
    if value is None:
        assert gate.rejected == before + 1
        assert gate.last_refusal.split(": ")[1] in ros.inputs.REASONS
        return False
    assert gate.rejected == before
    _, quantities = reader(msg)
    for name, values in quantities.items():
        arr = np.atleast_1d(np.asarray(values, dtype=float))
        limit = ros.iface.topic_spec(topic).limit(name)
        assert np.all(np.isfinite(arr)) and np.all((arr >= limit.low) & (arr <= limit.high))
    stamp_s = gate.last(topic).stamp_s
    assert stamp_s is None or 0.0 <= stamp_s <= 2**31 - 1
    return True


@FUZZ
@given(positions=st.lists(HOSTILE, max_size=12), velocities=st.lists(HOSTILE, max_size=12),
       efforts=st.lists(HOSTILE, max_size=12), drop=st.integers(0, 10), sec=SEC, nanosec=NANOSEC)
def test_fuzz_joint_states(ros, node, positions, velocities, efforts, drop, sec, nanosec):
    from sensor_msgs.msg import JointState

    n, gate = node()
    names = list(ros.iface.WHEEL_JOINTS + ros.iface.SUSPENSION_JOINTS)
    del names[drop:drop + 1]
    msg = _stamp(JointState(name=names, position=positions, velocity=velocities, effort=efforts), sec, nanosec)
    for reader in (ros.inputs.read_wheels, ros.inputs.read_wheel_velocities, ros.inputs.read_suspension):
        gate.forget(ros.iface.JOINT_STATES_TOPIC)
        _fuzz_one(ros, gate, ros.iface.JOINT_STATES_TOPIC, msg, reader)


@FUZZ
@given(values=st.lists(HOSTILE, min_size=3, max_size=16), sec=SEC, nanosec=NANOSEC,
       frame=st.sampled_from(["base_link", "odom", "map", ""]))
def test_fuzz_stamped_vectors(ros, node, values, sec, nanosec, frame):
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu

    n, gate = node()
    v = (values * 6)[:16]
    imu = Imu()
    imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = v[:3]
    imu.header.frame_id = frame
    odom = Odometry()
    odom.header.frame_id, odom.child_frame_id = frame, "base_link"
    p, o = odom.pose.pose.position, odom.pose.pose.orientation
    p.x, p.y, p.z, o.x, o.y, o.z, o.w = v[:7]
    odom.twist.twist.linear.x, odom.twist.twist.angular.z = v[7], v[8]
    pose = PoseStamped()
    pose.header.frame_id = "map" if frame == "odom" else frame
    pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = v[:3]
    pose.pose.orientation.w = v[3]
    wrench = WrenchStamped()
    wrench.header.frame_id = "wheel_rear_right_contact" if frame == "map" else frame
    w = wrench.wrench
    w.force.x, w.force.y, w.force.z, w.torque.y = v[:4]
    t, r = ros.iface, ros.inputs
    for topic, msg, reader in ((t.IMU_TOPIC, imu, r.read_imu), (t.ODOM_TOPIC, odom, r.read_odometry),
                               (t.POSTURE_TOPIC, pose, r.read_pose),
                               (t.WHEEL_CONTACT_TOPICS[0], wrench, r.read_contact)):
        _fuzz_one(ros, gate, topic, _stamp(msg, sec, nanosec), reader)


@FUZZ
@given(values=st.lists(HOSTILE, max_size=8), offset=st.integers(0, 3), x=HOSTILE, z=HOSTILE)
def test_fuzz_commands_and_twists(ros, node, values, offset, x, z):
    from geometry_msgs.msg import Twist
    from std_msgs.msg import Float64MultiArray

    n, gate = node()
    command = Float64MultiArray(data=values)
    command.layout.data_offset = offset
    _fuzz_one(ros, gate, ros.iface.WHEEL_EFFORT_COMMAND_TOPIC, command, ros.inputs.read_torques)
    twist = Twist()
    twist.linear.x, twist.angular.z = x, z
    _fuzz_one(ros, gate, ros.iface.CMD_VEL_TOPIC, twist, ros.inputs.read_twist)


@FUZZ
@given(heights=st.lists(HOSTILE, min_size=4, max_size=12), spacing=HOSTILE, rows=st.integers(0, 4),
       frame=st.sampled_from(["map", "odom"]), sec=SEC)
def test_fuzz_terrain_clouds(ros, node, heights, spacing, rows, frame, sec):
    from rover_model.terrain import Terrain

    n, gate = node()
    msg = ros.conv.terrain_to_pointcloud(Terrain(np.zeros((2, 3)), 0.1, (0.0, 0.0)), 1.0)
    msg.header.frame_id = frame
    msg.header.stamp.sec = sec
    data = np.frombuffer(bytes(msg.data), dtype="<f4").copy()
    with np.errstate(over="ignore", invalid="ignore"):
        data[2::3] = np.asarray(np.resize(heights, data[2::3].size), dtype=np.float64).astype(np.float32)
    if math.isfinite(spacing):
        data[0::3] *= np.float32(np.clip(spacing, -1e30, 1e30))
    msg.data = data.tobytes()
    if rows:
        msg.height = rows
    _fuzz_one(ros, gate, ros.iface.TERRAIN_TOPIC, msg, ros.inputs.read_terrain)


@FUZZ
@given(velocity=st.floats(-50, 50), effort=st.floats(-5, 5), stamp_s=st.floats(0, 1e6))
def test_valid_messages_are_accepted(ros, node, velocity, effort, stamp_s):
    n, gate = node()
    assert _fuzz_one(ros, gate, ros.iface.JOINT_STATES_TOPIC, _joints(ros, stamp_s, velocity, effort),
                     ros.inputs.read_wheels)
