"""Two hosts on one machine: the onboard nodes and the ground station's estimators in two network namespaces.

``onboard`` (terrain server, simulator, traction controller) and ``ground`` (posture and force estimators) are
network namespaces joined by a veth pair with private test addresses (10.213.13.1/30 and .2/30), DDS discovery
``SUBNET`` in both.  An observer in each namespace prints every ``/diagnostics`` status.  The loop runs across the
link; the link is cut (``ip link set ... down``) for 3 s: the ground's estimators report their inputs stale within
about 1 s, and the onboard side stops hearing the ground's statuses (no onboard node reads the ground's outputs);
when the link comes back, both sides recover by themselves.  Needs root and ``ip netns``; the namespaces (and
with them the veth pair) are deleted afterwards.
"""

import os
import shutil
import subprocess
import sys
import time

import pytest
from ros_helpers import launcher_script

pytestmark = pytest.mark.ros

OBSERVER = r"""
import sys, rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rover_msgs_py.interface import DIAGNOSTICS_TOPIC, TOPICS
rclpy.init()
node = rclpy.create_node("observer")
def show(msg):
    for s in msg.status:
        print(f"{s.name}|{s.level[0]}|{s.message}", flush=True)
node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, show, TOPICS[DIAGNOSTICS_TOPIC].qos)
rclpy.spin(node)
"""


def _run(*command):
    subprocess.run(command, check=True, capture_output=True, timeout=10)


