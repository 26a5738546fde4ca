"""The simulator node ``sim`` as a real process: topics, lockstep against the offline simulator, watchdog,
refused commands, services, parameters, clean shutdown.

The node is the colcon-installed executable, started as ``ros2 run rover_nodes sim`` does (an environment
sourced from ``ros_ws/install/setup.bash``, the package prefix from the ament index, then
``<prefix>/lib/rover_nodes/sim``).  The test process talks to it through an rclpy node of its own context in
the test's ROS domain, with the standard message types, and plays the traction controller: it answers each
``/joint_states`` sample with one torque command.  The oracle is :class:`rover_traction.simulation.RoverSimulator`
run in the test process with the same task, seed, sensors and commands.  Every wait is bounded by a deadline;
the flat course and short runs keep the file fast.
"""

import math
import signal

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose
from ros_helpers import GraphClient, assert_refused_at_start, node_fixture, ros_modules, stop, values

pytestmark = pytest.mark.ros

PACKAGE = "rover_nodes"
EXECUTABLE = "sim"
NODE = "sim"
START_TIMEOUT_S = 20.0   # process start, discovery and the first status
REPLY_TIMEOUT_S = 10.0   # one service reply or one message
#: Constant answer of the test controller, N m, wheel order (different per wheel, so that the order shows).
TORQUES_NM = (0.30, 0.32, 0.28, 0.31, 0.29, 0.33)
#: Oracle tolerance: the node runs the same float64 code on the same inputs.
EXACT = dict(rtol=0.0, atol=1e-12)


@pytest.fixture
def ros():
    """The modules under test, imported only when the ``ros`` marker let the test run."""
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    from rover_nodes import sim_node as sim

    return ros_modules(Reliability=ReliabilityPolicy, Durability=DurabilityPolicy,
                       Float64MultiArray=Float64MultiArray, sim=sim)


start_sim = node_fixture(PACKAGE, EXECUTABLE)


class Client(GraphClient):
    """The test's rclpy node: subscribes every topic of the simulator, plays the controller, calls services."""

    def __init__(self, domain_id, ros):
        super().__init__(domain_id, "sim_test", target=NODE, spin_period_s=0.02, reply_timeout_s=REPLY_TIMEOUT_S)
        self.ros = ros
        iface = ros.iface
        self.received = {topic: [] for topic in (iface.CLOCK_TOPIC, iface.JOINT_STATES_TOPIC, iface.IMU_TOPIC,
                                                  iface.ODOM_TOPIC, iface.GROUND_TRUTH_POSE_TOPIC)}
        for topic in self.received:
            spec = iface.TOPICS[topic]   # the interface's QoS: best effort for /clock and /imu
            self.node.create_subscription(spec.msg_type, topic, self._store(topic), spec.qos)
        self.watch_status(f"{NODE}: simulator")
        command = iface.TOPICS[iface.WHEEL_EFFORT_COMMAND_TOPIC]
        self.command_pub = self.node.create_publisher(command.msg_type, command.name, command.qos)
        self.answering = False       # answer each /joint_states sample with TORQUES_NM
        self.answered_stamps = []    # stamps (s) of the samples answered
        self._clients = {name: self.node.create_client(spec.srv_type, name) for name, spec in iface.SERVICES.items()
                         if spec.server == "sim"}

    def _store(self, topic):
        def callback(msg):
            self.received[topic].append(msg)
            if topic == self.ros.iface.JOINT_STATES_TOPIC and self.answering:
                self.command_pub.publish(self.ros.conv.torques_to_command(TORQUES_NM))
                self.answered_stamps.append(stamp_s(self.ros, msg))
        return callback

    def wait_connected(self, process):
        """Wait until every simulator topic, the command subscription and the services are matched."""
        topics = list(self.received) + [self.ros.iface.DIAGNOSTICS_TOPIC]
        ok = self.spin_until(lambda: all(self.node.count_publishers(t) >= 1 for t in topics)
                             and self.command_pub.get_subscription_count() >= 1, START_TIMEOUT_S, process)
        assert ok, f"the simulator's endpoints did not appear (exit code {process.poll()}):\n{process.log()}"
        for client in self._clients.values():
            assert client.wait_for_service(timeout_sec=REPLY_TIMEOUT_S), f"{client.srv_name} is not offered"

    def call_service(self, service, **fields):
        """Call one of the interface's services; the response."""
        return self.call(self._clients[service], self.ros.iface.SERVICES[service].srv_type.Request(**fields))

    def send(self, data):
        """Publish a raw ``Float64MultiArray`` command (no validation on this side)."""
        self.command_pub.publish(self.ros.Float64MultiArray(data=[float(x) for x in data]))


