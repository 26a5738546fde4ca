"""posture_estimator: the odometry-to-map pose, and the node as a real process.

The node is the colcon-installed executable, started as ``ros2 run rover_nodes posture_estimator`` does (the
package prefix from the ament index of ``ros_ws/install``, then ``<prefix>/lib/rover_nodes/posture_estimator``).
The test process publishes the terrain (the ``step_then_slope`` course of ``terrain_server``, through the same
cloud conversion), odometry, joint states and IMU messages from an rclpy node of its own context in the test's ROS
domain, and checks ``/posture``, ``/posture/joint_states`` and ``/diagnostics`` against an oracle:
:func:`rover_model.kinematics.solve_posture` at the right middle wheel position whose posture puts the body where
the odometry says, on the terrain decoded from the same cloud.  Every wait is bounded by a deadline.
"""

import math
import signal

import numpy as np
import pytest
from numpy.testing import assert_allclose
from ros_helpers import GraphClient, assert_refused_at_start, node_fixture, ros_modules, stop

pytestmark = pytest.mark.ros

PACKAGE = "rover_nodes"
EXECUTABLE = "posture_estimator"
START_TIMEOUT_S = 15.0   # process start, discovery and the first diagnostics
REPLY_TIMEOUT_S = 10.0   # one service reply, one estimate or one status
DIAGNOSTICS_PERIOD_S = 0.2
ORACLE_TOL = 1e-9        # node estimate vs solve_posture, m and rad
GRAVITY_M_S2 = 9.80665
# Right middle wheel (x, y, yaw) of the poses used: the front wheels on top of the 3 in step and, 0.1 m further,
# the front wheels on the slope with the middle wheels on the step top (bogies turned the other way).
POSE_A = (0.50, 0.30, 0.05)
POSE_B = (0.60, 0.30, 0.05)


@pytest.fixture(scope="module")
def model():
    """The terrain as the node decodes it from the cloud, the geometry, and the oracle postures."""
    from rover_model.geometry import preset
    from rover_model.kinematics import solve_posture
    from rover_msgs_py import conversions
    from rover_nodes.terrain_server_node import named_terrain

    class Model:
        pass

    m = Model()
    m.geometry = preset("fsrl")
    m.cloud = conversions.terrain_to_pointcloud(named_terrain("step_then_slope", 0.025), 0.0)
    m.terrain = conversions.pointcloud_to_terrain(m.cloud)
    m.a = solve_posture(m.terrain, m.geometry, *POSE_A)
    m.b = solve_posture(m.terrain, m.geometry, *POSE_B)
    return m


