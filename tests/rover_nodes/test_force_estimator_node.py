"""force_estimator as a real process: oracle forces, diagnostics, markers, faults, parameters, exit.

The node runs as the colcon-installed executable, started as ``ros2 run rover_nodes force_estimator`` does
(a bash sourcing ``ros_ws/install/setup.bash``, the package prefix from the ament index, then
``<prefix>/lib/rover_nodes/force_estimator``).  The test process publishes a terrain, a ``/posture`` and
``/joint_states`` from an rclpy node of its own context in the test's ROS domain, and compares what comes back
with :func:`rover_model.statics.planar_response` computed here on the same terrain (the cloud read back) and the
same posture.  Every wait is bounded by a deadline.
"""

import math
import signal

import numpy as np
import pytest
from numpy.testing import assert_allclose
from ros_helpers import GraphClient, assert_refused_at_start, node_fixture, ros_modules, stop, values

pytestmark = pytest.mark.ros

PACKAGE = "rover_nodes"
EXECUTABLE = "force_estimator"
START_TIMEOUT_S = 20.0   # process start, discovery and the first diagnostics
REPLY_TIMEOUT_S = 10.0   # one service reply or one result
MU_STATIC, MU_DYNAMIC = 0.6, 0.5   # the node's defaults
FORCE_ATOL_N = 1e-9


@pytest.fixture(scope="module")
def ros():
    """The modules under test, imported only when the ``ros`` marker let the test run."""
    from rover_model import terrain as terrain_mod
    from rover_model.geometry import preset
    from rover_model.kinematics import solve_posture
    from rover_model.motor import FSRL_MOTORS, power_for_output_torques_w
    from rover_model.planar import WheelState
    from rover_model.stability import stability_margin
    from rover_model.statics import planar_response
    from rover_model.force_estimate import estimate_forces
    from rover_model.health import wheel_level
    from rover_msgs_py import markers

    return ros_modules(terrain=terrain_mod, preset=preset, solve_posture=solve_posture,
                       planar_response=planar_response, stability_margin=stability_margin, WheelState=WheelState,
                       FSRL_MOTORS=FSRL_MOTORS, power_for_output_torques_w=power_for_output_torques_w,
                       markers=markers, estimate_forces=estimate_forces, wheel_level=wheel_level)


# ------------------------------------------------------------------------------------------------ the process
start_node = node_fixture(PACKAGE, EXECUTABLE)


