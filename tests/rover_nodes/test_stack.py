"""The whole node suite as real processes: the stack's closed loop, the graph, a controller switch, the watchdog.

Every node is the colcon-installed executable, found through the ament index as ``ros2 run`` finds it
(``. ros_ws/install/setup.bash``, then ``<prefix>/lib/<package>/<executable>``). The test talks to the graph
through an rclpy node of its own context using standard message and service types only. Every wait is bounded.
"""

import json
import signal
import subprocess
import time

import pytest
from ros_helpers import GraphClient, values

pytestmark = pytest.mark.ros

START_TIMEOUT_S = 30.0
REPLY_TIMEOUT_S = 10.0


@pytest.fixture
def run(installed):
    """``run(package, executable, *args) -> Popen`` of an installed executable; all killed at teardown."""
    return installed.run


class Client(GraphClient):
    """Test client: the newest status of every node, the torque commands, the topic graph, parameter services."""

    def __init__(self, domain_id):
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Float64MultiArray

        from rover_msgs_py import interface

        super().__init__(domain_id, "stack_test_client", reply_timeout_s=REPLY_TIMEOUT_S)
        self.iface = interface
        self.status = {}
        self.commands = []
        self.node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS_TOPIC, self._on_all_diagnostics,
                                      interface.RELIABLE_QOS)
        self.node.create_subscription(Float64MultiArray, interface.WHEEL_EFFORT_COMMAND_TOPIC,
                                      lambda m: self.commands.append((time.monotonic(), list(m.data))),
                                      interface.COMMAND_QOS)

    def _on_all_diagnostics(self, msg):
        for s in msg.status:
            self.status[s.name] = (s.level, s.message, values(s))

    def values(self, suffix):
        for name, (_, _, status_values) in self.status.items():
            if name.endswith(suffix):
                return status_values
        return {}


@pytest.fixture
def client(graph_client):
    return graph_client(Client)


def test_the_stack_climbs_the_default_scenario_in_lockstep(run, tmp_path):
    from rover_nodes.stack import DEFAULT_SCENARIO
    from rover_traction.tasks import make_task

    run_dir = tmp_path / "run"
    stack = run("rover_nodes", "stack", "--lockstep", "--run-dir", str(run_dir), "--progress-period-s", "2")
    try:
        code = stack.wait(timeout=240)
    except subprocess.TimeoutExpired:
        pytest.fail(f"the stack did not finish in 240 s:\n{stack.log()}")
    out = stack.log()
    assert code == 0, out
    summary = json.loads((run_dir / "summary.json").read_text())
    task = make_task(DEFAULT_SCENARIO)
    assert summary["scenario"] == DEFAULT_SCENARIO and summary["controller"] == "fuzzy"
    assert summary["outcome"] == "REACHED", out
    assert summary["distance_m"] >= task.goal_distance_m - 1e-6
    assert 0.0 < summary["min_stability_margin"] < 1.0          # tilted on the slope, never tipping
    assert summary["energy_j"] > 0.0 and summary["failed_nodes"] == []
    assert summary["sim_time_s"] < task.time_limit_s
    # Progress lines and the printed summary; every node logged to its file and stopped cleanly.
    assert "stack: t =" in out and "REACHED" in out and "min stability margin" in out
    for name in ("terrain_server", "sim", "traction_controller", "posture_estimator", "force_estimator"):
        assert (run_dir / f"{name}.log").is_file()
        assert "Traceback" not in (run_dir / f"{name}.log").read_text(), name


