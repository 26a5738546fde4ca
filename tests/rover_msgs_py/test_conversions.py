"""Message conversions of rover_msgs_py: round trips, reordering, rejection of malformed messages.

No ROS graph is needed: messages are built, serialised to CDR with rclpy and read back.
"""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from ros_helpers import ros_modules

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def ros():
    """The modules under test, imported only when the ``ros`` marker let the test run."""
    from rclpy.serialization import deserialize_message, serialize_message

    import rover_msgs_py

    return ros_modules(pkg=rover_msgs_py, serialize=serialize_message, deserialize=deserialize_message)


def _cdr_round_trip(ros, msg):
    """``msg`` serialised to CDR and read back; the copy must equal the original field by field.

    Not ``==`` (NaN, for unmeasured joints, is unequal to itself) and not byte equality (CDR padding bytes are
    not initialised).
    """
    copy = ros.deserialize(ros.serialize(msg), type(msg))
    _assert_same_message(copy, msg, type(msg).__name__)
    return copy


def _assert_same_message(a, b, path):
    assert type(a) is type(b), path
    if hasattr(a, "get_fields_and_field_types"):
        for field in a.get_fields_and_field_types():
            _assert_same_message(getattr(a, field), getattr(b, field), f"{path}.{field}")
    elif isinstance(a, (list, tuple)) and a and hasattr(a[0], "get_fields_and_field_types"):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same_message(x, y, f"{path}[{i}]")
    elif isinstance(a, (float, list, tuple)) or type(a).__name__ in ("array", "ndarray"):
        assert_array_equal(np.asarray(a), np.asarray(b), err_msg=path)  # NaN == NaN here
    else:
        assert a == b, path


@pytest.fixture(scope="module")
def rough():
    from rover_model.terrain import random_rough

    return random_rough(rms_height_m=0.02, seed=3, length_m=1.0, width_m=0.6, origin_m=(-3.2, 7.45))


@pytest.fixture(scope="module")
def posture():
    from rover_model.geometry import preset
    from rover_model.kinematics import solve_posture
    from rover_model.terrain import random_rough

    terrain = random_rough(rms_height_m=0.01, seed=5, length_m=1.6, width_m=1.2)
    return solve_posture(terrain, preset("fsrl"), 0.8, 0.4, 0.3)


# ------------------------------------------------------------------------------------------------------ interface
def test_joint_names_and_order(ros):
    from rover_model.kinematics import WHEEL_NAMES

    assert ros.iface.WHEEL_JOINTS == ("wheel_rear_right", "wheel_middle_right", "wheel_front_right",
                                      "wheel_rear_left", "wheel_middle_left", "wheel_front_left")
    assert ros.iface.WHEEL_JOINTS == tuple("wheel_" + n for n in WHEEL_NAMES)
    assert ros.iface.SUSPENSION_JOINTS == ("rocker_right", "bogie_right", "rocker_left", "bogie_left")
    assert (ros.iface.MAP_FRAME, ros.iface.ODOM_FRAME, ros.iface.BASE_FRAME) == ("map", "odom", "base_link")


def test_qos_profiles(ros):
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy, qos_profile_sensor_data

    i = ros.iface
    assert (i.TERRAIN_QOS.reliability, i.TERRAIN_QOS.durability, i.TERRAIN_QOS.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, 1)
    assert i.SENSOR_QOS == qos_profile_sensor_data
    assert (i.RELIABLE_QOS.reliability, i.RELIABLE_QOS.depth) == (ReliabilityPolicy.RELIABLE, 10)
    assert (i.COMMAND_QOS.reliability, i.COMMAND_QOS.depth) == (ReliabilityPolicy.RELIABLE, 1)
    assert (i.CLOCK_QOS.reliability, i.CLOCK_QOS.depth) == (ReliabilityPolicy.BEST_EFFORT, 1)


