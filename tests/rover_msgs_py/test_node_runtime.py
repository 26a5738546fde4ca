"""rover_msgs_py.node_runtime: how every node's main() runs it.

The probe is a real rclpy node run by :func:`run_node` in a child process on the test's ROS domain, with a 1 ms
timer so that its executor keeps working when the signal comes; its first tick prints the executor it runs in.
Every wait is bounded.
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
        if self.ticks == 1:
            print(f"ticking in {type(self.executor).__name__}", flush=True)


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


def _wait_ready(process, text=READY):
    deadline = time.monotonic() + START_TIMEOUT_S
    while text not in process.out():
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


EXECUTOR_CLASSES = {"events": "EventsExecutor", "single_threaded": "SingleThreadedExecutor"}


@pytest.mark.parametrize("executor", ["events", "single_threaded"])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_spinning_is_a_clean_exit(start_probe, ros_env, executor, signum):
    probe = start_probe(env={**ros_env, "ROVER_EXECUTOR": executor})
    _wait_ready(probe, f"ticking in {EXECUTOR_CLASSES[executor]}")
    time.sleep(0.2)   # some hundred timer callbacks: the executor is busy when the signal comes
    stop(probe, signum)


def test_the_events_executor_is_the_default(start_probe, ros_env):
    from rover_msgs_py.node_runtime import EXECUTOR_VARIABLE

    env = {k: v for k, v in ros_env.items() if k != EXECUTOR_VARIABLE}
    probe = start_probe(env=env)
    _wait_ready(probe, "ticking in EventsExecutor")
    stop(probe, signal.SIGINT)


def _assert_refused(probe, reason):
    """The probe exited 1 with ``"probe: <reason>"`` and no traceback, before it spun."""
    code = probe.wait(timeout=START_TIMEOUT_S)
    log = probe.log()
    assert code == 1, log
    assert f"probe: {reason}" in log, log
    assert "Traceback" not in log and READY not in log, log


def test_an_unknown_executor_is_refused_with_status_1(start_probe, ros_env):
    probe = start_probe(env={**ros_env, "ROVER_EXECUTOR": "multi_threaded"})
    _assert_refused(probe, "ROVER_EXECUTOR='multi_threaded' names no executor; use one of events, single_threaded")


def test_executor_name_reads_the_environment(monkeypatch):
    from rover_msgs_py import node_runtime
    from rover_msgs_py.node_runtime import ExecutorChoiceError, executor_name

    assert executor_name({}) == "events"                       # this rclpy has the events executor
    assert executor_name({"ROVER_EXECUTOR": " "}) == "events"
    assert executor_name({"ROVER_EXECUTOR": "single_threaded"}) == "single_threaded"
    assert executor_name({"ROVER_EXECUTOR": "events"}) == "events"
    with pytest.raises(ExecutorChoiceError, match="'Events' names no executor"):
        executor_name({"ROVER_EXECUTOR": "Events"})
    # An rclpy without the events executor (before its backport to Jazzy): the Python one, unless asked for it.
    monkeypatch.setattr(node_runtime, "_events_executor_class", lambda: None)
    assert executor_name({}) == "single_threaded"
    assert executor_name({"ROVER_EXECUTOR": "single_threaded"}) == "single_threaded"
    with pytest.raises(ExecutorChoiceError, match="has no rclpy.experimental.EventsExecutor"):
        executor_name({"ROVER_EXECUTOR": "events"})
    with pytest.raises(ExecutorChoiceError):
        node_runtime.make_executor("events")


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
    _assert_refused(probe, "Invalid parameter value (invalid) for parameter. Reason: the probe refuses to start")


def test_other_errors_of_the_factory_propagate(start_probe):
    probe = start_probe("-p", "mode:=crash")
    code = probe.wait(timeout=START_TIMEOUT_S)
    log = probe.log()
    assert code == 1, log
    assert "Traceback" in log and "RuntimeError: a fault that is not a start-up error" in log, log
    assert "probe: a fault" not in log, log
