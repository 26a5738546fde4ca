"""traction_controller as a real process: commands against the core controllers, switching, watchdog, shutdown.

The node is the colcon-installed executable, started as ``ros2 run rover_traction traction_controller`` does:
in an environment sourced from ``ros_ws/install/setup.bash``, the package prefix from the ament index, then
``<prefix>/lib/rover_traction/traction_controller``.  The test process talks to it through an rclpy node of its
own context (standard message types only) in the test's ROS domain, in lockstep: it publishes one
``/joint_states`` sample and waits for the torque command.  The expected commands come from an oracle: the core
controllers (``make_controller``) stepped offline on the same speeds and periods, with the restart rules the
node documents.  Every wait is bounded by a deadline.
"""

import math
import signal
import time

import numpy as np
import pytest
from numpy.testing import assert_allclose
from ros_helpers import GraphClient, assert_refused_at_start, node_fixture, ros_modules, stop, values

pytestmark = pytest.mark.ros

PACKAGE = "rover_nodes"
EXECUTABLE = "traction_controller"
NODE = "traction_controller"
STATUS_NAME = f"{NODE}: traction controller"
START_TIMEOUT_S = 15.0   # process start, discovery and the first diagnostics
REPLY_TIMEOUT_S = 10.0   # one service reply or one message
ORACLE_ATOL = 1e-9       # N m: the node runs the same arithmetic as the oracle
T0_NS = 1_000_000_000_000  # first sample stamp, 1000 s
SAMPLE_NS = 20_000_000     # 20 ms between samples (the node's nominal period is 10 ms)