@pytest.mark.parametrize("topic, type_name, qos_name", [
    ("/terrain", "sensor_msgs/msg/PointCloud2", "TERRAIN_QOS"),
    ("/clock", "rosgraph_msgs/msg/Clock", "CLOCK_QOS"),
    ("/joint_states", "sensor_msgs/msg/JointState", "RELIABLE_QOS"),
    ("/imu", "sensor_msgs/msg/Imu", "SENSOR_QOS"),
    ("/odom", "nav_msgs/msg/Odometry", "RELIABLE_QOS"),
    ("/sim/ground_truth/pose", "geometry_msgs/msg/PoseStamped", "RELIABLE_QOS"),
    ("/cmd_vel", "geometry_msgs/msg/Twist", "COMMAND_QOS"),
    ("/wheel_effort_controller/commands", "std_msgs/msg/Float64MultiArray", "COMMAND_QOS"),
    ("/posture", "geometry_msgs/msg/PoseStamped", "RELIABLE_QOS"),
    ("/posture/joint_states", "sensor_msgs/msg/JointState", "RELIABLE_QOS"),
    ("/wheel_contacts/wheel_front_left", "geometry_msgs/msg/WrenchStamped", "RELIABLE_QOS"),
    ("/wheel_slip", "std_msgs/msg/Float64MultiArray", "RELIABLE_QOS"),
    ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "RELIABLE_QOS"),
    ("/rover/markers", "visualization_msgs/msg/MarkerArray", "RELIABLE_QOS"),
])
def test_topic_table(ros, topic, type_name, qos_name):
    spec = ros.iface.TOPICS[topic]
    assert spec.name == topic
    assert spec.type_name == type_name
    assert spec.qos is getattr(ros.iface, qos_name)


def test_topic_table_size_and_contact_topics(ros):
    assert len(ros.iface.TOPICS) == 13 + 6
    assert ros.iface.WHEEL_CONTACT_TOPICS[0] == "/wheel_contacts/wheel_rear_right"
    assert ros.iface.wheel_contact_topic("wheel_middle_left") == "/wheel_contacts/wheel_middle_left"
    assert ros.iface.contact_frame_id(2) == "wheel_front_right_contact"


@pytest.mark.parametrize("bad", [6, -1, 1.0, True, "wheel_middle", None])
def test_wheel_index_rejects(ros, bad):
    with pytest.raises(ros.pkg.MessageError):
        ros.iface.wheel_index(bad)


# ---------------------------------------------------------------------------------------------------------- stamps
@pytest.mark.parametrize("time_s, sec, nanosec", [
    (0.0, 0, 0), (12.5, 12, 500_000_000), (1.9999999999, 2, 0), (3.000000001, 3, 1),
])
def test_stamp_from_seconds(ros, time_s, sec, nanosec):
    stamp = ros.conv.stamp_from_seconds(time_s)
    assert (stamp.sec, stamp.nanosec) == (sec, nanosec)
    assert ros.conv.seconds_from_stamp(stamp) == pytest.approx(time_s, abs=1e-9)


@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf, 2.0**31, "now"])
def test_stamp_rejects(ros, bad):
    with pytest.raises(ros.pkg.MessageError):
        ros.conv.stamp_from_seconds(bad)


def test_stamp_accepts_rclpy_time_and_message(ros):
    from builtin_interfaces.msg import Time
    from rclpy.time import Time as RclpyTime

    msg = ros.conv.clock_message(RclpyTime(seconds=4, nanoseconds=7))
    assert (msg.clock.sec, msg.clock.nanosec) == (4, 7)
    stamp = Time(sec=9, nanosec=1)
    msg = ros.conv.clock_message(stamp)
    stamp.sec = 10
    assert msg.clock.sec == 9  # copied, not aliased
    _cdr_round_trip(ros, msg)


# ---------------------------------------------------------------------------------------------------------- terrain
def test_terrain_cloud_layout(ros, rough):
    msg = ros.conv.terrain_to_pointcloud(rough, 1.25)
    n_rows, n_cols = rough.shape
    assert (msg.height, msg.width) == (n_rows, n_cols)
    assert [(f.name, f.offset, f.datatype, f.count) for f in msg.fields] == [
        ("x", 0, 7, 1), ("y", 4, 7, 1), ("z", 8, 7, 1)]
    assert (msg.point_step, msg.row_step, msg.is_bigendian, msg.is_dense) == (12, 12 * n_cols, False, True)
    assert msg.header.frame_id == "map"
    assert ros.conv.seconds_from_stamp(msg.header.stamp) == 1.25
    pts = np.frombuffer(bytes(msg.data), dtype="<f4").reshape(n_rows, n_cols, 3)
    # Row 0 is the lowest y; x grows along a row.
    assert_allclose(pts[0, 0], [-3.2, 7.45, rough.heights_m[0, 0]], atol=1e-6)
    assert_allclose(pts[1, 0, 1] - pts[0, 0, 1], rough.spacing_m, atol=1e-6)
    assert_allclose(pts[0, 1, 0] - pts[0, 0, 0], rough.spacing_m, atol=1e-6)
    assert_allclose(pts[-1, -1, :2], [rough.x_max_m, rough.y_max_m], atol=1e-6)