# --------------------------------------------------------------------------------------------------- processes
@pytest.fixture
def ros():
    """The modules under test, imported only when the ``ros`` marker let the test run."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, JointState, PointCloud2

    return ros_modules(PoseStamped=PoseStamped, Odometry=Odometry, Imu=Imu, JointState=JointState,
                       PointCloud2=PointCloud2)


start_node = node_fixture(PACKAGE, EXECUTABLE)


class Client(GraphClient):
    """The rest of the graph: publishes the node's inputs, records its outputs, with bounded spinning."""

    def __init__(self, domain_id, ros):
        super().__init__(domain_id, "posture_estimator_test", target=EXECUTABLE, reply_timeout_s=REPLY_TIMEOUT_S)
        self.ros = ros
        iface = ros.iface
        self.poses, self.joints = [], []
        qos = {topic: spec.qos for topic, spec in iface.TOPICS.items()}   # the interface's profiles
        self.node.create_subscription(ros.PoseStamped, iface.POSTURE_TOPIC, self.poses.append,
                                      qos[iface.POSTURE_TOPIC])
        self.node.create_subscription(ros.JointState, iface.POSTURE_JOINT_STATES_TOPIC, self.joints.append,
                                      qos[iface.POSTURE_JOINT_STATES_TOPIC])
        self.watch_status("posture_estimator: posture")
        self.terrain_pub = self.node.create_publisher(ros.PointCloud2, iface.TERRAIN_TOPIC, qos[iface.TERRAIN_TOPIC])
        self.odom_pub = self.node.create_publisher(ros.Odometry, iface.ODOM_TOPIC, qos[iface.ODOM_TOPIC])
        self.joints_pub = self.node.create_publisher(ros.JointState, iface.JOINT_STATES_TOPIC,
                                                     qos[iface.JOINT_STATES_TOPIC])
        self.imu_pub = self.node.create_publisher(ros.Imu, iface.IMU_TOPIC, qos[iface.IMU_TOPIC])

    def wait_subscribed(self, process):
        pubs = (self.odom_pub, self.joints_pub, self.imu_pub)
        assert self.spin_until(lambda: all(p.get_subscription_count() > 0 for p in pubs), START_TIMEOUT_S,
                               process), f"the node did not subscribe (exit code {process.poll()})\n{process.log()}"

    def status(self, process, predicate, what):
        """The newest status, received from now on, that satisfies ``predicate(level_name, values, status)``."""
        conv = self.ros.conv
        return self.wait_status(process, after=len(self.statuses), what=what,
                                where=lambda s: predicate(conv.level_name(s.level), conv.status_values(s), s))

    def odometry(self, position_m, orientation_xyzw, stamp_s, frame_id="odom"):
        self.odom_pub.publish(self.ros.conv.odometry_message(position_m, orientation_xyzw, [0, 0, 0], [0, 0, 0],
                                                             stamp_s, frame_id=frame_id))

    def measured(self, posture, stamp_s):
        """Publish a /joint_states of the rover in ``posture`` and its accelerometer at rest."""
        self.joints_pub.publish(self.ros.conv.rover_joint_state(np.zeros(6), np.zeros(6), np.zeros(6),
                                                                posture.suspension_angles_rad, stamp_s))
        self.imu_pub.publish(self.ros.conv.imu_message(posture.rotation.T @ [0.0, 0.0, GRAVITY_M_S2], stamp_s))


@pytest.fixture
def client(ros, graph_client):
    return graph_client(Client, ros)


def _stamp_s(header):
    return header.stamp.sec + 1e-9 * header.stamp.nanosec


def _assert_estimate(client, pose_msg, joints_msg, posture, stamp_s):
    """The published estimate is the oracle's posture, in map, with the odometry's stamp."""
    assert pose_msg.header.frame_id == "map" and joints_msg.header.frame_id == ""
    assert _stamp_s(pose_msg.header) == pytest.approx(stamp_s, abs=1e-9)
    assert _stamp_s(joints_msg.header) == pytest.approx(stamp_s, abs=1e-9)
    position, quaternion = client.ros.conv.pose_stamped_to_arrays(pose_msg)
    assert_allclose(position, posture.body_position_m, atol=ORACLE_TOL, rtol=0)
    assert_allclose(quaternion, posture.quaternion_xyzw, atol=ORACLE_TOL, rtol=0)
    assert list(joints_msg.name) == list(client.ros.iface.SUSPENSION_JOINTS)
    assert_allclose(client.ros.conv.joint_state_to_suspension(joints_msg), posture.suspension_angles_rad,
                    atol=ORACLE_TOL, rtol=0)