class Client(GraphClient):
    """The test's rclpy node: publishes the inputs, records the outputs, spins with deadlines."""

    def __init__(self, domain_id, ros):
        super().__init__(domain_id, "force_estimator_test", target=EXECUTABLE, reply_timeout_s=REPLY_TIMEOUT_S)
        self.ros = ros
        iface = ros.iface
        spec = iface.TOPICS
        self.terrain_pub = self.node.create_publisher(spec[iface.TERRAIN_TOPIC].msg_type, iface.TERRAIN_TOPIC,
                                                      spec[iface.TERRAIN_TOPIC].qos)
        self.pose_pub = self.node.create_publisher(spec[iface.POSTURE_TOPIC].msg_type, iface.POSTURE_TOPIC,
                                                   spec[iface.POSTURE_TOPIC].qos)
        self.joints_pub = self.node.create_publisher(spec[iface.JOINT_STATES_TOPIC].msg_type,
                                                     iface.JOINT_STATES_TOPIC, spec[iface.JOINT_STATES_TOPIC].qos)
        self.wrenches = [[] for _ in iface.WHEEL_CONTACT_TOPICS]
        for i, topic in enumerate(iface.WHEEL_CONTACT_TOPICS):
            self.node.create_subscription(spec[topic].msg_type, topic, self.wrenches[i].append, spec[topic].qos)
        self.slips, self.marker_arrays = [], []
        self.diagnostics = []   # each /diagnostics message of the node: {status name: status}
        self.node.create_subscription(spec[iface.WHEEL_SLIP_TOPIC].msg_type, iface.WHEEL_SLIP_TOPIC,
                                      self.slips.append, spec[iface.WHEEL_SLIP_TOPIC].qos)
        self.node.create_subscription(spec[iface.MARKERS_TOPIC].msg_type, iface.MARKERS_TOPIC,
                                      self.marker_arrays.append, spec[iface.MARKERS_TOPIC].qos)
        self.node.create_subscription(ros.DiagnosticArray, iface.DIAGNOSTICS_TOPIC, self._on_node_diagnostics,
                                      spec[iface.DIAGNOSTICS_TOPIC].qos)

    def _on_node_diagnostics(self, msg):
        names = {s.name: s for s in msg.status if s.name.startswith("force_estimator: ")}
        if names:
            self.diagnostics.append(names)

    def wait_for_subscribers(self, process):
        """Until the node's subscriptions have matched the three input publishers."""
        ok = self.spin_until(lambda: all(p.get_subscription_count() > 0
                                         for p in (self.terrain_pub, self.pose_pub, self.joints_pub)),
                             START_TIMEOUT_S, process)
        assert ok, f"the node did not subscribe to its inputs (exit code {process.poll()})\n{process.log()}"

    def publish_terrain(self, terrain):
        """Publish ``terrain`` as the node receives it; return the terrain read back from the cloud (the oracle's)."""
        cloud = self.ros.conv.terrain_to_pointcloud(terrain, 0.0)
        self.terrain_pub.publish(cloud)
        return self.ros.conv.pointcloud_to_terrain(cloud)

    def publish_pose(self, posture, stamp_s=1.0):
        self.pose_pub.publish(self.ros.conv.posture_to_pose_stamped(posture, stamp_s))

    def publish_joints(self, efforts_nm, stamp_s, velocities=None):
        velocities = np.zeros(6) if velocities is None else velocities
        self.joints_pub.publish(self.ros.conv.wheel_joint_state(np.zeros(6), velocities, efforts_nm, stamp_s))

    def latest_wrenches_stamped(self, stamp_s):
        """The six latest wrenches, if every one carries ``stamp_s``; else None."""
        if not all(self.wrenches):
            return None
        latest = [w[-1] for w in self.wrenches]
        ok = all(self.ros.conv.seconds_from_stamp(w.header.stamp) == pytest.approx(stamp_s, abs=1e-9) for w in latest)
        return latest if ok else None

    def wait_wrenches(self, stamp_s, process):
        assert self.spin_until(lambda: self.latest_wrenches_stamped(stamp_s) is not None, REPLY_TIMEOUT_S, process), (
            f"no six wrenches stamped {stamp_s} s (exit code {process.poll()}); latest diagnostics "
            f"{self.summary()}\n{process.log()}")
        return self.latest_wrenches_stamped(stamp_s)

    def wait_diagnostics(self, predicate, process, what):
        """Spin until a diagnostics message whose statuses (name -> status) satisfy ``predicate``; return it."""
        start = len(self.diagnostics)
        found = lambda: any(predicate(s) for s in self.diagnostics[start:])  # noqa: E731
        assert self.spin_until(found, REPLY_TIMEOUT_S, process), (
            f"no diagnostics with {what} (exit code {process.poll()}); latest {self.summary()}\n{process.log()}")
        return next(s for s in self.diagnostics[start:] if predicate(s))

    def wait_rover_at(self, posture, process):
        """Until the rover markers show the wheels of ``posture`` (the node has taken that pose and terrain)."""
        def shown():
            arrays = [a for a in self.marker_arrays if any(m.ns == self.ros.markers.WHEELS_NS and m.action == m.ADD
                                                           for m in a.markers)]
            if not arrays:
                return False
            wheels = [m for m in arrays[-1].markers if m.ns == self.ros.markers.WHEELS_NS]
            centers = [(m.pose.position.x, m.pose.position.y, m.pose.position.z) for m in wheels]
            return np.allclose(centers, posture.wheel_centers_m, rtol=0, atol=1e-9)
        assert self.spin_until(shown, REPLY_TIMEOUT_S, process), (
            f"the rover markers never showed the new posture; latest diagnostics {self.summary()}\n{process.log()}")

    def summary(self):
        if not self.diagnostics:
            return "none"
        return {n: (self.ros.conv.level_name(s.level), s.message) for n, s in self.diagnostics[-1].items()}


@pytest.fixture
def client(ros, graph_client):
    return graph_client(Client, ros)


def _wheel_name(ros, i):
    return f"force_estimator: {ros.iface.WHEEL_JOINTS[i]}"


def _assert_wrenches_match(ros, wrenches, response, torques):
    lateral = response.loads.lateral_forces_n[0]
    for i, w in enumerate(wrenches):
        assert w.header.frame_id == ros.iface.contact_frame_id(i)
        got = [w.wrench.force.z, w.wrench.force.x, w.wrench.force.y, w.wrench.torque.y]
        want = [response.normal_forces_n[i], response.traction_forces_n[i], lateral[i], torques[i]]
        assert_allclose(got, want, rtol=0, atol=FORCE_ATOL_N, err_msg=ros.iface.WHEEL_JOINTS[i])
        assert w.wrench.torque.x == 0.0 and w.wrench.torque.z == 0.0


