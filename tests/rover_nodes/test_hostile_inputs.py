"""Hostile input to the running nodes (real processes over DDS): the faults issue 13 found, one by one, then a fuzz.

The test is the simulator: it publishes ``/clock``, ``/terrain``, ``/odom``, ``/joint_states`` and ``/imu`` at 50 Hz
to the traction controller and both estimators (on sim time), and records what they publish.  Into that stream it
puts what crashed or fooled the nodes before the input gate (:mod:`rover_msgs_py.inputs`): a negative ``/clock``,
malformed ``/terrain`` and ``/joint_states``, absurd but finite values (1e308), stamps of -5 s and 2**31 - 1 s, then
generated hostile messages interleaved with valid ones, and the simulator's death (nothing published).  Every node
must stay alive, count each refusal per topic and reason, never publish a non-finite value or a refused stamp,
report a dead input within about 1 s and recover by itself.
"""

import math
import time

import numpy as np
import pytest
from ros_helpers import GraphClient, ros_modules, values

pytestmark = pytest.mark.ros

START_TIMEOUT_S = 30.0
PERIOD_S = 0.02
NODES = ("traction_controller", "posture_estimator", "force_estimator")
FUZZ_PER_TOPIC = 2000
QUEUE_DEPTH = 20000
#: Start-up QoS overrides of the nodes under fuzz: every input reliable and deep (no message lost in a burst).
QUEUE_OVERRIDES = tuple(arg for topic in ("/joint_states", "/odom", "/imu", "/cmd_vel") for arg in (
    "-p", f"qos_overrides.{topic}.subscription.depth:={QUEUE_DEPTH}",
    "-p", f"qos_overrides.{topic}.subscription.reliability:=reliable"))


@pytest.fixture(scope="module")
def ros():
    from rover_model import terrain
    from rover_model.body_pose import solve_posture_at_body
    from rover_model.geometry import preset
    from rover_msgs_py import inputs

    return ros_modules(terrain=terrain, preset=preset, solve=solve_posture_at_body, inputs=inputs)


