"""rover_msgs_py.node_runtime: how every node's main() runs it.

The probe is a real rclpy node run by :func:`run_node` in a child process on the test's ROS domain, with a 1 ms
timer so that its executor keeps rebuilding its wait set when the signal comes.  Every wait is bounded.
"""

import signal
import subprocess
import sys
import time

import pytest
from ros_helpers import stop

pytestmark = pytest.mark.ros

START_TIMEOUT_S = 20.0   # interpreter start (re-executed once by the venv), rclpy init, the node
READY = "probe spinning"

PROBE = '''
import os
import sys

from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node

from rover_msgs_py.node_runtime import run_node


class Probe(Node):
    def __init__(self):
        super().__init__("node_runtime_probe")
        mode = self.declare_parameter("mode", "spin").value
        if mode == "invalid":
            raise InvalidParameterValueException("mode", mode, "the probe refuses to start")
        if mode == "crash":
            raise RuntimeError("a fault that is not a start-up error")
        self.ticks = 0
        self.timer = self.create_timer(0.001, self._tick)
        print(f"{READY}; discovery range {os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')}", flush=True)

    def _tick(self):
        self.ticks += 1


sys.exit(run_node(Probe, "probe", startup_errors=(InvalidParameterValueException,)))
'''.replace("{READY}", READY)


@pytest.fixture
def start_probe(ros_env, tmp_path):
    """Callable ``start_probe(*ros_args, env=None) -> Popen`` of the probe; killed at teardown if still running."""
    script = tmp_path / "probe.py"
    script.write_text(PROBE)
    processes = []

    def start(*ros_args, env=None):
        index = len(processes)
        out, err = tmp_path / f"probe{index}.out", tmp_path / f"probe{index}.err"
        with open(out, "w") as fout, open(err, "w") as ferr:
            process = subprocess.Popen([sys.executable, str(script), *(["--ros-args", *ros_args] if ros_args
                                                                       else [])],
                                       env=ros_env if env is None else env, cwd=tmp_path, stdout=fout, stderr=ferr)
        process.name = "probe"
        process.out = lambda: out.read_text(errors="replace")
        process.log = lambda: out.read_text(errors="replace") + err.read_text(errors="replace")
        processes.append(process)
        return process

    yield start
    for process in processes:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=10.0)


def _wait_ready(process):
    deadline = time.monotonic() + START_TIMEOUT_S
    while READY not in process.out():
        assert process.poll() is None, f"the probe exited with {process.returncode}:\n{process.log()}"
        assert time.monotonic() < deadline, f"the probe did not start spinning:\n{process.log()}"
        time.sleep(0.05)


def test_default_discovery_range_only_where_the_user_chose_none():
    from rover_msgs_py.node_runtime import DEFAULT_DISCOVERY_RANGE, default_discovery_range

    assert DEFAULT_DISCOVERY_RANGE == "LOCALHOST"
    env = {"PATH": "/bin"}
    assert default_discovery_range(env) == "LOCALHOST"
    assert env == {"PATH": "/bin", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    assert default_discovery_range(env) == "SUBNET" and env == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    env = {"ROS_LOCALHOST_ONLY": "1"}
    assert default_discovery_range(env) is None and env == {"ROS_LOCALHOST_ONLY": "1"}
    env = {"ROS_LOCALHOST_ONLY": "0", "ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF"}
    assert default_discovery_range(env) == "OFF" and len(env) == 2


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_spinning_is_a_clean_exit(start_probe, signum):
    probe = start_probe()
    _wait_ready(probe)
    time.sleep(0.2)   # some thousand timer callbacks: the executor rebuilds its wait set all the time
    stop(probe, signum)


def test_discovery_is_kept_local_unless_the_user_chose(start_probe, ros_env):
    env = {k: v for k, v in ros_env.items() if k not in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY")}
    probe = start_probe(env=env)
    _wait_ready(probe)
    assert f"{READY}; discovery range LOCALHOST" in probe.out()
    stop(probe, signal.SIGINT)
    probe = start_probe(env={**env, "ROS_LOCALHOST_ONLY": "1"})
    _wait_ready(probe)
    assert f"{READY}; discovery range None" in probe.out()
    stop(probe, signal.SIGTERM)


def test_a_start_up_error_is_reported_with_status_1(start_probe):
    probe = start_probe("-p", "mode:=invalid")
    code = probe.wait(timeout=START_TIMEOUT_S)
    log = probe.log()
    assert code == 1, log
    assert "probe: Invalid parameter value (invalid) for parameter. Reason: the probe refuses to start" in log, log
    assert "Traceback" not in log and READY not in log, log


def test_other_errors_of_the_factory_propagate(start_probe):
    probe = start_probe("-p", "mode:=crash")
    code = probe.wait(timeout=START_TIMEOUT_S)
    log = probe.log()
    assert code == 1, log
    assert "Traceback" in log and "RuntimeError: a fault that is not a start-up error" in log, log
    assert "probe: a fault" not in log, log