def test_forces_diagnostics_markers_faults_and_sigint(ros, client, start_node):
    g = ros.preset("fsrl")
    node = start_node("-p", "input_timeout_s:=60.0", "-p", "diagnostics_period_s:=0.2",
                      "-p", "terrain_marker_max_points:=3000")
    # Without inputs: node-level ERROR on the rover and on every wheel, the reason named.
    status = client.wait_diagnostics(lambda s: "force_estimator: rover" in s, node, "a rover status")
    assert status["force_estimator: rover"].level == ros.DiagnosticStatus.ERROR
    assert "no terrain" in status["force_estimator: rover"].message
    assert all(status[_wheel_name(ros, i)].level == ros.DiagnosticStatus.ERROR for i in range(6))
    # Unknown values read nan, never a 0 that would mean a lost contact or a tipped rover.
    assert values(status[_wheel_name(ros, 0)]) == dict.fromkeys(ros.iface.WHEEL_DIAGNOSTIC_KEYS, "nan")
    rover = values(status["force_estimator: rover"])
    assert (rover["stability_margin"], rover["power_w"], rover["energy_j"]) == ("nan", "nan", "0.0")
    client.wait_for_subscribers(node)

    # (1) Flat ground, zero torques: the oracle's forces; the normal forces carry the weight m g.
    flat = client.publish_terrain(ros.terrain.flat(1.5, 1.2, spacing_m=0.05))
    p = ros.solve_posture(flat, g, 0.5, 0.4, 0.2)
    client.publish_pose(p)
    client.publish_joints(np.zeros(6), 10.0)
    wrenches = client.wait_wrenches(10.0, node)
    oracle = ros.planar_response(g, p, np.zeros(6), mu_static=MU_STATIC, mu_dynamic=MU_DYNAMIC)
    _assert_wrenches_match(ros, wrenches, oracle, np.zeros(6))
    weight = g.total_mass_kg * 9.80665
    assert_allclose(sum(w.wrench.force.z for w in wrenches), weight, rtol=1e-9)
    assert min(w.wrench.force.z for w in wrenches) > 1.0       # every wheel loaded
    assert client.spin_until(lambda: client.slips and list(client.slips[-1].data) == [0.0] * 6, REPLY_TIMEOUT_S)

    def all_ok(s):
        names = [_wheel_name(ros, i) for i in range(6)] + ["force_estimator: rover"]
        return all(n in s and s[n].level == ros.DiagnosticStatus.OK for n in names)

    status = client.wait_diagnostics(all_ok, node, "every status OK")
    for i in range(6):
        wheel = values(status[_wheel_name(ros, i)])
        assert tuple(wheel)[:4] == ros.iface.WHEEL_DIAGNOSTIC_KEYS
        assert float(wheel["normal_force_n"]) == pytest.approx(oracle.normal_forces_n[i], abs=FORCE_ATOL_N)
        assert float(wheel["slip_ratio"]) == 0.0 and float(wheel["torque_saturation_ratio"]) == 0.0
        assert wheel["state"] == "stick"
    rover = values(status["force_estimator: rover"])
    assert tuple(rover)[:3] == ros.iface.ROVER_DIAGNOSTIC_KEYS
    assert float(rover["stability_margin"]) == pytest.approx(1.0, abs=1e-9)
    assert float(rover["power_w"]) == 0.0 and float(rover["energy_j"]) == 0.0

    # Markers: the terrain mesh within its budget, and the rover (24 markers) in map with stable ids.
    def terrain_markers():
        return [m for a in client.marker_arrays for m in a.markers if m.ns == ros.markers.TERRAIN_NS
                and m.action == m.ADD]
    assert client.spin_until(lambda: terrain_markers(), REPLY_TIMEOUT_S, node), "no terrain marker"
    mesh = terrain_markers()[-1]
    assert mesh.type == mesh.TRIANGLE_LIST and mesh.header.frame_id == "map"
    assert 0 < len(mesh.points) <= 3000 and len(mesh.points) % 6 == 0 and len(mesh.colors) == len(mesh.points)
    rover_arrays = [a for a in client.marker_arrays if any(m.ns == ros.markers.WHEELS_NS for m in a.markers)]
    assert rover_arrays, "no rover markers"
    drawn = [m for m in rover_arrays[-1].markers if m.action != m.DELETEALL]
    assert [(m.ns, m.id) for m in drawn] == [(ns, i) for ns, ids in ros.markers.ROVER_MARKER_IDS.items() for i in ids]
    assert all(m.header.frame_id == "map" for m in drawn)
    normals = [m for m in drawn if m.ns == ros.markers.NORMAL_FORCES_NS]
    lengths = [math.dist((m.points[0].x, m.points[0].y, m.points[0].z), (m.points[1].x, m.points[1].y,
                                                                         m.points[1].z)) for m in normals]
    assert_allclose(lengths, 0.01 * oracle.normal_forces_n, rtol=1e-9)   # default 0.01 m/N

    # (2) A large torque on two wheels: the front right slips (ERROR), the rear left nears the limit (WARN).
    tau = np.array([0.0, 0.0, 0.65, 0.4, 0.0, 0.0])
    client.publish_joints(tau, 11.0)
    client.publish_joints(tau, 11.5)
    wrenches = client.wait_wrenches(11.5, node)
    oracle = ros.planar_response(g, p, tau, mu_static=MU_STATIC, mu_dynamic=MU_DYNAMIC)
    _assert_wrenches_match(ros, wrenches, oracle, tau)
    expected = ros.estimate_forces(g, p, tau, mu_static=MU_STATIC, mu_dynamic=MU_DYNAMIC)
    OK, WARN, ERROR = ros.DiagnosticStatus.OK, ros.DiagnosticStatus.WARN, ros.DiagnosticStatus.ERROR
    levels = [(OK, WARN, ERROR)[ros.wheel_level(expected, i)[0]] for i in range(6)]   # rover_model.health.Level
    assert levels == [OK, OK, ERROR, WARN, OK, OK]
    status = client.wait_diagnostics(lambda s: _wheel_name(ros, 2) in s and s[_wheel_name(ros, 2)].level == ERROR,
                                     node, "the front right wheel ERROR")
    assert [status[_wheel_name(ros, i)].level for i in range(6)] == levels
    front, rear = values(status[_wheel_name(ros, 2)]), values(status[_wheel_name(ros, 3)])
    assert front["state"] == "slip_forward" and float(front["torque_saturation_ratio"]) >= 0.9
    assert float(front["traction_force_n"]) == pytest.approx(MU_DYNAMIC * float(front["normal_force_n"]), rel=1e-12)
    assert 0.8 <= float(rear["slip_ratio"]) < 1.0
    assert float(rear["slip_ratio"]) == pytest.approx(expected.slip_ratios[3], rel=1e-12)
    power = float(np.sum(ros.power_for_output_torques_w(ros.FSRL_MOTORS, tau)))
    rover = values(status["force_estimator: rover"])
    assert float(rover["power_w"]) == pytest.approx(power, rel=1e-12)
    # Energy over the stamps: 0 W from 10 s to 11 s, then `power` from 11 s to 11.5 s.
    assert float(rover["energy_j"]) == pytest.approx(0.5 * power, rel=1e-12)
    assert client.spin_until(lambda: list(client.slips[-1].data)[3] == pytest.approx(expected.slip_ratios[3]),
                             REPLY_TIMEOUT_S)

    # (3) A new terrain, a slope, with the rover turned across it: lateral forces, and again the oracle.
    slope = client.publish_terrain(ros.terrain.slope(math.radians(18.0), length_m=1.5, width_m=1.2,
                                                     spacing_m=0.05))
    p = ros.solve_posture(slope, g, 0.6, 0.5, 0.3)
    tau = np.array([0.03, 0.05, 0.01, 0.03, 0.05, 0.01])
    client.publish_pose(p)
    client.publish_joints(tau, 12.0)
    client.wait_rover_at(p, node)            # inputs on different topics may arrive in any order
    client.publish_joints(tau, 12.5)
    wrenches = client.wait_wrenches(12.5, node)
    oracle = ros.planar_response(g, p, tau, mu_static=MU_STATIC, mu_dynamic=MU_DYNAMIC)
    assert np.min(np.abs(oracle.loads.lateral_forces_n)) > 0.1
    _assert_wrenches_match(ros, wrenches, oracle, tau)
    status = client.wait_diagnostics(
        lambda s: "force_estimator: rover" in s and float(values(s["force_estimator: rover"])
                                                          ["stability_margin"]) < 0.99, node, "the slope's margin")
    assert float(values(status["force_estimator: rover"])["stability_margin"]) == pytest.approx(
        float(ros.stability_margin(p, g).force_angle_margin), rel=1e-12)

    # (4) A pose off the map: ERROR with the reason, zero outputs, and the node carries on.
    counts = [len(w) for w in client.wrenches]
    off = ros.conv.posture_to_pose_stamped(p, 1.0)
    off.pose.position.x = 5.0
    client.pose_pub.publish(off)
    status = client.wait_diagnostics(lambda s: "off the map" in s["force_estimator: rover"].message, node,
                                     "an off-map ERROR")
    assert status["force_estimator: rover"].level == ERROR
    assert all(status[_wheel_name(ros, i)].level == ERROR for i in range(6))
    assert client.spin_until(lambda: all(len(w) > c for w, c in zip(client.wrenches, counts)), REPLY_TIMEOUT_S, node)
    assert all(w[-1].wrench.force.z == 0.0 and w[-1].wrench.force.x == 0.0 for w in client.wrenches)
    assert client.spin_until(lambda: list(client.slips[-1].data) == [0.0] * 6, REPLY_TIMEOUT_S, node)
    assert node.poll() is None, node.log()

    # (5) Joint states without a wheel joint: ERROR naming it; then good inputs bring the estimate back.
    client.publish_pose(p)
    bad = ros.conv.wheel_joint_state(np.zeros(6), np.zeros(6), tau, 13.0)
    bad.name[4] = "wheel_spare"
    client.joints_pub.publish(bad)
    status = client.wait_diagnostics(lambda s: "wheel_middle_left" in s["force_estimator: rover"].message, node,
                                     "a joint state ERROR")
    assert status["force_estimator: rover"].level == ERROR
    client.publish_joints(tau, 14.0)
    _assert_wrenches_match(ros, client.wait_wrenches(14.0, node), oracle, tau)

    # (6) SIGINT: a clean exit.
    stop(node, signal.SIGINT)