class Feeder(GraphClient):
    """The simulator's side of the graph: a 50 Hz stream of valid inputs; every output and status recorded."""

    def __init__(self, domain_id, ros):
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        super().__init__(domain_id, "hostile_feeder")
        self.ros = ros
        iface, conv = ros.iface, ros.conv
        # Reliable and deep on both sides (the nodes get QUEUE_OVERRIDES): the fuzz must lose no message, so that
        # every hostile one can be found counted.
        deep = QoSProfile(depth=QUEUE_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        self.pubs = {t: self.node.create_publisher(iface.TOPICS[t].msg_type, t,
                                                   iface.TOPICS[t].qos if t in (iface.CLOCK_TOPIC, iface.TERRAIN_TOPIC)
                                                   else deep)
                     for t in (iface.CLOCK_TOPIC, iface.TERRAIN_TOPIC, iface.ODOM_TOPIC, iface.JOINT_STATES_TOPIC,
                               iface.IMU_TOPIC, iface.CMD_VEL_TOPIC)}
        self.outputs = {t: [] for t in (iface.POSTURE_TOPIC, iface.WHEEL_EFFORT_COMMAND_TOPIC,
                                        *iface.WHEEL_CONTACT_TOPICS, iface.WHEEL_SLIP_TOPIC)}
        for topic, received in self.outputs.items():
            self.node.create_subscription(iface.TOPICS[topic].msg_type, topic,
                                          lambda m, r=received: r.append((time.monotonic(), m)),
                                          iface.TOPICS[topic].qos)
        self.status = {}     # node -> (monotonic time, level, message, values) of its newest main status
        self.node.create_subscription(ros.DiagnosticArray, iface.DIAGNOSTICS_TOPIC, self._on_diagnostics,
                                      iface.TOPICS[iface.DIAGNOSTICS_TOPIC].qos)
        self.terrain = ros.terrain.flat(2.0, 2.0, spacing_m=0.05)
        self.pubs[iface.TERRAIN_TOPIC].publish(conv.terrain_to_pointcloud(self.terrain, 0.0))
        self.t_s = 100.0
        self.feeding = True
        self.node.create_timer(PERIOD_S, self._tick)

    def _on_diagnostics(self, msg):
        for s in msg.status:
            node, _, part = s.name.partition(": ")
            if part in ("traction controller", "posture", "rover"):
                self.status[node] = (time.monotonic(), s.level, s.message, values(s))

    def valid(self, topic, t_s=None):
        """A valid message of ``topic`` at time ``t_s`` (default now) of the rover at rest on the flat map."""
        iface, conv = self.ros.iface, self.ros.conv
        t_s = self.t_s if t_s is None else t_s
        if topic == iface.CLOCK_TOPIC:
            return conv.clock_message(t_s)
        if topic == iface.ODOM_TOPIC:
            return conv.odometry_message([1.0, 1.0, 0.0], [0, 0, 0, 1], [0, 0, 0], [0, 0, 0], t_s)
        if topic == iface.JOINT_STATES_TOPIC:
            return conv.rover_joint_state(np.zeros(6), np.full(6, 0.1), np.full(6, 0.05), np.zeros(4), t_s)
        if topic == iface.IMU_TOPIC:
            return conv.imu_message([0.0, 0.0, 9.80665], t_s)
        if topic == iface.CMD_VEL_TOPIC:
            return conv.velocity_to_twist(0.02, 0.0)
        raise KeyError(topic)

    def _tick(self):
        if not self.feeding:
            return
        self.t_s += PERIOD_S
        for topic in (self.ros.iface.CLOCK_TOPIC, self.ros.iface.ODOM_TOPIC, self.ros.iface.JOINT_STATES_TOPIC,
                      self.ros.iface.IMU_TOPIC):
            self.pubs[topic].publish(self.valid(topic))

    def level(self, node):
        entry = self.status.get(node)
        return None if entry is None else self.ros.conv.level_name(entry[1])

    def value(self, node, key):
        entry = self.status.get(node)
        return None if entry is None else entry[3].get(key)

    def fresh(self, since):
        """Whether every node sent a status after ``since`` (monotonic) and the estimates flow again."""
        return all(node in self.status and self.status[node][0] > since for node in NODES)

    def healthy(self):
        return (self.level("traction_controller") == "OK" and self.level("force_estimator") == "OK"
                and self.value("posture_estimator", "posture_status") == "ok"
                and self.level("posture_estimator") in ("OK", "WARN"))

    def outputs_after(self, topic, since):
        return [m for t, m in self.outputs[topic] if t > since]


@pytest.fixture
def stack(ros, graph_client, installed):
    feeder = graph_client(Feeder, ros)
    common = ("--ros-args", "-p", "use_sim_time:=true", "-p", "diagnostics_period_s:=0.2", *QUEUE_OVERRIDES)
    processes = {
        "traction_controller": installed.run("rover_nodes", "traction_controller", *common, "-p",
                                             "joint_states_timeout_s:=0.5"),
        "posture_estimator": installed.run("rover_nodes", "posture_estimator", *common, "-p", "contact_model:=plane",
                                           "-p", "odom_timeout_s:=0.5"),
        "force_estimator": installed.run("rover_nodes", "force_estimator", *common, "-p", "contact_model:=plane",
                                         "-p", "input_timeout_s:=0.5"),
    }
    feeder.processes = processes
    assert feeder.spin_until(feeder.healthy, START_TIMEOUT_S), _report(feeder)
    return feeder


def _report(feeder):
    return (f"statuses: { {n: (feeder.level(n), s[2]) for n, s in feeder.status.items()} }\n"
            + "\n".join(f"--- {n} (exit {p.poll()})\n{p.log()[-3000:]}" for n, p in feeder.processes.items()))


def _alive(feeder):
    dead = [n for n, p in feeder.processes.items() if p.poll() is not None]
    assert not dead, f"{dead} died\n{_report(feeder)}"


def _output_stamps_sound(feeder, ros, hostile_stamps_s=()):
    """No output of the nodes carries a non-finite value, a negative stamp or one of ``hostile_stamps_s``."""
    iface = ros.iface
    for topic, received in feeder.outputs.items():
        for _, msg in received:
            header = getattr(msg, "header", None)
            if header is not None:
                stamp_s = ros.conv.seconds_from_stamp(header.stamp)
                assert 0.0 <= stamp_s <= feeder.t_s + 1.0 and stamp_s not in hostile_stamps_s, (topic, stamp_s)
            if topic == iface.POSTURE_TOPIC:
                p = msg.pose.position
                numbers = [p.x, p.y, p.z]
            elif hasattr(msg, "wrench"):
                f = msg.wrench.force
                numbers = [f.x, f.y, f.z, msg.wrench.torque.y]
            else:
                numbers = list(msg.data)
            assert all(math.isfinite(x) for x in numbers), (topic, numbers)


def test_known_faults_are_refused_counted_and_survived(ros, stack):
    feeder, iface, conv = stack, ros.iface, ros.conv
    from rosgraph_msgs.msg import Clock

    # A negative /clock stopped the controller and both estimators (rclpy's time source raised).
    negative = Clock()
    negative.clock.sec = -5
    for _ in range(3):
        feeder.pubs[iface.CLOCK_TOPIC].publish(negative)
        feeder.spin_for(0.05)
    assert feeder.spin_until(lambda: all((feeder.value(n, "rejected:/clock:stamp_negative") or "0") != "0"
                                         for n in NODES), 5.0), _report(feeder)
    _alive(feeder)

    # Stamps of -5 s and 2**31 - 1 s passed into /wheel_contacts and /posture.
    for sec in (-5, 2**31 - 1):
        for topic in (iface.JOINT_STATES_TOPIC, iface.ODOM_TOPIC):
            msg = feeder.valid(topic)
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, 0
            feeder.pubs[topic].publish(msg)
    feeder.spin_for(0.5)
    for node, key in (("force_estimator", "rejected:/joint_states:stamp_negative"),
                      ("force_estimator", "rejected:/joint_states:stamp_future"),
                      ("posture_estimator", "rejected:/odom:stamp_negative"),
                      ("posture_estimator", "rejected:/odom:stamp_future"),
                      ("traction_controller", "rejected:/joint_states:stamp_future")):
        assert feeder.spin_until(lambda: (feeder.value(node, key) or "0") != "0", 3.0), (node, key, _report(feeder))

    # Absurd but finite: a 1e308 /cmd_vel made the desired speeds inf; a 1e308 effort made energy_j inf for good;
    # a 1e308 IMU reading was accepted.
    feeder.pubs[iface.CMD_VEL_TOPIC].publish(conv.velocity_to_twist(1e308, 0.0))
    feeder.pubs[iface.CMD_VEL_TOPIC].publish(conv.velocity_to_twist(1e6, 0.0))
    effort = feeder.valid(iface.JOINT_STATES_TOPIC)
    effort.effort = [1e308] * 6 + [math.nan] * 4
    feeder.pubs[iface.JOINT_STATES_TOPIC].publish(effort)
    feeder.pubs[iface.IMU_TOPIC].publish(conv.imu_message([0.0, 0.0, 1e308], feeder.t_s))
    for node, key, n in (("traction_controller", "rejected:/cmd_vel:implausible", "2"),
                         ("force_estimator", "rejected:/joint_states:implausible", "1"),
                         ("posture_estimator", "rejected:/imu:implausible", "1")):
        assert feeder.spin_until(lambda: feeder.value(node, key) == n, 3.0), (node, key, _report(feeder))
    assert math.isfinite(float(feeder.value("traction_controller", "desired_right_rad_s")))

    # A malformed /terrain dropped the terrain for good; a malformed /joint_states between an estimate and the
    # status timer crashed the force estimator.
    bad_terrain = conv.terrain_to_pointcloud(feeder.terrain, 0.0)
    bad_terrain.height = 1
    feeder.pubs[iface.TERRAIN_TOPIC].publish(bad_terrain)
    broken = feeder.valid(iface.JOINT_STATES_TOPIC)
    broken.name = broken.name[1:]
    for _ in range(20):
        feeder.pubs[iface.JOINT_STATES_TOPIC].publish(broken)
        feeder.spin_for(0.03)
    assert feeder.spin_until(lambda: feeder.value("force_estimator", "rejected:/terrain:malformed") == "1", 3.0)
    _alive(feeder)
    since = time.monotonic()
    assert feeder.spin_until(lambda: feeder.healthy() and feeder.fresh(since), 3.0), _report(feeder)
    assert feeder.outputs_after(iface.WHEEL_CONTACT_TOPICS[0], since), "no estimate after a malformed terrain"
    assert math.isfinite(float(feeder.value("force_estimator", "energy_j")))
    _output_stamps_sound(feeder, ros, (2**31 - 1,))
    _alive(feeder)


def test_a_dead_simulator_is_reported_within_a_second_and_recovery_is_by_itself(ros, stack):
    feeder, iface = stack, ros.iface
    feeder.feeding = False                     # the simulator dies: no /clock, no sample
    stopped = time.monotonic()

    def reported():
        return (feeder.level("traction_controller") == "ERROR" and feeder.level("force_estimator") in ("ERROR", "STALE")
                and feeder.level("posture_estimator") in ("ERROR", "STALE"))
    assert feeder.spin_until(reported, 3.0), _report(feeder)
    # Within about 1 s of the last message (timeouts 0.5 s, statuses every 0.2 s; the clock watch 1 s).
    assert time.monotonic() - stopped < 1.6, _report(feeder)
    assert feeder.spin_until(lambda: "stopped" in feeder.status["force_estimator"][2], 3.0), _report(feeder)
    commands = feeder.outputs_after(iface.WHEEL_EFFORT_COMMAND_TOPIC, stopped)
    assert commands and list(commands[-1].data) == [0.0] * 6, "the controller did not command zero torque"
    _alive(feeder)
    feeder.feeding = True
    restarted = time.monotonic()
    assert feeder.spin_until(lambda: feeder.healthy() and feeder.fresh(restarted + 0.3), 5.0), _report(feeder)
    _alive(feeder)


def test_fuzz_every_input_topic(ros, stack):
    """Per input topic, FUZZ_PER_TOPIC generated hostile messages interleaved with valid ones: no node dies, every
    hostile message is counted as refused, no output carries a non-finite value or a refused stamp, and the loop
    is back to normal within 1 s of the last one."""
    feeder, iface = stack, ros.iface
    rng = np.random.default_rng(13)
    hostile_values = np.array([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e12])
    expected = {}

    def hostile(topic, k):
        msg = feeder.valid(topic)
        kind = k % 4
        if topic == iface.CMD_VEL_TOPIC:
            msg.linear.x = float(rng.choice(hostile_values))
            return msg, [("traction_controller", "implausible" if math.isfinite(msg.linear.x) else "malformed")]
        if kind == 0:       # a stamp far ahead
            msg.header.stamp.sec = int(rng.integers(int(feeder.t_s) + 1000, 2**31 - 1))
            reason = "stamp_future"
        elif kind == 1:     # negative
            msg.header.stamp.sec = -int(rng.integers(1, 2**31 - 1))
            reason = "stamp_negative"
        elif kind == 2:     # an absurd or non-finite value
            value = float(rng.choice(hostile_values))
            if topic == iface.JOINT_STATES_TOPIC:
                msg.velocity = [value] * 6 + [math.nan] * 4
            elif topic == iface.IMU_TOPIC:
                msg.linear_acceleration.z = value
            else:
                msg.pose.pose.position.x = value
            reason = "implausible" if math.isfinite(value) else "malformed"
        else:               # a wrong frame
            msg.header.frame_id = "elsewhere"
            if topic == iface.JOINT_STATES_TOPIC:   # no frame on joint states: drop a joint instead
                msg.name = msg.name[1:]
                reason = "malformed"
            else:
                reason = "frame"
        readers = {iface.JOINT_STATES_TOPIC: ("traction_controller", "force_estimator", "posture_estimator"),
                   iface.ODOM_TOPIC: ("posture_estimator",), iface.IMU_TOPIC: ("posture_estimator",)}[topic]
        # The posture estimator reads only the suspension of a joint state: a bad wheel value is not its business.
        return msg, [(n, reason) for n in readers if not (n == "posture_estimator" and kind >= 2
                                                          and topic == iface.JOINT_STATES_TOPIC)]

    topics = (iface.JOINT_STATES_TOPIC, iface.ODOM_TOPIC, iface.IMU_TOPIC, iface.CMD_VEL_TOPIC)
    before = {n: {k: v for k, v in feeder.status[n][3].items() if k.startswith("rejected:")} for n in NODES}
    for k in range(FUZZ_PER_TOPIC):
        for topic in topics:
            msg, refusals = hostile(topic, k)
            feeder.pubs[topic].publish(msg)
            for node, reason in refusals:
                key = (node, f"rejected:{topic}:{reason}")
                expected[key] = expected.get(key, 0) + 1
        if k % 20 == 0:
            feeder.spin_for(0.005)          # valid messages interleaved (the feeder's 50 Hz stream)

    def counted():
        return all(int(feeder.value(node, key) or 0) - int(before[node].get(key, 0)) == n
                   for (node, key), n in expected.items())
    assert feeder.spin_until(counted, 15.0), (
        {k: (n, feeder.value(k[0], k[1])) for k, n in expected.items()}, _report(feeder))
    _alive(feeder)
    # Back to normal within 1 s of the last hostile message handled (statuses every 0.2 s: 1.2 s to see it).
    handled = time.monotonic()
    assert feeder.spin_until(lambda: feeder.healthy() and feeder.fresh(handled), 1.2), _report(feeder)
    _output_stamps_sound(feeder, ros)


@pytest.mark.parametrize("change", ["stops", "jumps back", "jumps forward"])
def test_clock_faults_are_reported_and_recovered_from(ros, stack, change):
    feeder, iface = stack, ros.iface
    if change == "stops":        # samples go on, /clock does not: STALE on the steady clock
        clock_pub = feeder.pubs.pop(iface.CLOCK_TOPIC)
        feeder.pubs[iface.CLOCK_TOPIC] = type("Muted", (), {"publish": lambda self, msg: None})()
        expected, words = ("STALE",), "stopped"
    else:
        feeder.t_s += -50.0 if change == "jumps back" else 100.0
        expected, words = ("ERROR", "STALE"), change.split()[1]
    changed = time.monotonic()
    for node in ("posture_estimator", "force_estimator", "traction_controller"):
        assert feeder.spin_until(lambda: feeder.level(node) in expected and words in feeder.status[node][2]
                                 and feeder.status[node][0] > changed, 3.0), (node, _report(feeder))
    assert time.monotonic() - changed < 2.5
    if change == "stops":
        feeder.pubs[iface.CLOCK_TOPIC] = clock_pub
    recovered = time.monotonic()
    assert feeder.spin_until(lambda: feeder.healthy() and feeder.fresh(recovered), 5.0), _report(feeder)
    since = time.monotonic()
    assert feeder.spin_until(lambda: feeder.outputs_after(iface.WHEEL_CONTACT_TOPICS[0], since)
                             and feeder.outputs_after(iface.POSTURE_TOPIC, since), 3.0), "estimates did not resume"
    _alive(feeder)