@pytest.fixture
def client(ros, graph_client):
    """A :class:`Client` on the domain of ``ros_env``, closed after the test."""
    return graph_client(Client, ros)


def stamp_s(ros, msg):
    return ros.conv.seconds_from_stamp(msg.header.stamp)


def _check_endpoints(ros, client):
    """Types and QoS of the simulator's publishers, its command subscription and its services."""
    iface, node = ros.iface, client.node
    for topic in list(client.received) + [iface.DIAGNOSTICS_TOPIC]:
        spec = iface.TOPICS[topic]
        infos = [i for i in node.get_publishers_info_by_topic(topic) if i.node_name == NODE]
        assert len(infos) == 1, f"{topic}: publishers {infos}"
        assert infos[0].topic_type == spec.type_name
        assert infos[0].qos_profile.reliability == spec.qos.reliability, topic
        assert infos[0].qos_profile.durability == spec.qos.durability, topic
    assert iface.TOPICS[iface.CLOCK_TOPIC].qos.reliability == ros.Reliability.BEST_EFFORT
    assert iface.TOPICS[iface.IMU_TOPIC].qos.reliability == ros.Reliability.BEST_EFFORT
    spec = iface.TOPICS[iface.WHEEL_EFFORT_COMMAND_TOPIC]
    infos = [i for i in node.get_subscriptions_info_by_topic(spec.name) if i.node_name == NODE]
    assert len(infos) == 1 and infos[0].topic_type == "std_msgs/msg/Float64MultiArray"
    assert infos[0].qos_profile.reliability == ros.Reliability.RELIABLE
    services = dict(node.get_service_names_and_types())
    assert services[iface.SIM_RESET_SERVICE] == ["std_srvs/srv/Trigger"]
    assert services[iface.SIM_PAUSE_SERVICE] == ["std_srvs/srv/SetBool"]


def _oracle(steps, seed):
    """The readings after 0..steps steps of the flat task with TORQUES_NM, and the final results, offline."""
    from rover_traction.simulation import Randomisation, RoverSimulator, SensorParams, make_task

    sim = RoverSimulator(make_task("flat"), n_trials=1, seed=seed, control_rate_hz=100.0, sensors=SensorParams(),
                         randomisation=Randomisation(mu_rel_sd=0.0, start_sd_m=0.0, motor_rel_sd=0.0,
                                                     sensor_noise=True), hold_start=True)
    readings = []
    for k in range(steps + 1):
        sim.sample_tachometers()
        readings.append(sim.readings())
        if k < steps:
            sim.advance(np.array(TORQUES_NM))
    return readings, sim.results()