def test_terrain_round_trip_within_float32(ros, rough):
    msg = _cdr_round_trip(ros, ros.conv.terrain_to_pointcloud(rough, 0.0))
    back = ros.conv.pointcloud_to_terrain(msg, name="back")
    assert back.shape == rough.shape
    assert back.name == "back"
    # float32 keeps 2**-24 of a value: heights ~0.05 m -> < 3e-9 m; coordinates ~8 m -> < 5e-7 m.
    assert_allclose(back.heights_m, rough.heights_m, rtol=0, atol=6e-8 * np.abs(rough.heights_m).max())
    assert_allclose(back.origin_m, rough.origin_m, rtol=0, atol=5e-7)
    assert_allclose(back.spacing_m, rough.spacing_m, rtol=0, atol=1e-8)
    # The surface answers the same heights.
    x = np.linspace(rough.x_min_m + 0.01, rough.x_max_m - 0.01, 50)
    y = np.linspace(rough.y_min_m + 0.01, rough.y_max_m - 0.01, 50)
    assert_allclose(back.height(x, y), rough.height(x, y), atol=1e-6)


def _float64_cloud(ros, x, y, z, extra_field=True, big_endian=False):
    """A cloud with float64 x y z, optionally an extra leading field and padding, in either byte order."""
    from sensor_msgs.msg import PointCloud2, PointField

    n_rows, n_cols = z.shape
    order = ">" if big_endian else "<"
    names = (["intensity"] if extra_field else []) + ["x", "y", "z"]
    formats = ([order + "f4"] if extra_field else []) + [order + "f8"] * 3
    offsets = ([0] if extra_field else []) + ([8, 16, 24] if extra_field else [0, 8, 16])
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets,
                      "itemsize": 36 if extra_field else 24})
    pts = np.zeros((n_rows, n_cols), dtype=dtype)
    pts["x"], pts["y"], pts["z"] = x, y, z
    msg = PointCloud2(height=n_rows, width=n_cols, is_bigendian=big_endian, point_step=dtype.itemsize,
                      row_step=dtype.itemsize * n_cols, is_dense=True)
    msg.header.frame_id = "map"
    types = {"f4": PointField.FLOAT32, "f8": PointField.FLOAT64}
    msg.fields = [PointField(name=n, offset=o, datatype=types[f[1:]], count=1)
                  for n, f, o in zip(names, formats, offsets)]
    msg.data = pts.tobytes()
    return msg


def _grid(n_rows=4, n_cols=5, h=0.1, x0=1.0, y0=-2.0):
    x = x0 + h * np.arange(n_cols)[None, :] + np.zeros((n_rows, 1))
    y = y0 + h * np.arange(n_rows)[:, None] + np.zeros((1, n_cols))
    z = np.sin(x) * np.cos(y)
    return x, y, z


@pytest.mark.parametrize("big_endian", [False, True])
def test_float64_cloud_with_extra_field_is_read_exactly(ros, big_endian):
    x, y, z = _grid()
    terrain = ros.conv.pointcloud_to_terrain(_float64_cloud(ros, x, y, z, big_endian=big_endian))
    assert_array_equal(terrain.heights_m, z)
    assert_allclose(terrain.spacing_m, 0.1, atol=1e-12)
    assert_allclose(terrain.origin_m, (1.0, -2.0), atol=1e-12)


def test_padded_rows_are_read(ros, rough):
    msg = ros.conv.terrain_to_pointcloud(rough, 0.0)
    n_rows, n_cols = rough.shape
    raw = np.frombuffer(bytes(msg.data), np.uint8).reshape(n_rows, 12 * n_cols)
    msg.data = np.concatenate([raw, np.zeros((n_rows, 8), np.uint8)], axis=1).tobytes()
    msg.row_step = 12 * n_cols + 8
    assert_allclose(ros.conv.pointcloud_to_terrain(msg).heights_m, rough.heights_m, atol=1e-8)