def test_estimate_disagreement_bad_input_and_sigint(ros, client, start_node, model):
    node = start_node("-p", f"diagnostics_period_s:={DIAGNOSTICS_PERIOD_S}")
    client.wait_subscribed(node)
    status = client.status(node, lambda level, v, s: True, "any level")
    assert ros.conv.level_name(status.level) == "ERROR" and "no terrain" in status.message
    assert ros.conv.status_values(status)["posture_status"] == "no_terrain"

    # Parameters: invalid values are refused with a reason.
    for name, value, words in [("contact_model", "bogus", ["exact", "plane"]), ("rate_hz", 0.0, []),
                               ("suspension_warn_rad", -0.1, []), ("geometry", "lsr1", ["read-only"]),
                               ("odom_origin_in_map", [0.0, math.nan, 0.0], ["odom_origin_in_map"])]:
        result = client.set_parameter(name, value)
        assert not result.successful, f"{name}={value!r} was accepted"
        assert all(w in result.reason for w in words), f"{name}={value!r}: {result.reason!r}"

    # (1) The estimate of an odometry pose equals the oracle's posture, stamped with the odometry's stamp.
    client.terrain_pub.publish(model.cloud)
    a = model.a
    client.odometry(a.body_position_m, a.quaternion_xyzw, 10.0)
    assert client.spin_until(lambda: client.poses and client.joints, REPLY_TIMEOUT_S, node), node.log()
    _assert_estimate(client, client.poses[0], client.joints[0], a, 10.0)

    # (2) True suspension angles and accelerometer: OK, disagreements near zero.
    def agrees(level, v, s):
        return v["suspension_disagreement_rad"] != "nan" and v["tilt_disagreement_rad"] != "nan"
    client.measured(a, 10.0)
    ok = client.status(node, agrees, "both disagreements")
    assert ros.conv.level_name(ok.level) == "OK", ok.message
    v = ros.conv.status_values(ok)
    assert float(v["suspension_disagreement_rad"]) < ORACLE_TOL
    assert float(v["tilt_disagreement_rad"]) < 1e-12
    assert v["imu_quasi_static"] == "true" and v["posture_status"] == "ok"
    assert_allclose([float(v["roll_rad"]), float(v["pitch_rad"])], [a.roll_rad, a.pitch_rad], atol=ORACLE_TOL)
    assert_allclose([float(v["imu_roll_rad"]), float(v["imu_pitch_rad"])], [a.roll_rad, a.pitch_rad], atol=1e-12)

    # (3) The rover measures the posture 0.1 m further along (its odometry lags): WARN, with the disagreement.
    expected = np.abs(model.b.suspension_angles_rad - a.suspension_angles_rad)
    assert expected.max() > 0.05
    tilt_expected = max(abs(model.b.roll_rad - a.roll_rad), abs(model.b.pitch_rad - a.pitch_rad))
    client.measured(model.b, 10.1)
    warn = client.status(node, lambda level, v, s: level == "WARN", "level WARN")
    v = ros.conv.status_values(warn)
    assert float(v["suspension_disagreement_rad"]) == pytest.approx(expected.max(), abs=ORACLE_TOL)
    assert v["suspension_disagreement_joint"] == ros.iface.SUSPENSION_JOINTS[int(np.argmax(expected))]
    # The accelerometer is low-passed (0.5 s): its tilt moves from A's towards B's.
    assert 0.0 <= float(v["tilt_disagreement_rad"]) <= tilt_expected + 1e-12
    assert "suspension" in warn.message or "bogie" in warn.message

    # (4) Off the map: ERROR, nothing published, the node keeps running.
    published = len(client.poses)
    assert len(client.joints) == published
    client.odometry([5.0, 0.4, 0.19], [0.0, 0.0, 0.0, 1.0], 11.0)
    err = client.status(node, lambda level, v, s: v["posture_status"] == "off_map", "posture_status off_map")
    assert ros.conv.level_name(err.level) == "ERROR" and "off the map" in err.message
    assert ros.conv.status_values(err)["suspension_disagreement_rad"] == "nan"

    # (5) Malformed odometry (NaN position, wrong frame): ERROR, nothing published, still running.
    for position, frame, words in [([math.nan, 0.4, 0.19], "odom", "finite"), (a.body_position_m, "map", "frame")]:
        msg = ros.conv.odometry_message([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0, 0, 0], [0, 0, 0], 12.0,
                                        frame_id=frame)
        msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = (float(c) for c in position)
        client.odom_pub.publish(msg)
        bad = client.status(node, lambda level, v, s: v["posture_status"] == "invalid_odometry" and words in
                            s.message, f"invalid odometry ({words})")
        assert ros.conv.level_name(bad.level) == "ERROR"
    # A malformed joint state is dropped with a WARN-level note, not a crash.
    broken = ros.conv.rover_joint_state(np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(4), 12.0)
    broken.position = broken.position[:-1]
    client.joints_pub.publish(broken)
    client.status(node, lambda level, v, s: "/joint_states message was rejected" in s.message, "a rejected joint state")
    assert len(client.poses) == published, "a bad or off-map odometry produced an estimate"
    assert node.poll() is None, node.log()

    # (6) Good odometry again: a new estimate with its stamp; the status recovers.
    client.odometry(a.body_position_m, a.quaternion_xyzw, 13.0)
    client.measured(a, 13.0)
    assert client.spin_until(lambda: len(client.poses) > published and len(client.joints) > published,
                             REPLY_TIMEOUT_S, node), node.log()
    _assert_estimate(client, client.poses[-1], client.joints[-1], a, 13.0)
    assert len(client.poses) == len(client.joints) == published + 1
    client.status(node, lambda level, v, s: level == "OK" and v["posture_status"] == "ok", "level OK again")

    stop(node, signal.SIGINT)