# ---------------------------------------------------------------------------------------------------- tests
def test_lockstep_equals_offline_simulator_topics_services_and_sigint(ros, client, start_sim):
    iface = ros.iface
    dt = 0.01
    seed = 3
    process = start_sim("-p", "scenario:=flat", "-p", "lockstep:=true", "-p", "start_paused:=true",
                        "-p", "lockstep_timeout_s:=30.0", "-p", f"seed:={seed}")
    client.wait_connected(process)
    status = client.wait_status(process, ros.DiagnosticStatus.OK, paused="true", steps="0")
    assert values(status)["mode"] == "lockstep" and values(status)["scenario"] == "flat"
    assert list(values(status))[:len(iface.SIM_DIAGNOSTIC_KEYS)] == list(iface.SIM_DIAGNOSTIC_KEYS)
    _check_endpoints(ros, client)
    assert client.received[iface.JOINT_STATES_TOPIC] == [], "a paused simulator published a sample"

    # Resume: the node publishes sample 0, the test answers every sample, the node steps on each answer.
    client.answering = True
    assert client.call_service(iface.SIM_PAUSE_SERVICE, data=False).success
    joints = client.received[iface.JOINT_STATES_TOPIC]
    assert client.spin_until(lambda: len(joints) >= 60, 3 * REPLY_TIMEOUT_S, process), (
        f"{len(joints)} samples only\n{process.log()}")
    reply = client.call_service(iface.SIM_PAUSE_SERVICE, data=True)
    assert reply.success and "paused" in reply.message
    client.answering = False
    n_status = len(client.statuses)
    status = client.wait_status(process, paused="true", after=n_status)
    steps = int(values(status)["steps"])
    assert client.spin_until(lambda: len(joints) == steps + 1, REPLY_TIMEOUT_S, process)
    client.spin_for(0.3)
    # Paused: nothing more is published, /clock stands still.
    assert len(joints) == steps + 1, "samples published while paused"
    assert values(status)["lockstep_timeouts"] == "0"   # every step used the test's answer
    assert values(status)["watchdog"] == "ok"

    # Every sample equals the offline simulator's after the same number of steps with the same torques.
    readings, results = _oracle(steps, seed)
    stamps = [stamp_s(ros, m) for m in joints]
    assert_allclose(stamps, dt * np.arange(steps + 1), atol=1e-9)
    for k, msg in enumerate(joints):
        assert list(msg.name) == list(iface.WHEEL_JOINTS + iface.SUSPENSION_JOINTS)
        rd = readings[k]
        assert_allclose(msg.position[:6], rd.wheel_positions_rad[0], **EXACT)
        assert_allclose(msg.velocity[:6], rd.wheel_speeds_rad_s[0], **EXACT)        # tachometers
        assert_allclose(msg.effort[:6], rd.wheel_efforts_nm[0], **EXACT)            # output torques
        assert_allclose(msg.position[6:], rd.suspension_angles_rad[0], **EXACT)     # potentiometers
    assert float(values(status)["distance_m"]) == pytest.approx(float(results.distance_m[0]), abs=1e-12)
    assert float(values(status)["energy_j"]) == pytest.approx(float(results.energy_j[0]), abs=1e-12)
    assert readings[-1].distance_m[0] > 1e-4, "the test torques did not move the rover"
    # The motors drive on balance (near the speed limit some wheels brake against the others, so not every wheel).
    assert np.mean([sum(m.effort[:6]) for m in joints]) > 0.0

    poses = client.received[iface.GROUND_TRUTH_POSE_TOPIC]
    assert len(poses) == steps + 1
    for msg in poses:
        k = round(stamp_s(ros, msg) / dt)
        position, quaternion = ros.conv.pose_stamped_to_arrays(msg, frame_id=iface.MAP_FRAME)
        assert_allclose(position, readings[k].body_position_m[0], **EXACT)
        assert_allclose(quaternion, readings[k].body_quaternion_xyzw[0], atol=1e-12)
    odometry = client.received[iface.ODOM_TOPIC]
    assert len(odometry) == steps + 1
    for msg in odometry:
        k = round(stamp_s(ros, msg) / dt)
        assert msg.header.frame_id == iface.ODOM_FRAME and msg.child_frame_id == iface.BASE_FRAME
        position, quaternion, linear, angular = ros.conv.odometry_to_arrays(msg)
        assert_allclose(position, readings[k].odometry_position_m[0], **EXACT)
        assert_allclose(quaternion, [0.0, 0.0, 0.0, 1.0], atol=1e-15)               # heading 0 along x
        assert_allclose(linear, [readings[k].odometry_speed_m_s[0], 0.0, 0.0], **EXACT)
    # At the start odom coincides with map: the odometry starts at the true pose.
    assert_allclose(odometry[0].pose.pose.position.x, poses[0].pose.position.x, **EXACT)
    imu = client.received[iface.IMU_TOPIC]
    assert imu, "no /imu message"
    for msg in imu:
        k = round(stamp_s(ros, msg) / dt)
        assert msg.header.frame_id == iface.BASE_FRAME
        assert msg.orientation_covariance[0] == -1.0 and msg.angular_velocity_covariance[0] == -1.0
        assert_allclose(ros.conv.imu_to_acceleration(msg), readings[k].acceleration_m_s2[0], **EXACT)
    clock = [ros.conv.seconds_from_stamp(m.clock) for m in client.received[iface.CLOCK_TOPIC]]
    assert len(clock) >= 2 and np.all(np.diff(clock) > 0), "/clock did not advance"
    assert clock[-1] == pytest.approx(stamps[-1], abs=1e-9)

    # Refused commands: counted, reported as ERROR, never applied (in lockstep the node would step on them).
    assert client.call_service(iface.SIM_PAUSE_SERVICE, data=False).success
    status = client.wait_status(process, paused="false", after=len(client.statuses))
    client.spin_for(0.3)
    steps_before = len(joints)
    n_status = len(client.statuses)
    client.send([math.nan, 0.1, 0.1, 0.1, 0.1, 0.1])
    client.spin_for(0.2)
    client.send([0.1] * 5)
    status = client.wait_status(process, ros.DiagnosticStatus.ERROR, after=n_status, invalid_commands="2")
    assert "invalid torque command" in status.message
    status = client.wait_status(process, ros.DiagnosticStatus.OK, after=len(client.statuses),
                                invalid_commands="2")
    assert len(joints) == steps_before, "an invalid command was applied"
    assert "refused torque command" in process.log()
    client.send(TORQUES_NM)
    assert client.spin_until(lambda: len(joints) == steps_before + 1, REPLY_TIMEOUT_S, process)

    # Reset: the trial restarts at rest, trial time 0; /clock keeps increasing by one period.
    last_stamp = stamp_s(ros, joints[-1])
    n_status = len(client.statuses)
    reply = client.call_service(iface.SIM_RESET_SERVICE)
    assert reply.success, reply.message
    assert client.spin_until(lambda: len(joints) == steps_before + 2, REPLY_TIMEOUT_S, process)
    assert stamp_s(ros, joints[-1]) == pytest.approx(last_stamp + dt, abs=1e-9)
    assert_allclose(joints[-1].position[:6], 0.0, atol=0.0)
    assert_allclose(joints[-1].velocity[:6], readings[0].wheel_speeds_rad_s[0], **EXACT)
    assert_allclose(client.received[iface.GROUND_TRUTH_POSE_TOPIC][-1].pose.position.x,
                    readings[0].body_position_m[0, 0], **EXACT)
    status = client.wait_status(process, after=n_status, resets="1", steps="0", time_s="0.0")
    assert float(values(status)["clock_s"]) == pytest.approx(last_stamp + dt, abs=1e-9)

    stop(process, signal.SIGINT)
    log = process.log()
    for words in ("simulating scenario 'flat'", "lockstep", "mu_s 0.600", "trial restarted"):
        assert words in log, f"{words!r} not in the log:\n{log}"