def _malformed_clouds():
    """Named edits that make a valid terrain cloud malformed."""
    def rename_z(ros, msg):
        msg.fields[2].name = "height"

    def int_field(ros, msg):
        msg.fields[0].datatype = 5  # INT32

    def count_two(ros, msg):
        msg.fields[1].count = 2

    def unorganized(ros, msg):
        msg.width, msg.height = msg.width * msg.height, 1
        msg.row_step = 12 * msg.width

    def short_data(ros, msg):
        msg.data = bytes(msg.data)[:-12]

    def small_row_step(ros, msg):
        msg.row_step = 12

    def nan_height(ros, msg):
        pts = np.frombuffer(bytes(msg.data), "<f4").copy()
        pts[3 * 7 + 2] = np.nan
        msg.data = pts.tobytes()

    def inf_x(ros, msg):
        pts = np.frombuffer(bytes(msg.data), "<f4").copy()
        pts[3 * 5] = np.inf
        msg.data = pts.tobytes()

    def non_uniform(ros, msg):
        pts = np.frombuffer(bytes(msg.data), "<f4").copy().reshape(msg.height, msg.width, 3)
        pts[:, 3:, 0] += 0.003  # one column interval 3 mm wider
        msg.data = pts.tobytes()

    def not_square(ros, msg):
        pts = np.frombuffer(bytes(msg.data), "<f4").copy().reshape(msg.height, msg.width, 3)
        pts[..., 1] *= 1.02  # y spacing 2 % larger than x spacing
        msg.data = pts.tobytes()

    def decreasing(ros, msg):
        pts = np.frombuffer(bytes(msg.data), "<f4").copy().reshape(msg.height, msg.width, 3)
        pts = pts[::-1, ::-1].copy()
        msg.data = pts.tobytes()

    def transposed(ros, msg):
        pts = np.frombuffer(bytes(msg.data), "<f4").copy().reshape(msg.height, msg.width, 3)
        pts[..., [0, 1]] = pts[..., [1, 0]]  # x along rows, y along columns
        msg.data = pts.tobytes()

    def other_frame(ros, msg):
        msg.header.frame_id = "odom"

    return [rename_z, int_field, count_two, unorganized, short_data, small_row_step, nan_height, inf_x,
            non_uniform, not_square, decreasing, transposed, other_frame]


@pytest.mark.parametrize("edit", _malformed_clouds(), ids=lambda f: f.__name__)
def test_malformed_cloud_rejected(ros, edit):
    from rover_model.terrain import slope

    msg = ros.conv.terrain_to_pointcloud(slope(0.2, length_m=0.3, width_m=0.2, spacing_m=0.05), 0.0)
    ros.conv.pointcloud_to_terrain(msg)  # valid before the edit
    edit(ros, msg)
    with pytest.raises(ros.pkg.MessageError):
        ros.conv.pointcloud_to_terrain(msg)


def test_cloud_of_other_frame_accepted_when_asked(ros, rough):
    msg = ros.conv.terrain_to_pointcloud(rough, 0.0, frame_id="odom")
    assert ros.conv.pointcloud_to_terrain(msg, frame_id=None).shape == rough.shape


def test_malformed_cloud_messages_say_what(ros, rough):
    msg = ros.conv.terrain_to_pointcloud(rough, 0.0)
    msg.fields = msg.fields[:2]
    with pytest.raises(ros.pkg.MessageError, match="z"):
        ros.conv.pointcloud_to_terrain(msg)
    msg = ros.conv.terrain_to_pointcloud(rough, 0.0)
    pts = np.frombuffer(bytes(msg.data), "<f4").copy().reshape(msg.height, msg.width, 3)
    pts[2, 4, 2] = np.nan
    msg.data = pts.tobytes()
    with pytest.raises(ros.pkg.MessageError, match="row 2, column 4"):
        ros.conv.pointcloud_to_terrain(msg)


# ---------------------------------------------------------------------------------------------------------- posture
def test_posture_pose_round_trip(ros, posture):
    msg = _cdr_round_trip(ros, ros.conv.posture_to_pose_stamped(posture, 3.5))
    assert msg.header.frame_id == "map"
    position, q = ros.conv.pose_stamped_to_arrays(msg)
    assert_allclose(position, posture.body_position_m, atol=1e-12)
    assert_allclose(q, posture.quaternion_xyzw, atol=1e-12)
    # Independent oracle: the quaternion rotates like the posture's rotation matrix.
    from scipy.spatial.transform import Rotation

    assert_allclose(Rotation.from_quat(q).as_matrix(), posture.rotation, atol=1e-9)