@pytest.fixture
def ros():
    """The modules under test, imported only when the ``ros`` marker let the test run."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import Twist
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from rover_model.geometry import preset
    from rover_traction.controller import WheelMeasurements
    from rover_traction.registry import make_controller
    from rover_traction.fuzzy import FuzzyParams
    from rover_traction.pi import PIParams

    return ros_modules(Time=Time, JointState=JointState, Twist=Twist, Float64MultiArray=Float64MultiArray,
                       preset=preset, WheelMeasurements=WheelMeasurements, make_controller=make_controller,
                       PIParams=PIParams, FuzzyParams=FuzzyParams)


start_node = node_fixture(PACKAGE, EXECUTABLE)


class Client(GraphClient):
    """An rclpy node in a fresh context on the test's domain: the rover's sensors and its effort controller."""

    def __init__(self, domain_id, ros):
        super().__init__(domain_id, "traction_controller_test", target=NODE, spin_period_s=0.02,
                         reply_timeout_s=REPLY_TIMEOUT_S)
        self.ros = ros
        iface = ros.iface
        self.commands = []   # (monotonic time, torques (6,))
        self.watch_status(STATUS_NAME)
        self.command_sub = self.node.create_subscription(ros.Float64MultiArray, iface.WHEEL_EFFORT_COMMAND_TOPIC,
                                                         self._on_command, iface.COMMAND_QOS)
        self.joint_states_pub = self.node.create_publisher(ros.JointState, iface.JOINT_STATES_TOPIC,
                                                           iface.RELIABLE_QOS)
        self.cmd_vel_pub = self.node.create_publisher(ros.Twist, iface.CMD_VEL_TOPIC, iface.COMMAND_QOS)

    def _on_command(self, msg):
        self.commands.append((time.monotonic(), np.array(msg.data, dtype=float)))

    def wait_connected(self, process):
        """Wait until the node is up (a status) and every topic between us is matched."""
        def connected():
            return (self.statuses and self.joint_states_pub.get_subscription_count() > 0
                    and self.cmd_vel_pub.get_subscription_count() > 0
                    and self.command_sub.get_publisher_count() > 0)
        assert self.spin_until(connected, START_TIMEOUT_S, process), f"node not connected:\n{process.log()}"

    def sample(self, speeds, stamp_ns, process, *, expect_command=True):
        """Publish one ``/joint_states`` sample; return the command it gives (None if not expected)."""
        self.joint_states_pub.publish(joint_state(self.ros, speeds, stamp_ns))
        if not expect_command:
            return None
        count = len(self.commands)
        assert self.spin_until(lambda: len(self.commands) > count, REPLY_TIMEOUT_S, process), (
            f"no command for the sample at {stamp_ns} ns:\n{process.log()}")
        assert len(self.commands) == count + 1, "more than one command for one sample"
        return self.commands[-1][1]

    def wait_status(self, process, level=None, **expected):
        """Spin until a status (of ``level``, if given) with the expected values arrives; return it."""
        return super().wait_status(process, level, timeout_s=START_TIMEOUT_S, **expected)


@pytest.fixture
def client(ros, graph_client):
    """A :class:`Client` on the domain of ``ros_env``, closed after the test."""
    return graph_client(Client, ros)


def joint_state(ros, speeds, stamp_ns):
    """A ``/joint_states`` sample: the wheels out of order among the suspension joints (NaN velocity there)."""
    iface = ros.iface
    order = [5, 2, 0, 4, 1, 3]
    msg = ros.JointState()
    msg.header.stamp = ros.Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
    msg.name = list(iface.SUSPENSION_JOINTS[:2]) + [iface.WHEEL_JOINTS[i] for i in order] + list(
        iface.SUSPENSION_JOINTS[2:])
    msg.position = [0.1, -0.1] + [float(i) for i in order] + [0.2, -0.2]
    msg.velocity = [math.nan, math.nan] + [float(speeds[i]) for i in order] + [math.nan, math.nan]
    msg.effort = [math.nan, math.nan] + [0.0] * 6 + [math.nan, math.nan]
    return msg


class Oracle:
    """What the node must command, from the core controllers and the node's documented rules.

    A step restarts (reset with the torques last commanded, then the nominal period) on the first sample, a
    stamp not later than the previous one, or a gap above ``max_period_s``; otherwise ``dt`` is the stamp
    difference.  A switch or new gains build the controller and reset it with the torques last commanded.
    """

    def __init__(self, ros, name, params=None, control_period_s=0.01, max_period_s=0.1):
        self.ros = ros
        self.control_period_s, self.max_period_s = control_period_s, max_period_s
        self.torques = np.zeros(6)
        self.prev_ns = None
        self.switch(name, params)

    def switch(self, name, params=None):
        self.controller = self.ros.make_controller(name, params)
        self.controller.reset(self.torques)

    def zero(self):
        """The watchdog: zero torques, restart at the next sample."""
        self.torques = np.zeros(6)
        self.controller.reset(self.torques)
        self.prev_ns = None

    def step(self, speeds, desired, stamp_ns):
        dt_s = None if self.prev_ns is None else (stamp_ns - self.prev_ns) / 1e9
        if dt_s is None or dt_s <= 0.0 or dt_s > self.max_period_s:
            self.controller.reset(self.torques)
            dt_s = self.control_period_s
        self.prev_ns = stamp_ns
        measurements = self.ros.WheelMeasurements(speeds, desired, time_s=stamp_ns / 1e9)
        self.torques = self.controller.step(measurements, dt_s)
        return self.torques


def test_config_file_lists_every_parameter_at_its_default(repo_root):
    import yaml

    from rover_nodes.traction_controller_node import PARAMETER_DEFAULTS

    doc = yaml.safe_load((repo_root / "rover_nodes" / "config" / "traction_controller.yaml").read_text())
    flat = {}

    def walk(prefix, value):
        if isinstance(value, dict):
            for key, item in value.items():
                walk(f"{prefix}.{key}" if prefix else key, item)
        else:
            flat[prefix] = value

    walk("", doc[NODE]["ros__parameters"])
    assert flat == PARAMETER_DEFAULTS
    assert all(type(flat[k]) is type(v) for k, v in PARAMETER_DEFAULTS.items())  # 0.0, not 0


def test_oracle_switching_gains_restarts_and_sigint(ros, client, start_node, ros_ws_install):
    # A long watchdog timeout: the service calls and status waits between samples must not zero the torques.
    node = start_node("-p", "joint_states_timeout_s:=30.0")
    client.wait_connected(node)
    status = client.wait_status(node, ros.DiagnosticStatus.WARN, controller="fuzzy")
    assert "waiting for /joint_states" in status.message
    assert list(values(status))[:2] == list(ros.iface.CONTROLLER_DIAGNOSTIC_KEYS)

    # The declared defaults are the installed parameter file's values.
    import yaml
    from rover_nodes.traction_controller_node import PARAMETER_DEFAULTS
    installed = ros_ws_install / PACKAGE / "share" / PACKAGE / "config" / "traction_controller.yaml"
    assert yaml.safe_load(installed.read_text())[NODE]["ros__parameters"]["controller"] == "fuzzy"
    names = [n for n in PARAMETER_DEFAULTS if n != "joint_states_timeout_s"]
    assert client.get_parameters(*names) == [PARAMETER_DEFAULTS[n] for n in names]

    rng = np.random.default_rng(3)
    desired = np.full(6, 0.025 / 0.05)  # default_speed_m_s / wheel radius of fsrl, rad/s
    oracle = Oracle(ros, "fuzzy")
    stamp = T0_NS

    def run(n, spread_rad_s=0.15):
        nonlocal stamp
        last = None
        for _ in range(n):
            speeds = desired + spread_rad_s * rng.standard_normal(6)
            got = client.sample(speeds, stamp, node)
            assert_allclose(got, oracle.step(speeds, desired, stamp), rtol=0, atol=ORACLE_ATOL)
            stamp += SAMPLE_NS
            last = got
        return last

    # (1) Fuzzy from zero torques: every command equals the offline controller's.
    torques = run(15)
    assert np.abs(torques).max() > 0.02, "the fuzzy controller hardly acted; the comparison would be weak"

    # (2) Switch to PI through SetParameters: bumpless, the first PI command is the last fuzzy one.
    result = client.set_parameter("controller", "pi")
    assert result.successful, result.reason
    oracle.switch("pi")
    speeds = desired + 0.1
    first = client.sample(speeds, stamp, node)
    assert_allclose(first, oracle.step(speeds, desired, stamp), rtol=0, atol=ORACLE_ATOL)
    assert_allclose(first, torques, rtol=0, atol=1e-12)
    stamp += SAMPLE_NS
    torques = run(8)
    status = client.wait_status(node, ros.DiagnosticStatus.OK, controller="pi", switches="1")
    assert float(values(status)["period_s"]) == pytest.approx(0.02, abs=1e-12)
    assert "switched traction controller from 'fuzzy' to 'pi'" in node.log()

    # (3) Invalid values are refused with a reason and change nothing.
    for name, value, words in [("controller", "bangbang", ["bangbang", "'fuzzy'", "'pi'", "'off'"]),
                               ("pi.max_torque_nm", 0.0, ["PIParams.max_torque_nm must be > 0"]),
                               ("pi.anti_windup", "sometimes", ["PIParams.anti_windup must be one of"]),
                               ("pi.kp_nm_s_per_rad", 200.0, ["pi.kp_nm_s_per_rad"]),
                               ("fuzzy.tau_0_nm", 1.0, ["FuzzyParams.tau_0_nm", "must not exceed"]),
                               ("geometry", "/nonexistent/rover.yaml", ["/nonexistent/rover.yaml", "fsrl"]),
                               ("max_period_s", 0.001, ["max_period_s", "control_period_s"]),
                               ("diagnostics_period_s", 0.5, ["read-only"])]:
        result = client.set_parameter(name, value)
        assert not result.successful, f"{name}={value!r} was accepted"
        assert all(w in result.reason for w in words), f"{name}={value!r}: reason {result.reason!r}"
    assert client.get_parameters("controller", "pi.max_torque_nm", "fuzzy.tau_0_nm") == [
        "pi", PARAMETER_DEFAULTS["pi.max_torque_nm"], 0.01]
    torques = run(3)  # still the same PI, uninterrupted

    # (4) New gains of the active controller: rebuilt bumplessly from the last torques.
    assert client.set_parameter("pi.kp_nm_s_per_rad", 0.8).successful
    oracle.switch("pi", ros.PIParams(kp_nm_s_per_rad=0.8))
    run(5)
    # Gains of the inactive controller are kept for the next switch.
    assert client.set_parameter("fuzzy.omega_0_rad_s", 0.2).successful

    # (5) Restarts: a stamp that goes back, then a gap above max_period_s; each holds the last torques (PI).
    for jump_ns in (-5_000_000, 500_000_000):
        before = oracle.torques.copy()
        stamp = oracle.prev_ns + jump_ns  # from the last stamp sent
        speeds = desired + 0.05 * rng.standard_normal(6)
        got = client.sample(speeds, stamp, node)
        assert_allclose(got, oracle.step(speeds, desired, stamp), rtol=0, atol=ORACLE_ATOL)
        assert_allclose(got, before, rtol=0, atol=1e-12)
        stamp += SAMPLE_NS
        run(3)
    client.wait_status(node, controller="pi", restarts="2")

    # (6) Back to fuzzy, with its new omega_0, then off.
    assert client.set_parameter("controller", "fuzzy").successful
    oracle.switch("fuzzy", ros.FuzzyParams(omega_0_rad_s=0.2))
    run(5)
    assert client.set_parameter("controller", "off").successful
    oracle.switch("off")
    assert_allclose(run(2), np.zeros(6), atol=0)
    client.wait_status(node, ros.DiagnosticStatus.OK, controller="off", switches="3")

    # (7) SIGINT: a clean exit.
    stop(node, signal.SIGINT)


def test_cmd_vel_bad_samples_watchdog_and_sigterm(ros, client, start_node, ros_ws_install):
    timeout_s = 0.4
    params = ros_ws_install / PACKAGE / "share" / PACKAGE / "config" / "traction_controller.yaml"
    # The watchdog timeout is lowered once the waits for statuses between samples are over.
    node = start_node("--params-file", str(params), "-p", "controller:=pi", "-p", "joint_states_timeout_s:=30.0")
    client.wait_connected(node)
    client.wait_status(node, ros.DiagnosticStatus.WARN, controller="pi")
    geometry = ros.preset("fsrl")
    half_track, radius = geometry.track_width_m / 2, geometry.wheel_radius_m
    right = np.array([True, True, True, False, False, False])  # wheel order: the right side first
    oracle = Oracle(ros, "pi")
    stamp = T0_NS

    measured = np.full(6, 0.3)  # wheel speeds, rad/s

    def run(n, desired):
        nonlocal stamp
        got = None
        for _ in range(n):
            got = client.sample(measured, stamp, node)
            assert_allclose(got, oracle.step(measured, desired, stamp), rtol=0, atol=ORACLE_ATOL)
            stamp += SAMPLE_NS
        return got

    # (1) /cmd_vel gives the skid-steering speeds: a left turn (w > 0) slows the left (inner) wheels.
    for v, w in [(0.02, 0.1), (0.03, -0.15)]:
        twist = ros.Twist()
        twist.linear.x, twist.angular.z = v, w
        client.cmd_vel_pub.publish(twist)
        client.wait_status(node, cmd_vel_speed_m_s=repr(v), cmd_vel_yaw_rate_rad_s=repr(w))
        desired = np.where(right, (v + w * half_track) / radius, (v - w * half_track) / radius)
        torques = run(4, desired)
        inner = ~right if w > 0 else right
        assert (desired[inner] < desired[~inner]).all() and (torques[inner] < torques[~inner]).all()
    status = client.wait_status(node, ros.DiagnosticStatus.OK, steps="8")
    assert float(values(status)["desired_right_rad_s"]) == pytest.approx(desired[0], abs=1e-12)
    assert float(values(status)["desired_left_rad_s"]) == pytest.approx(desired[3], abs=1e-12)

    # A non-finite /cmd_vel is ignored: the previous one stays in force.
    bad = ros.Twist()
    bad.linear.x = math.nan
    client.cmd_vel_pub.publish(bad)
    client.wait_status(node, bad_cmd_vel="1", cmd_vel_speed_m_s=repr(0.03))
    run(2, desired)

    # With a cmd_vel timeout shorter than the command's age, the desired speeds fall to zero.
    client.spin_until(lambda: False, 0.1, node)
    assert client.set_parameter("cmd_vel_timeout_s", 0.05).successful
    run(3, np.zeros(6))
    client.wait_status(node, cmd_vel_timed_out="true", desired_right_rad_s="0.0", desired_left_rad_s="0.0")
    assert client.set_parameter("cmd_vel_timeout_s", 0.0).successful
    run(2, desired)

    # (2) Malformed samples: no step, no command, a WARN status, no crash.
    malformed = [joint_state(ros, measured, stamp) for _ in range(4)]
    malformed[0].name = malformed[0].name[:-3]                       # a wheel joint missing
    malformed[0].velocity = malformed[0].velocity[:-3]
    malformed[1].velocity = list(malformed[1].velocity[:3]) + [math.nan] + list(malformed[1].velocity[4:])
    malformed[2].velocity = malformed[2].velocity[:5]                # fewer velocities than names
    malformed[3].name = list(malformed[3].name[:-1]) + [malformed[3].name[2]]  # a wheel listed twice
    commands_before = len(client.commands)
    for msg in malformed:
        client.joint_states_pub.publish(msg)
    status = client.wait_status(node, ros.DiagnosticStatus.WARN, bad_samples="4")
    assert "bad /joint_states sample" in status.message
    client.spin_until(lambda: False, 0.2, node)
    assert len(client.commands) == commands_before, "a malformed sample gave a command"
    assert "ignored /joint_states sample" in node.log()

    # If only malformed samples arrive, the watchdog (timeout now lowered at run time) zeroes the torques.
    assert client.set_parameter("joint_states_timeout_s", timeout_s).successful
    deadline = time.monotonic() + timeout_s + 5.0
    while len(client.commands) == commands_before and time.monotonic() < deadline:
        client.joint_states_pub.publish(malformed[1])
        client.spin_until(lambda: len(client.commands) > commands_before, 0.05, node)
    assert len(client.commands) > commands_before, f"no zero torque under bad samples:\n{node.log()}"
    assert_allclose(client.commands[commands_before][1], np.zeros(6), atol=0)
    status = client.wait_status(node, ros.DiagnosticStatus.ERROR)
    assert "joint_states stale" in status.message
    assert node.poll() is None, node.log()

    # A fresh sample restarts the controller from zero torques.
    oracle.zero()
    commands_before = len(client.commands)
    run(4, desired)
    last_sample = time.monotonic()
    assert all(np.abs(c).max() > 0 for _, c in client.commands[commands_before + 1:]), "not controlling"

    # (3) The samples stop: zero torque within the timeout (steady clock) plus a margin, then repeated.
    commands_before = len(client.commands)
    assert client.spin_until(lambda: len(client.commands) > commands_before, timeout_s + 2.0, node), (
        f"no zero torque after the samples stopped:\n{node.log()}")
    when, zero = client.commands[commands_before]
    assert_allclose(zero, np.zeros(6), atol=0)
    assert when - last_sample >= timeout_s - 0.05
    assert client.spin_until(lambda: len(client.commands) > commands_before + 1, 3.0, node), "no repeat"
    assert_allclose(client.commands[-1][1], np.zeros(6), atol=0)
    status = client.wait_status(node, ros.DiagnosticStatus.ERROR, stale_events="2")
    assert "joint_states stale" in status.message
    assert "commanding zero torque" in node.log()

    # (4) SIGTERM: a clean exit.
    stop(node, signal.SIGTERM)


def test_invalid_start_value_stops_with_reason(start_node):
    node = start_node("-p", "controller:=bangbang")
    assert_refused_at_start(node, START_TIMEOUT_S, "unknown traction controller 'bangbang'")