def test_real_time_watchdog_parameters_and_sigterm(ros, client, start_sim):
    iface = ros.iface
    from rover_model.motor import FSRL_MOTORS

    rate_hz, timeout_s = 50.0, 0.1
    dt = 1.0 / rate_hz
    process = start_sim("-p", "scenario:=flat", "-p", f"control_rate_hz:={rate_hz}", "-p", f"tach_rate_hz:={rate_hz}",
                        "-p", "tach_noise_sd_rad_s:=0.0", "-p", "tach_resolution_rad_s:=0.0")
    client.wait_connected(process)
    client.wait_status(process, ros.DiagnosticStatus.WARN, watchdog="no_command", mode="real_time")

    # The test answers each sample: the watchdog is OK and the motors drive.
    client.answering = True
    client.wait_status(process, ros.DiagnosticStatus.OK, after=len(client.statuses), watchdog="ok")
    joints = client.received[iface.JOINT_STATES_TOPIC]
    assert client.spin_until(lambda: len(joints) >= 60, REPLY_TIMEOUT_S, process)
    client.answering = False
    last_answered_s = client.answered_stamps[-1]

    # It stops answering: after command_timeout_s of simulated time the watchdog holds zero torques.
    status = client.wait_status(process, ros.DiagnosticStatus.WARN, after=len(client.statuses),
                                watchdog="stale")
    assert float(values(status)["command_age_s"]) > timeout_s
    assert "commands stale" in status.message

    # With exact tachometers (no noise, no quantisation, sampled every period), a sample's effort is the output
    # torque over the period that started at the previous sample: motor torque minus the drive train's friction
    # at the previous sample's wheel speed.  Zero motor torque leaves the friction alone.
    visc = np.array([m.viscous_friction_nm_s_per_rad for m in FSRL_MOTORS])
    coulomb = np.array([m.coulomb_friction_nm for m in FSRL_MOTORS])

    def motor_torques(earlier, later):
        speed = np.array(earlier.velocity[:6])
        friction = visc * speed + np.where(np.abs(speed) > 1e-6, coulomb * np.sign(speed), 0.0)
        return np.array(later.effort[:6]) + friction

    def pairs(t_min_s, t_max_s=math.inf):
        return [(a, b) for a, b in zip(joints, joints[1:])
                if t_min_s < stamp_s(ros, b) < t_max_s and abs(stamp_s(ros, b) - stamp_s(ros, a) - dt) < 1e-9]

    # The last command reached the node within a few periods of the sample it answered.
    stale_from_s = last_answered_s + timeout_s + 5 * dt
    assert client.spin_until(lambda: len(pairs(stale_from_s)) >= 10, REPLY_TIMEOUT_S, process)
    for a, b in pairs(stale_from_s):
        assert_allclose(motor_torques(a, b), 0.0, atol=1e-12, err_msg=f"sample at {stamp_s(ros, b)} s")
    driving = pairs(last_answered_s - 0.4, last_answered_s)
    assert driving
    # While driving, every motor adds torque (none at or above the rated speed, where the supply's envelope is 0).
    added = np.array([motor_torques(a, b) for a, b in driving])
    assert np.all(added >= -1e-12) and np.all(added.max(axis=0) > 0.05), added
    assert "watchdog: no valid command" in process.log()
    assert float(values(status)["real_time_factor"]) > 0.0

    # Parameters: invalid values are refused with a reason and change nothing.
    for name, value, words in [("real_time_factor", 0.0, ["real_time_factor"]),
                               ("scenario", "moon", ["moon", "flat", "step_then_slope"]),
                               ("mu_static", 0.3, ["mu_dynamic", "mu_static"]),
                               ("on_finish", "explode", ["hold", "reset"]),
                               ("start_paused", True, ["read-only"])]:
        result = client.set_parameter(name, value)
        assert not result.successful, f"{name}={value!r} was accepted"
        assert all(w in result.reason for w in words), f"{name}={value!r}: reason {result.reason!r}"
    assert client.get_parameters("real_time_factor", "scenario", "mu_static", "on_finish", "start_paused") == [
        1.0, "flat", 0.0, "hold", False]
    # A model parameter restarts the trial on the new model; a pacing parameter applies at once.
    n_status = len(client.statuses)
    assert client.set_parameter("mu_static", 0.7).successful
    status = client.wait_status(process, after=n_status, resets="1", mu_static="0.7")
    assert values(status)["mu_dynamic"] == "0.5"
    assert client.set_parameter("real_time_factor", 2.0).successful
    assert client.get_parameters("real_time_factor") == [2.0]

    stop(process, signal.SIGTERM)