@pytest.mark.parametrize("field, value", [("x", math.nan), ("w", math.inf), ("norm", 0.0), ("norm", 1.01)])
def test_bad_pose_rejected(ros, posture, field, value):
    msg = ros.conv.posture_to_pose_stamped(posture, 0.0)
    if field == "norm":
        o = msg.pose.orientation
        o.x, o.y, o.z, o.w = o.x * value, o.y * value, o.z * value, o.w * value
    elif field == "x":
        msg.pose.position.x = value
    else:
        msg.pose.orientation.w = value
    with pytest.raises(ros.pkg.MessageError):
        ros.conv.pose_stamped_to_arrays(msg)


def test_pose_frame_checked(ros, posture):
    msg = ros.conv.posture_to_pose_stamped(posture, 0.0, frame_id="odom")
    with pytest.raises(ros.pkg.MessageError, match="odom"):
        ros.conv.pose_stamped_to_arrays(msg)
    assert ros.conv.pose_stamped_to_arrays(msg, frame_id="odom")[0].shape == (3,)


def test_posture_joint_state_round_trip(ros, posture):
    msg = _cdr_round_trip(ros, ros.conv.posture_to_joint_state(posture, 1.0))
    assert list(msg.name) == ["rocker_right", "bogie_right", "rocker_left", "bogie_left"]
    assert len(msg.velocity) == len(msg.effort) == 0
    assert_allclose(ros.conv.joint_state_to_suspension(msg), posture.suspension_angles_rad, atol=0)


# ----------------------------------------------------------------------------------------------------------- joints
POSITIONS = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
VELOCITIES = np.array([1.0, 1.1, 1.2, -1.3, 1.4, 1.5])
EFFORTS = np.array([-0.5, 0.25, 0.75, 1.0, 1.25, 1.5])


def test_wheel_joint_state_round_trip(ros):
    msg = _cdr_round_trip(ros, ros.conv.wheel_joint_state(POSITIONS, VELOCITIES, EFFORTS, 2.0))
    assert tuple(msg.name) == ros.iface.WHEEL_JOINTS
    for got, want in zip(ros.conv.joint_state_to_wheels(msg), (POSITIONS, VELOCITIES, EFFORTS)):
        assert_array_equal(got, want)


def test_joints_reordered_by_name_with_extra_joints(ros):
    from sensor_msgs.msg import JointState

    rng = np.random.default_rng(0)
    names = list(ros.iface.WHEEL_JOINTS) + ["rocker_right", "camera_pan"]
    perm = rng.permutation(len(names))
    pos = np.concatenate([POSITIONS, [9.0, 8.0]])
    vel = np.concatenate([VELOCITIES, [math.nan, 7.0]])  # NaN on a joint nobody asks for is fine
    eff = np.concatenate([EFFORTS, [math.nan, math.nan]])
    msg = JointState(name=[names[i] for i in perm], position=pos[perm].tolist(), velocity=vel[perm].tolist(),
                     effort=eff[perm].tolist())
    positions, velocities, efforts = ros.conv.joint_state_to_wheels(msg)
    assert_array_equal(positions, POSITIONS)
    assert_array_equal(velocities, VELOCITIES)
    assert_array_equal(efforts, EFFORTS)


def test_rover_joint_state_has_both_sets(ros, posture):
    msg = _cdr_round_trip(ros, ros.conv.rover_joint_state(POSITIONS, VELOCITIES, EFFORTS,
                                                          posture.suspension_angles_rad, 0.5))
    assert len(msg.name) == len(msg.position) == len(msg.velocity) == len(msg.effort) == 10
    assert_array_equal(ros.conv.joint_state_to_wheels(msg)[1], VELOCITIES)
    assert_allclose(ros.conv.joint_state_to_suspension(msg), posture.suspension_angles_rad, atol=0)
    with pytest.raises(ros.pkg.MessageError, match="rocker_right"):
        ros.conv.joint_values(msg, ros.iface.SUSPENSION_JOINTS, "velocity")  # not measured: NaN


