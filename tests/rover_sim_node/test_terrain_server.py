"""terrain_server as a real process: latched terrain, parameter services, diagnostics, clean shutdown.

The server is the colcon-installed executable, started as ``ros2 run rover_sim_node terrain_server`` does:
in an environment sourced from ``ros_ws/install/setup.bash``, the package prefix from the ament index, then
``<prefix>/lib/rover_sim_node/terrain_server``.  The test process talks to it through an rclpy node of its own
context in the test's ROS domain.  Every wait is bounded by a deadline.
"""

import shlex
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from numpy.testing import assert_allclose

pytestmark = pytest.mark.ros

PACKAGE = "rover_sim_node"
EXECUTABLE = "terrain_server"
START_TIMEOUT_S = 15.0   # process start, discovery and the first diagnostics
REPLY_TIMEOUT_S = 10.0   # one service reply or one message
EXIT_TIMEOUT_S = 10.0    # shutdown after SIGINT / SIGTERM


@pytest.fixture
def ros():
    """The modules under test, imported only when the ``ros`` marker let the test run."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rcl_interfaces.srv import GetParameters, SetParameters
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter, parameter_value_to_python
    from sensor_msgs.msg import PointCloud2

    from rover_msgs_py import conversions, interface

    class Namespace:
        pass

    ns = Namespace()
    ns.rclpy, ns.SingleThreadedExecutor, ns.Parameter = rclpy, SingleThreadedExecutor, Parameter
    ns.parameter_value_to_python, ns.PointCloud2 = parameter_value_to_python, PointCloud2
    ns.DiagnosticArray, ns.DiagnosticStatus = DiagnosticArray, DiagnosticStatus
    ns.GetParameters, ns.SetParameters = GetParameters, SetParameters
    ns.conv, ns.iface = conversions, interface
    return ns


@pytest.fixture
def start_server(ros_env, ros_ws_install, tmp_path):
    """Callable ``start_server(*ros_args) -> Popen`` running the installed executable like ``ros2 run``.

    The process is bash exec'ing the executable, so its pid is the server's.  Output goes to files in
    ``tmp_path``.  Every process still running at teardown is killed.
    """
    env = {k: v for k, v in ros_env.items() if k not in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH")}
    find_prefix = ("from ament_index_python.packages import get_package_prefix; "
                   f"print(get_package_prefix({PACKAGE!r}))")
    script = (f'. {shlex.quote(str(ros_ws_install / "setup.bash"))} && '
              f'prefix="$({shlex.quote(sys.executable)} -c {shlex.quote(find_prefix)})" && '
              f'exec "$prefix/lib/{PACKAGE}/{EXECUTABLE}" "$@"')
    processes = []

    def start(*ros_args):
        args = ["--ros-args", *ros_args] if ros_args else []
        index = len(processes)
        out = open(tmp_path / f"server{index}.out", "w")
        err = open(tmp_path / f"server{index}.err", "w")
        process = subprocess.Popen(["bash", "-c", script, EXECUTABLE, *args], env=env,
                                   cwd=tmp_path, stdout=out, stderr=err)
        out.close()
        err.close()
        process.log = lambda: ((tmp_path / f"server{index}.out").read_text()
                               + (tmp_path / f"server{index}.err").read_text())
        processes.append(process)
        return process

    yield start
    for process in processes:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=EXIT_TIMEOUT_S)


class Client:
    """An rclpy node in a fresh context on the test's domain, with bounded spinning."""

    def __init__(self, ros, domain_id):
        self.ros = ros
        self.context = ros.rclpy.Context()
        ros.rclpy.init(context=self.context, domain_id=domain_id)
        self.node = ros.rclpy.create_node("terrain_server_test", context=self.context)
        self.executor = ros.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.clouds = []
        self.statuses = []
        self.node.create_subscription(ros.DiagnosticArray, ros.iface.DIAGNOSTICS_TOPIC, self._on_diagnostics,
                                      ros.iface.RELIABLE_QOS)
        self._set = self.node.create_client(ros.SetParameters, "/terrain_server/set_parameters")
        self._get = self.node.create_client(ros.GetParameters, "/terrain_server/get_parameters")

    def _on_diagnostics(self, msg):
        self.statuses += [s for s in msg.status if s.name == "terrain_server: terrain"]

    def subscribe_terrain(self):
        """Subscribe to /terrain now (with the latched TERRAIN_QOS); clouds go to ``self.clouds``."""
        self.node.create_subscription(self.ros.PointCloud2, self.ros.iface.TERRAIN_TOPIC, self.clouds.append,
                                      self.ros.iface.TERRAIN_QOS)

    def spin_until(self, predicate, timeout_s, process=None):
        """Spin until ``predicate()`` holds; False after ``timeout_s`` or once ``process`` has exited."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.ros.rclpy.spin_once(self.node, executor=self.executor, timeout_sec=0.1)
            if predicate():
                return True
            if process is not None and process.poll() is not None:
                return False
        return False

    def _call(self, client, request):
        assert client.wait_for_service(timeout_sec=REPLY_TIMEOUT_S), f"{client.srv_name} is not offered"
        future = client.call_async(request)
        assert self.spin_until(future.done, REPLY_TIMEOUT_S), f"no reply from {client.srv_name}"
        return future.result()

    def set_parameter(self, name, value):
        """One ``SetParameters`` call (as ``ros2 param set``); the result of the parameter."""
        request = self.ros.SetParameters.Request()
        request.parameters = [self.ros.Parameter(name, value=value).to_parameter_msg()]
        (result,) = self._call(self._set, request).results
        return result

    def get_parameters(self, *names):
        """The server's values of ``names`` (``GetParameters``, as ``ros2 param get``)."""
        request = self.ros.GetParameters.Request()
        request.names = list(names)
        return [self.ros.parameter_value_to_python(v) for v in self._call(self._get, request).values]

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.ros.rclpy.try_shutdown(context=self.context)


