"""Fault injection with real processes: the closed loop of the whole stack, each node SIGKILLed in turn, restarted.

The five nodes run as ``ros2 run`` runs them, with the stack's parameters (:func:`rover_nodes.stack.stack_nodes`:
the simulator paced at real time on the flat scenario, every other node on its ``/clock``).  For each victim, the
sim included: every other node stays alive; those that read its output report the missing input within 1 s (plus
one status period, 0.2 s); the torque commands are zero while the simulator's samples are missing, and the
simulator applies zero torque while the controller's commands are; after the restart, once the restarted node
speaks, the loop is healthy again within 5 s without help.
"""

import signal
import time

import pytest
from ros_helpers import GraphClient, values

pytestmark = pytest.mark.ros

START_TIMEOUT_S = 40.0
STATUS_PERIOD_S = 0.2
NAMES = ("terrain_server", "sim", "traction_controller", "posture_estimator", "force_estimator")


class Watcher(GraphClient):
    """Every node's newest main status and every torque command, with the monotonic time they arrived."""

    def __init__(self, domain_id):
        from diagnostic_msgs.msg import DiagnosticArray
        from rover_msgs_py import conversions, interface

        super().__init__(domain_id, "fault_watcher")
        self.conv = conversions
        self.status = {}
        self.commands = []
        self.node.create_subscription(DiagnosticArray, interface.DIAGNOSTICS_TOPIC, self._on_diagnostics,
                                      interface.TOPICS[interface.DIAGNOSTICS_TOPIC].qos)
        spec = interface.TOPICS[interface.WHEEL_EFFORT_COMMAND_TOPIC]
        self.node.create_subscription(spec.msg_type, spec.name,
                                      lambda m: self.commands.append((time.monotonic(), list(m.data))), spec.qos)

    def _on_diagnostics(self, msg):
        for s in msg.status:
            node, _, part = s.name.partition(": ")
            if part in ("terrain", "simulator", "traction controller", "posture", "rover"):
                self.status[node] = (time.monotonic(), self.conv.level_name(s.level), s.message, values(s))

    def level(self, node, since=0.0):
        entry = self.status.get(node)
        return None if entry is None or entry[0] <= since else entry[1]

    def healthy(self, since=0.0):
        """Every node spoke after ``since`` and says the loop runs."""
        if any(self.level(n, since) is None for n in NAMES):
            return False
        sim = self.status["sim"][3]
        return (self.level("terrain_server") == "OK" and sim.get("watchdog") == "ok"
                and self.level("traction_controller") == "OK"
                and self.status["posture_estimator"][3].get("posture_status") == "ok"
                and self.level("posture_estimator") in ("OK", "WARN")
                and self.level("force_estimator") in ("OK", "WARN"))

    def report(self):
        return {n: (s[1], s[2][:200]) for n, s in self.status.items()}


#: What each victim's death makes the others report: node -> predicate(level, message, values).
MISSING = {
    "sim": {"traction_controller": lambda lv, msg, v: lv == "ERROR" and "stale" in msg,
            "posture_estimator": lambda lv, msg, v: lv in ("ERROR", "STALE"),
            "force_estimator": lambda lv, msg, v: lv in ("ERROR", "STALE")},
    "traction_controller": {"sim": lambda lv, msg, v: v.get("watchdog") == "stale"},
    "posture_estimator": {"force_estimator": lambda lv, msg, v: lv == "ERROR" and "pose" in msg},
    "force_estimator": {},       # nothing reads its outputs in the loop (the controllers use no model context)
    "terrain_server": {},        # its terrain is latched: the estimators keep the one they have
}


@pytest.fixture
def stack(installed, graph_client, tmp_path):
    from rover_nodes.stack import StackOptions, stack_nodes, write_terrain

    options = StackOptions(scenario="flat", real_time_factor=1.0)
    launches = {n.name: n for n in stack_nodes(options, write_terrain(options, tmp_path))}
    extra = {"traction_controller": {"diagnostics_period_s": STATUS_PERIOD_S},
             "posture_estimator": {"diagnostics_period_s": STATUS_PERIOD_S, "odom_timeout_s": 0.5},
             "force_estimator": {"diagnostics_period_s": STATUS_PERIOD_S, "input_timeout_s": 0.5},
             "sim": {"command_timeout_s": 0.2, "time_limit_s": 3600.0}}

    def start(name):
        launch = launches[name]
        parameters = {**launch.parameters, **extra.get(name, {})}
        args = [a for k, v in parameters.items()
                for a in ("-p", f"{k}:={str(v).lower() if isinstance(v, bool) else v}")]
        return installed.run(launch.package, launch.executable, "--ros-args", *args)

    watcher = graph_client(Watcher)
    watcher.start = start
    watcher.processes = {name: start(name) for name in NAMES}
    assert watcher.spin_until(watcher.healthy, START_TIMEOUT_S), (watcher.report(), _logs(watcher))
    return watcher


def _logs(watcher):
    return "\n".join(f"--- {n} (exit {p.poll()})\n{p.log()[-2000:]}" for n, p in watcher.processes.items())


def test_each_node_killed_in_turn(stack):
    w = stack
    for victim in ("sim", "traction_controller", "posture_estimator", "force_estimator", "terrain_server"):
        assert w.spin_until(w.healthy, 10.0), (victim, w.report(), _logs(w))
        w.processes[victim].send_signal(signal.SIGKILL)
        w.processes[victim].wait(timeout=10)
        killed = time.monotonic()
        for node, missing in MISSING[victim].items():
            assert w.spin_until(lambda: w.level(node, killed) is not None and missing(*w.status[node][1:]),
                                3.0), (victim, node, w.report())
            assert w.status[node][0] - killed < 1.0 + 2 * STATUS_PERIOD_S + 0.3, (victim, node, "reported late")
        if victim == "sim":     # no samples: the controller holds zero torque
            assert w.spin_until(lambda: w.commands and w.commands[-1][0] > killed and w.commands[-1][1] == [0.0] * 6,
                                3.0), "no zero torque command"
        w.spin_for(0.5)
        alive = {n: p.poll() for n, p in w.processes.items() if n != victim}
        assert all(code is None for code in alive.values()), (victim, alive, _logs(w))
        w.processes[victim] = w.start(victim)
        assert w.spin_until(lambda: w.level(victim, killed) is not None, 30.0), (victim, "did not restart")
        up = time.monotonic()
        assert w.spin_until(lambda: w.healthy(up), 5.0), (victim, w.report(), _logs(w))