def _bad_joint_states():
    def missing_joint(names, pos, vel, eff):
        return names[1:], pos[1:], vel[1:], eff[1:]

    def nan_position(names, pos, vel, eff):
        pos[2] = math.nan
        return names, pos, vel, eff

    def inf_effort(names, pos, vel, eff):
        eff[5] = -math.inf
        return names, pos, vel, eff

    def short_velocity(names, pos, vel, eff):
        return names, pos, vel[:-1], eff

    def empty_effort(names, pos, vel, eff):
        return names, pos, vel, []

    def duplicate_joint(names, pos, vel, eff):
        return names + names[:1], pos + pos[:1], vel + vel[:1], eff + eff[:1]

    return [missing_joint, nan_position, inf_effort, short_velocity, empty_effort, duplicate_joint]


@pytest.mark.parametrize("edit", _bad_joint_states(), ids=lambda f: f.__name__)
def test_bad_joint_state_rejected(ros, edit):
    from sensor_msgs.msg import JointState

    names, pos, vel, eff = edit(list(ros.iface.WHEEL_JOINTS), POSITIONS.tolist(), VELOCITIES.tolist(),
                                EFFORTS.tolist())
    msg = JointState(name=names, position=pos, velocity=vel, effort=eff)
    with pytest.raises(ros.pkg.MessageError):
        ros.conv.joint_state_to_wheels(msg)


def test_missing_joint_is_named(ros):
    from sensor_msgs.msg import JointState

    names = [n for n in ros.iface.WHEEL_JOINTS if n != "wheel_front_left"]
    msg = JointState(name=names, position=[0.0] * 5, velocity=[0.0] * 5, effort=[0.0] * 5)
    with pytest.raises(ros.pkg.MessageError, match="wheel_front_left"):
        ros.conv.joint_state_to_wheels(msg)


@pytest.mark.parametrize("bad", [POSITIONS[:5], np.append(POSITIONS, 0.0), [0, 0, 0, math.nan, 0, 0]])
def test_wheel_joint_state_refuses_bad_values(ros, bad):
    with pytest.raises(ros.pkg.MessageError):
        ros.conv.wheel_joint_state(bad, VELOCITIES, EFFORTS, 0.0)


# ------------------------------------------------------------------------------------------------- wheel arrays
def test_torque_command_round_trip(ros):
    msg = _cdr_round_trip(ros, ros.conv.torques_to_command(EFFORTS))
    assert list(msg.data) == EFFORTS.tolist()
    assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [("wheel", 6, 6)]
    assert_array_equal(ros.conv.command_to_torques(msg), EFFORTS)


def test_command_without_layout_accepted(ros):
    from std_msgs.msg import Float64MultiArray

    assert_array_equal(ros.conv.command_to_torques(Float64MultiArray(data=EFFORTS.tolist())), EFFORTS)


@pytest.mark.parametrize("data", [[1.0] * 5, [1.0] * 7, [], [1.0, 1.0, math.inf, 1.0, 1.0, 1.0],
                                  [math.nan] * 6])
def test_bad_command_rejected(ros, data):
    from std_msgs.msg import Float64MultiArray

    with pytest.raises(ros.pkg.MessageError):
        ros.conv.command_to_torques(Float64MultiArray(data=data))
    with pytest.raises(ros.pkg.MessageError):
        ros.conv.torques_to_command(data)


def test_command_with_data_offset_rejected(ros):
    msg = ros.conv.torques_to_command(EFFORTS)
    msg.layout.data_offset = 1
    with pytest.raises(ros.pkg.MessageError, match="data_offset"):
        ros.conv.command_to_torques(msg)


def test_slip_round_trip(ros):
    slip = np.array([0.0, 0.05, -0.1, 0.8, 1.0, 0.2])
    msg = _cdr_round_trip(ros, ros.conv.slip_to_message(slip))
    assert_array_equal(ros.conv.message_to_slip(msg), slip)


def test_twist_round_trip(ros):
    msg = _cdr_round_trip(ros, ros.conv.velocity_to_twist(0.05, -0.2))
    assert ros.conv.twist_to_velocity(msg) == (0.05, -0.2)
    msg.angular.z = math.nan
    with pytest.raises(ros.pkg.MessageError):
        ros.conv.twist_to_velocity(msg)