@pytest.fixture
def client(ros, ros_env):
    """A :class:`Client` on the domain of ``ros_env``, closed after the test."""
    c = Client(ros, int(ros_env["ROS_DOMAIN_ID"]))
    yield c
    c.close()


def _values(status):
    return {kv.key: kv.value for kv in status.values}


def _wait_ok_status(client, server, **expected):
    """Spin until a status with level OK (and the expected values) arrives; return it."""
    def found():
        return any(s.level == client.ros.DiagnosticStatus.OK
                   and all(_values(s).get(k) == v for k, v in expected.items()) for s in client.statuses)
    assert client.spin_until(found, START_TIMEOUT_S, server), (
        f"no OK status with {expected} from the server (exit code {server.poll()}); got "
        f"{[(s.level, s.message, _values(s)) for s in client.statuses[-3:]]}\n{server.log()}")
    return next(s for s in reversed(client.statuses) if s.level == client.ros.DiagnosticStatus.OK
                and all(_values(s).get(k) == v for k, v in expected.items()))


def _stop(server, signum):
    server.send_signal(signum)
    try:
        code = server.wait(timeout=EXIT_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        pytest.fail(f"the server did not exit within {EXIT_TIMEOUT_S} s of {signal.Signals(signum).name}")
    assert code == 0, f"exit code {code} after {signal.Signals(signum).name}:\n{server.log()}"


def test_named_terrain_parameters_diagnostics_and_sigint(ros, client, start_server):
    from rover_model import terrain as terrain_mod

    server = start_server()
    # (3) The status is OK once the terrain is out; it tells the default terrain's grid.
    status = _wait_ok_status(client, server, source="step_then_slope", published="1")
    expected = terrain_mod.step_then_slope(width_m=max(1.0, 4 * 0.2902), spacing_m=0.025)
    assert expected.shape == (48, 68)
    assert _values(status)["rows"] == "48" and _values(status)["cols"] == "68"
    assert float(_values(status)["spacing_m"]) == 0.025
    assert status.name == "terrain_server: terrain" and status.level == ros.DiagnosticStatus.OK

    # (1) A late subscriber still gets the latched terrain.
    client.subscribe_terrain()
    assert client.spin_until(lambda: client.clouds, REPLY_TIMEOUT_S, server), "no latched terrain received"
    cloud = client.clouds[0]
    assert cloud.header.frame_id == "map"
    terrain = ros.conv.pointcloud_to_terrain(cloud)
    assert terrain.shape == (48, 68)
    assert_allclose(terrain.spacing_m, 0.025, rtol=1e-6)
    assert_allclose(terrain.origin_m, (0.0, 0.0), atol=1e-6)
    assert_allclose(terrain.heights_m, expected.heights_m, atol=1e-6)   # float32 in the cloud
    assert_allclose(terrain.heights_m.max(), 0.0762 + 0.15, atol=1e-6)  # 3 in step + 0.15 m of slope

    # (2) Invalid values are refused with a reason and change nothing.
    for name, value, words in [("spacing_m", 2.0, ["spacing_m"]),
                               ("spacing_m", 0.001, ["spacing_m", "(0.001, 1.0]"]),
                               ("terrain", "moon", ["moon", "flat", "mars", "rough"]),
                               ("terrain", "/nonexistent/terrain.npz", ["/nonexistent/terrain.npz", "file"]),
                               ("seed", -1, ["seed"]),
                               ("frame_id", "odom", ["read-only"])]:
        result = client.set_parameter(name, value)
        assert not result.successful, f"{name}={value!r} was accepted"
        assert all(w in result.reason for w in words), f"{name}={value!r}: reason {result.reason!r}"
    assert client.get_parameters("terrain", "spacing_m", "seed", "frame_id") == ["step_then_slope", 0.025, 0,
                                                                                 "map"]
    client.spin_until(lambda: False, 0.3, server)
    assert len(client.clouds) == 1, "a refused value republished the terrain"
    assert server.poll() is None, server.log()

    # A valid terrain name is taken and republished.
    result = client.set_parameter("terrain", "mars")
    assert result.successful, result.reason
    assert client.spin_until(lambda: len(client.clouds) == 2, REPLY_TIMEOUT_S, server), "no new terrain"
    mars = ros.conv.pointcloud_to_terrain(client.clouds[1])
    assert mars.shape == terrain_mod.mars_platform(spacing_m=0.025).shape == (99, 123)
    _wait_ok_status(client, server, source="mars", rows="99", cols="123", published="2")

    # A new spacing rebuilds the named terrain on the new grid.
    assert client.set_parameter("spacing_m", 0.05).successful
    assert client.spin_until(lambda: len(client.clouds) == 3, REPLY_TIMEOUT_S, server), "no new terrain"
    coarse = ros.conv.pointcloud_to_terrain(client.clouds[2])
    assert_allclose(coarse.spacing_m, 0.05, rtol=1e-6)
    assert coarse.shape == terrain_mod.mars_platform(spacing_m=0.05).shape

    # (4) SIGINT: a clean exit.
    _stop(server, signal.SIGINT)


def test_terrain_file_and_sigterm(ros, client, start_server, tmp_path):
    # A .npy file states no spacing: the node's spacing_m applies.
    heights = np.random.default_rng(7).uniform(-0.05, 0.05, size=(5, 7))
    path = tmp_path / "patch.npy"
    np.save(path, heights)
    server = start_server("-p", f"terrain:={path}", "-p", "spacing_m:=0.05")
    status = _wait_ok_status(client, server, source=str(path), rows="5", cols="7")
    assert float(_values(status)["spacing_m"]) == 0.05

    client.subscribe_terrain()
    assert client.spin_until(lambda: client.clouds, REPLY_TIMEOUT_S, server), "no latched terrain received"
    terrain = ros.conv.pointcloud_to_terrain(client.clouds[0])
    assert_allclose(terrain.heights_m, heights, atol=1e-7)
    assert_allclose(terrain.spacing_m, 0.05, rtol=1e-6)

    _stop(server, signal.SIGTERM)


def test_invalid_start_value_stops_with_reason(start_server):
    server = start_server("-p", "terrain:=moon")
    try:
        code = server.wait(timeout=START_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        pytest.fail("the server kept running with terrain:=moon")
    assert code == 1
    log = server.log()
    assert "terrain 'moon' is neither a named terrain" in log, log
    assert "Traceback" not in log, log