def test_invalid_start_value_stops_with_reason(start_sim):
    process = start_sim("-p", "scenario:=moon")
    assert_refused_at_start(process, START_TIMEOUT_S, "scenario must be one of", "moon")


def test_config_file_lists_every_parameter_at_its_default(ros, repo_root):
    config = yaml.safe_load((repo_root / PACKAGE / "config" / "sim.yaml").read_text())
    listed = config[NODE]["ros__parameters"]
    defaults = dict(ros.sim.PARAMETER_DEFAULTS)
    assert listed == defaults
    assert all(type(listed[k]) is type(v) for k, v in defaults.items())
    for spec in ros.sim.PARAMETERS:
        descriptor = spec.descriptor()
        assert descriptor.description
        if isinstance(spec.default, float) and spec.range is not None:
            (r,) = descriptor.floating_point_range
            assert r.from_value <= spec.default <= r.to_value


def test_watchdog_and_pacing_logic(ros):
    watchdog = ros.sim.CommandWatchdog(0.1)
    assert watchdog.state(0.0) == "no_command" and watchdog.age_s(0.0) == math.inf
    assert_allclose(watchdog.torques_nm(0.0), np.zeros(6), atol=0.0)
    watchdog.accept(np.array(TORQUES_NM), 1.0)
    dt = 0.01
    for k in range(12):   # stamps are sums of periods: 1.0 + k dt
        now = 1.0 + k * dt
        expected = "ok" if k <= 10 else "stale"
        assert watchdog.state(now) == expected, k
        assert_allclose(watchdog.torques_nm(now), TORQUES_NM if expected == "ok" else np.zeros(6), atol=0.0)
    watchdog.accept(np.zeros(6), 2.0)
    watchdog.expire()
    assert watchdog.state(2.0) == "stale" and watchdog.expired
    watchdog.reset()
    assert watchdog.state(2.0) == "no_command"

    meter = ros.sim.PacingMeter()
    meter.start(0.0, 0.01)
    assert [meter.tick(t) for t in (0.0101, 0.0202, 0.0551, 0.0601)] == [0, 0, 2, 0]
    assert meter.missed_periods == 2 and meter.late_steps == 1