# ---------------------------------------------------------------------------------------------------------- contacts
@pytest.mark.parametrize("wheel", [0, 4, "wheel_front_left"])
def test_contact_wrench_round_trip(ros, wheel):
    msg = _cdr_round_trip(ros, ros.conv.contact_wrench(wheel, 12.5, 3.25, -0.5, 0.4, 7.0))
    w = msg.wrench
    assert (w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z) == (
        3.25, -0.5, 12.5, 0.0, 0.4, 0.0)
    joint = ros.iface.WHEEL_JOINTS[ros.iface.wheel_index(wheel)]
    assert msg.header.frame_id == joint + "_contact"
    assert ros.conv.wrench_to_contact(msg) == ros.conv.WheelContact(12.5, 3.25, -0.5, 0.4)


def test_contact_wrench_rejects(ros):
    with pytest.raises(ros.pkg.MessageError):
        ros.conv.contact_wrench(6, 1.0, 0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ros.pkg.MessageError):
        ros.conv.contact_wrench(0, math.nan, 0.0, 0.0, 0.0, 0.0)
    msg = ros.conv.contact_wrench(0, 1.0, 0.0, 0.0, 0.0, 0.0)
    msg.wrench.torque.y = math.inf
    with pytest.raises(ros.pkg.MessageError):
        ros.conv.wrench_to_contact(msg)


# ------------------------------------------------------------------------------------------------------- diagnostics
@pytest.mark.parametrize("level, constant_name", [
    ("OK", "OK"), ("WARN", "WARN"), ("ERROR", "ERROR"), ("STALE", "STALE"),
    (0, "OK"), (1, "WARN"), (2, "ERROR"), ("warn", "WARN"),
])
def test_diagnostic_levels_are_the_constants(ros, level, constant_name):
    from diagnostic_msgs.msg import DiagnosticStatus

    constant = getattr(DiagnosticStatus, constant_name)
    given = constant if isinstance(level, str) and level.isupper() else level
    status = ros.conv.diagnostic_status("force_estimator: wheel_rear_right", given, "msg")
    assert status.level == constant
    assert isinstance(status.level, bytes)
    assert status.level != b"0"  # the character '0' is not OK
    assert ros.conv.level_name(status.level) == constant_name


@pytest.mark.parametrize("bad", [b"0", b"\x04", 4, -1, "FINE", 1.0, True])
def test_bad_diagnostic_level_rejected(ros, bad):
    with pytest.raises(ros.pkg.MessageError):
        ros.conv.diagnostic_status("x", bad, "msg")


def test_diagnostic_values_and_array_round_trip(ros):
    from diagnostic_msgs.msg import DiagnosticStatus

    values = {"normal_force_n": 12.345678901234, "traction_force_n": np.float64(-0.5), "slip_ratio": 0.1,
              "torque_saturation_ratio": 0.95, "wheel": 3, "in_contact": True, "controller": "fuzzy",
              "power_w": math.nan}
    status = ros.conv.diagnostic_status("force_estimator: wheel_rear_left", DiagnosticStatus.WARN,
                                        "torque near saturation", values, hardware_id="rover")
    array = _cdr_round_trip(ros, ros.conv.diagnostic_array([status], 5.0))
    got = ros.conv.status_values(array.status[0])
    assert list(got) == list(values)
    assert float(got["normal_force_n"]) == 12.345678901234  # exact through text
    assert got["traction_force_n"] == "-0.5"
    assert (got["wheel"], got["in_contact"], got["controller"], got["power_w"]) == ("3", "true", "fuzzy", "nan")
    assert array.status[0].level == DiagnosticStatus.WARN


def test_worst_level(ros):
    from diagnostic_msgs.msg import DiagnosticStatus as D

    assert ros.conv.worst_level([]) == D.OK
    assert ros.conv.worst_level([D.OK, D.WARN, D.OK]) == D.WARN
    assert ros.conv.worst_level([D.WARN, D.ERROR, D.OK]) == D.ERROR


def test_diagnostic_keys_of_the_interface(ros):
    assert ros.iface.WHEEL_DIAGNOSTIC_KEYS == ("normal_force_n", "traction_force_n", "slip_ratio",
                                               "torque_saturation_ratio")
    assert ros.iface.ROVER_DIAGNOSTIC_KEYS == ("stability_margin", "power_w", "energy_j")


def test_package_exports(ros):
    for name in ros.pkg.__all__:
        assert hasattr(ros.pkg, name), name
    assert issubclass(ros.pkg.MessageError, ValueError)