def test_odom_origin_contact_model_stale_odometry_and_sigterm(ros, client, start_node, model):
    from rover_model.kinematics import quaternion_xyzw, rotation_matrix

    x0, y0, yaw0 = 0.2, -0.1, 0.3
    node = start_node("-p", f"diagnostics_period_s:={DIAGNOSTICS_PERIOD_S}", "-p", "odom_timeout_s:=0.5",
                      "-p", f"odom_origin_in_map:=[{x0}, {y0}, {yaw0}]", "-p", "contact_model:=exact")
    client.wait_subscribed(node)
    client.terrain_pub.publish(model.cloud)
    # Pose A's body, written in an odom frame whose origin is (x0, y0, yaw0) in map.
    a = model.a
    c, s = math.cos(yaw0), math.sin(yaw0)
    dx, dy = a.body_position_m[0] - x0, a.body_position_m[1] - y0
    odom_xy = [c * dx + s * dy, -s * dx + c * dy]
    q = quaternion_xyzw(rotation_matrix(POSE_A[2] - yaw0, a.roll_rad, a.pitch_rad))
    client.odometry([*odom_xy, 0.0], q, 20.0)
    assert client.spin_until(lambda: client.poses and client.joints, REPLY_TIMEOUT_S, node), node.log()
    _assert_estimate(client, client.poses[-1], client.joints[-1], a, 20.0)
    # A new contact model re-estimates the newest odometry (same stamp) with that model.
    from rover_model.body_pose import solve_posture_at_body
    plane = solve_posture_at_body(model.terrain, model.geometry, *a.body_position_m[:2], POSE_A[2],
                                  contact="plane").posture
    assert client.set_parameter("contact_model", "plane").successful
    assert client.spin_until(lambda: len(client.poses) == len(client.joints) == 2, REPLY_TIMEOUT_S, node)
    _assert_estimate(client, client.poses[1], client.joints[1], plane, 20.0)
    # No odometry for longer than odom_timeout_s: ERROR.
    stale = client.status(node, lambda level, v, s: "stale" in s.message, "stale odometry")
    assert ros.conv.level_name(stale.level) == "ERROR"
    assert float(ros.conv.status_values(stale)["odom_age_s"]) > 0.5
    stop(node, signal.SIGTERM)


def test_invalid_start_value_stops_with_reason(start_node):
    node = start_node("-p", "geometry:=moon")
    assert_refused_at_start(node, START_TIMEOUT_S, "geometry 'moon' is neither a preset")