def test_stale_inputs_parameters_and_sigterm(ros, client, start_node):
    g = ros.preset("fsrl")
    node = start_node("-p", "input_timeout_s:=1.0", "-p", "diagnostics_period_s:=0.2", "-p", "contact_model:=plane")
    client.wait_for_subscribers(node)
    flat = client.publish_terrain(ros.terrain.flat(1.5, 1.2, spacing_m=0.05))
    p = ros.solve_posture(flat, g, 0.5, 0.6, -0.4, contact="plane")
    client.publish_pose(p)
    client.publish_joints(np.full(6, 0.02), 3.0)
    wrenches = client.wait_wrenches(3.0, node)
    _assert_wrenches_match(ros, wrenches, ros.planar_response(g, p, np.full(6, 0.02), mu_static=MU_STATIC,
                                                              mu_dynamic=MU_DYNAMIC), np.full(6, 0.02))
    # No new pose or joint state for longer than input_timeout_s: ERROR, zero wrenches.
    status = client.wait_diagnostics(lambda s: "stale" in s["force_estimator: rover"].message, node, "a stale ERROR")
    assert status["force_estimator: rover"].level == ros.DiagnosticStatus.ERROR
    assert client.spin_until(lambda: all(w[-1].wrench.force.z == 0.0 for w in client.wrenches), REPLY_TIMEOUT_S,
                             node)

    # Parameters: refused with a reason, or taken.
    for name, value, words in [("mu_dynamic", 0.7, ["mu_dynamic", "mu_static"]),
                               ("mu_static", 0.0, ["mu_static"]),
                               ("contact_model", "soft", ["contact_model", "exact", "plane"]),
                               ("stability_error_margin", 0.5, ["stability_error_margin"]),
                               ("rate_hz", float("nan"), ["rate_hz"]),
                               ("geometry", "lsr1", ["read-only"])]:
        result = client.set_parameter(name, value)
        assert not result.successful, f"{name}={value!r} was accepted"
        assert all(w in result.reason for w in words), f"{name}={value!r}: reason {result.reason!r}"
    assert client.set_parameter("mu_static", 0.8).successful
    client.publish_pose(p)
    client.publish_joints(np.full(6, 0.02), 4.0)
    wrenches = client.wait_wrenches(4.0, node)
    _assert_wrenches_match(ros, wrenches, ros.planar_response(g, p, np.full(6, 0.02), mu_static=0.8,
                                                              mu_dynamic=MU_DYNAMIC), np.full(6, 0.02))
    stop(node, signal.SIGTERM)


def test_invalid_start_value_stops_with_reason(start_node):
    node = start_node("-p", "mu_dynamic:=0.7")
    assert_refused_at_start(node, START_TIMEOUT_S, "mu_dynamic (0.7) must not exceed mu_static (0.6)")