@pytest.fixture
def namespaces():
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("needs root and ip netns")
    tag = f"{os.getpid() % 100000}"
    onboard, ground = f"rv_on_{tag}", f"rv_gr_{tag}"
    veth_on, veth_gr = f"rvo{tag}", f"rvg{tag}"
    try:
        _run("ip", "netns", "add", onboard)
        _run("ip", "netns", "add", ground)
        _run("ip", "link", "add", veth_on, "type", "veth", "peer", "name", veth_gr)
        _run("ip", "link", "set", veth_on, "netns", onboard)
        _run("ip", "link", "set", veth_gr, "netns", ground)
        for ns, dev, address in ((onboard, veth_on, "10.213.13.1/30"), (ground, veth_gr, "10.213.13.2/30")):
            _run("ip", "-n", ns, "addr", "add", address, "dev", dev)
            _run("ip", "-n", ns, "link", "set", "lo", "up")
            _run("ip", "-n", ns, "link", "set", dev, "up")
            _run("ip", "-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)   # DDS discovery multicast
        yield {"onboard": onboard, "ground": ground, "veth": (onboard, veth_on)}
    finally:
        for ns in (onboard, ground):
            subprocess.run(["ip", "netns", "delete", ns], capture_output=True, timeout=10)


class Host:
    """The processes of one namespace, their output in files; an observer's statuses parsed."""

    def __init__(self, ns, env, install, workdir):
        self.ns, self.install, self.workdir = ns, install, workdir
        self.env = {**{k: v for k, v in env.items() if k not in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH")},
                    "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
        self.processes = {}

    def start(self, executable, *args):
        out = open(self.workdir / f"{self.ns}_{executable}.log", "w")
        script = launcher_script(self.install, "rover_nodes", executable)
        self.processes[executable] = subprocess.Popen(
            ["ip", "netns", "exec", self.ns, "bash", "-c", script, executable, *args], stdout=out,
            stderr=subprocess.STDOUT, env=self.env, cwd=self.workdir)

    def observe(self):
        self.observer_log = self.workdir / f"{self.ns}_observer.log"
        out = open(self.observer_log, "w")
        source = f". {self.install / 'setup.bash'} && exec {sys.executable} -c \"$0\""
        self.processes["observer"] = subprocess.Popen(
            ["ip", "netns", "exec", self.ns, "bash", "-c", source, OBSERVER], stdout=out,
            stderr=subprocess.STDOUT, env=self.env, cwd=self.workdir)

    def statuses(self, since_line=0):
        """(line number, name, level, message) of every status the observer printed from ``since_line`` on."""
        lines = self.observer_log.read_text().splitlines()
        parsed = []
        for i, line in enumerate(lines[since_line:], since_line):
            parts = line.split("|", 2)
            if len(parts) == 3 and parts[1].isdigit():
                parsed.append((i, parts[0], int(parts[1]), parts[2]))
        return parsed

    def lines(self):
        return len(self.observer_log.read_text().splitlines())

    def stop(self):
        for p in self.processes.values():
            if p.poll() is None:
                p.kill()
                p.wait(timeout=10)


def _wait(predicate, timeout_s):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.1)
    return False


def test_onboard_and_ground_over_a_link_that_goes_down(namespaces, ros_env, ros_ws_install, tmp_path):
    from rover_nodes.stack import StackOptions, write_terrain

    options = StackOptions(scenario="flat")
    terrain = write_terrain(options, tmp_path)
    onboard = Host(namespaces["onboard"], ros_env, ros_ws_install, tmp_path)
    ground = Host(namespaces["ground"], ros_env, ros_ws_install, tmp_path)
    sim_time = ("-p", "use_sim_time:=true", "-p", "diagnostics_period_s:=0.2")
    try:
        onboard.start("terrain_server", "--ros-args", "-p", f"terrain:={terrain}")
        onboard.start("sim", "--ros-args", "-p", "scenario:=flat", "-p", "time_limit_s:=3600.0")
        onboard.start("traction_controller", "--ros-args", *sim_time)
        ground.start("posture_estimator", "--ros-args", *sim_time, "-p", "contact_model:=plane", "-p",
                     "odom_timeout_s:=0.5")
        ground.start("force_estimator", "--ros-args", *sim_time, "-p", "contact_model:=plane", "-p",
                     "input_timeout_s:=0.5")
        onboard.observe()
        ground.observe()

        def ground_ok(since=0):
            s = ground.statuses(since)
            return any(n.endswith(": rover") and lv in (0, 1) for _, n, lv, _ in s) and any(
                n.endswith(": posture") and lv in (0, 1) and m.startswith("posture estimated") for _, n, lv, m in s)

        def onboard_hears_ground(since=0):
            return any(n.startswith("force_estimator") for _, n, _, _ in onboard.statuses(since))

        def logs():
            return "\n".join(f"--- {p.name}\n{p.read_text()[-1500:]}" for p in sorted(tmp_path.glob("*.log")))

        def controlling():
            return any(n.endswith("traction controller") and lv == 0 for _, n, lv, _ in onboard.statuses())

        assert _wait(lambda: ground_ok() and onboard_hears_ground() and controlling(), 60.0), logs()

        ns, veth = namespaces["veth"]
        mark_ground, mark_onboard = ground.lines(), onboard.lines()
        _run("ip", "-n", ns, "link", "set", veth, "down")
        cut = time.monotonic()
        assert _wait(lambda: any(n.endswith(": rover") and lv in (2, 3) for _, n, lv, _ in
                                 ground.statuses(mark_ground)), 3.0), logs()
        detected_s = time.monotonic() - cut
        time.sleep(max(0.0, 3.0 - detected_s))
        quiet = onboard.lines()
        time.sleep(0.5)
        assert not onboard_hears_ground(quiet), "the onboard side still hears the ground with the link down"
        assert detected_s < 1.6, detected_s
        _run("ip", "-n", ns, "link", "set", veth, "up")
        _run("ip", "-n", ns, "route", "replace", "224.0.0.0/4", "dev", veth)
        mark_ground, mark_onboard = ground.lines(), onboard.lines()
        assert _wait(lambda: ground_ok(mark_ground) and onboard_hears_ground(mark_onboard), 20.0), logs()
        dead = {name: p.poll() for h in (onboard, ground) for name, p in h.processes.items() if p.poll() is not None}
        assert not dead, (dead, logs())
    finally:
        onboard.stop()
        ground.stop()