def test_outcome_is_held_or_restarts_the_trial(ros, client, start_sim):
    iface = ros.iface
    # No commands: the rover stays at rest and stalls after the task's stall_time_s (8 s) of simulated time.
    process = start_sim("-p", "scenario:=flat", "-p", "control_rate_hz:=10.0", "-p", "real_time_factor:=20.0")
    client.wait_connected(process)
    status = client.wait_status(process, ros.DiagnosticStatus.OK, outcome="STALLED")
    assert float(values(status)["time_s"]) == pytest.approx(8.0, abs=1e-9)
    assert float(values(status)["distance_m"]) == 0.0
    assert "trial ended STALLED" in status.message
    # on_finish=hold: no more steps, no more samples.
    joints = client.received[iface.JOINT_STATES_TOPIC]
    client.spin_for(0.3)
    held = len(joints)
    client.spin_for(0.5)
    assert len(joints) == held
    status = client.wait_status(process, after=len(client.statuses), outcome="STALLED")
    assert values(status)["steps"] == "80" and values(status)["resets"] == "0"
    assert "trial ended: STALLED at 8.00 s" in process.log()

    # on_finish=reset (set at run time): the held trial restarts at once, and again when it stalls again.
    assert client.set_parameter("on_finish", "reset").successful
    client.wait_status(process, after=len(client.statuses), resets="2")
    assert len(joints) > held
    stop(process, signal.SIGINT)


def test_clock_period_thins_clock_but_not_the_samples(ros, client, start_sim):
    """With clock_period_s = 0.05 at 100 Hz, /clock goes out every fifth step; every step still has its sample,
    stamped exactly."""
    iface = ros.iface
    process = start_sim("-p", "scenario:=flat", "-p", "lockstep:=true", "-p", "start_paused:=true",
                        "-p", "lockstep_timeout_s:=30.0", "-p", "clock_period_s:=0.05")
    client.wait_connected(process)
    client.wait_status(process, ros.DiagnosticStatus.OK, paused="true", steps="0")
    client.answering = True
    assert client.call_service(iface.SIM_PAUSE_SERVICE, data=False).success
    joints = client.received[iface.JOINT_STATES_TOPIC]
    assert client.spin_until(lambda: len(joints) >= 51, 3 * REPLY_TIMEOUT_S, process), process.log()
    client.answering = False
    stamps = [ros.conv.seconds_from_stamp(m.header.stamp) for m in joints[:51]]
    assert_allclose(np.diff(stamps), 0.01, atol=1e-9)
    clock = [ros.conv.seconds_from_stamp(m.clock) for m in client.received[iface.CLOCK_TOPIC]]
    clock = [c for c in clock if c <= stamps[-1] + 1e-9]
    # /clock is best effort: allow a lost message, but never one closer than the period to the previous.
    assert 9 <= len(clock) <= 11, clock
    assert np.all(np.diff(clock) >= 0.05 - 1e-9), clock
    assert_allclose(np.asarray(clock) / 0.05, np.round(np.asarray(clock) / 0.05), atol=1e-6)