def test_graph_types_controller_switch_and_interrupt(run, client, tmp_path):
    """Real-time stack: every topic of the interface with its type; a switch to PI through SetParameters shows in
    the controller's diagnostics and changes the commands; an invalid value is refused; Ctrl-C stops it all."""
    run_dir = tmp_path / "run"
    stack = run("rover_nodes", "stack", "--scenario", "flat", "--real-time-factor", "1.0",
                "--run-dir", str(run_dir), "--progress-period-s", "1")
    iface = client.iface

    def controller_is(name):
        return client.values(": traction controller").get("controller") == name

    assert client.spin_until(lambda: controller_is("fuzzy") and len(client.commands) > 20, START_TIMEOUT_S,
                             stack), stack.log()
    expected = {spec.name: spec.type_name for spec in iface.TOPICS.values()
                if spec.name not in (iface.CMD_VEL_TOPIC,)}
    names_and_types = {}

    def graph_complete():
        names_and_types.update({n: t for n, t in client.node.get_topic_names_and_types()})
        return all(name in names_and_types for name in expected)

    assert client.spin_until(graph_complete, START_TIMEOUT_S, stack), (
        sorted(set(expected) - set(names_and_types)))
    for name, type_name in expected.items():
        assert names_and_types[name] == [type_name], name
    for joint in iface.WHEEL_JOINTS:
        assert names_and_types[iface.wheel_contact_topic(joint)] == ["geometry_msgs/msg/WrenchStamped"]
    # Every publisher offers the interface's QoS (reliability and durability), and /diagnostics has one per node.
    for spec in iface.TOPICS.values():
        if spec.name == iface.CMD_VEL_TOPIC:
            continue
        publishers = [i for i in client.node.get_publishers_info_by_topic(spec.name)
                      if i.node_name != "stack_test_client"]
        assert publishers, spec.name
        for info in publishers:
            assert info.qos_profile.reliability == spec.qos.reliability, (spec.name, info.node_name)
            assert info.qos_profile.durability == spec.qos.durability, (spec.name, info.node_name)
    nodes = {"terrain_server", "sim", "traction_controller", "posture_estimator", "force_estimator"}

    def diagnostics_nodes():
        return {i.node_name for i in client.node.get_publishers_info_by_topic(iface.DIAGNOSTICS_TOPIC)}

    # Node names reach the graph a little after the endpoints: wait for them.
    assert client.spin_until(lambda: nodes <= diagnostics_nodes(), START_TIMEOUT_S, stack), diagnostics_nodes()
    # Rates at 1x real time: one sample and one command per 10 ms control period; estimates at most 10 Hz.
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState

    samples, postures = [], []
    client.node.create_subscription(JointState, iface.JOINT_STATES_TOPIC, lambda m: samples.append(time.monotonic()),
                                    iface.RELIABLE_QOS)
    client.node.create_subscription(PoseStamped, iface.POSTURE_TOPIC, lambda m: postures.append(time.monotonic()),
                                    iface.RELIABLE_QOS)
    client.spin_until(lambda: False, 3.0, stack)
    rate = (len(samples) - 1) / (samples[-1] - samples[0])
    assert 70.0 < rate < 110.0, rate
    assert 3 <= len(postures) <= 3.0 * 10 + 3

    # Refused: nothing changes.
    result = client.set_parameter("controller", "bang_bang", node="traction_controller")
    assert not result.successful and "fuzzy" in result.reason
    assert controller_is("fuzzy")
    # Switch while driving.
    switched_at = time.monotonic()
    result = client.set_parameter("controller", "pi", node="traction_controller")
    assert result.successful, result.reason
    assert client.spin_until(lambda: controller_is("pi"), REPLY_TIMEOUT_S, stack)
    # Commands keep coming after the switch (the loop is closed with the new controller).
    n_before = sum(1 for t, _ in client.commands if t > switched_at)
    assert client.spin_until(lambda: sum(1 for t, _ in client.commands if t > switched_at) > n_before + 50,
                             REPLY_TIMEOUT_S, stack)
    # The simulator kept driving: distance grows.
    d0 = float(client.values(": simulator").get("distance_m", "0"))
    assert client.spin_until(lambda: float(client.values(": simulator").get("distance_m", "0")) > d0 + 0.005,
                             REPLY_TIMEOUT_S, stack)
    # Switching to "off" changes the behaviour visibly: every later command is zero torque.
    nonzero_before = [c for t, c in client.commands if t > switched_at and any(abs(x) > 1e-9 for x in c)]
    assert nonzero_before, "PI commanded no torque"
    off_at = time.monotonic()
    assert client.set_parameter("controller", "off", node="traction_controller").successful
    assert client.spin_until(lambda: controller_is("off"), REPLY_TIMEOUT_S, stack)
    settled = time.monotonic()
    assert client.spin_until(lambda: sum(1 for t, _ in client.commands if t > settled) > 20, REPLY_TIMEOUT_S, stack)
    later = [c for t, c in client.commands if t > settled]
    assert all(x == 0.0 for c in later for x in c), later[:3]
    assert settled > off_at
    stack.send_signal(signal.SIGINT)
    code = stack.wait(timeout=60)
    assert code == 130, stack.log()
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["outcome"] == "INTERRUPTED" and summary["distance_m"] > 0.0


def test_the_simulator_zeroes_torques_when_the_controller_is_killed(run, client):
    sim = run("rover_nodes", "sim", "--ros-args", "-p", "scenario:=flat", "-p", "command_timeout_s:=0.2")
    controller = run("rover_nodes", "traction_controller", "--ros-args", "-p", "use_sim_time:=true")

    def watchdog():
        return client.values(": simulator").get("watchdog")

    assert client.spin_until(lambda: watchdog() == "ok", START_TIMEOUT_S, sim), sim.log() + controller.log()
    controller.send_signal(signal.SIGKILL)
    controller.wait(timeout=10)
    assert client.spin_until(lambda: watchdog() == "stale", 5.0, sim), sim.log()
    from diagnostic_msgs.msg import DiagnosticStatus

    level, message, values = next(v for k, v in client.status.items() if k.endswith(": simulator"))
    assert level == DiagnosticStatus.WARN, (level, message)
    assert sim.poll() is None
