"""terrain_server as a real process: latched terrain, parameter services, diagnostics, clean shutdown.

The server is the colcon-installed executable, started as ``ros2 run rover_nodes terrain_server`` does:
in an environment sourced from ``ros_ws/install/setup.bash``, the package prefix from the ament index, then
``<prefix>/lib/rover_nodes/terrain_server``.  The test process talks to it through an rclpy node of its own
context in the test's ROS domain.  Every wait is bounded by a deadline.
"""

import signal

import numpy as np
import pytest
from numpy.testing import assert_allclose
from ros_helpers import GraphClient, assert_refused_at_start, node_fixture, ros_modules, stop, values

pytestmark = pytest.mark.ros

PACKAGE = "rover_nodes"
EXECUTABLE = "terrain_server"
START_TIMEOUT_S = 15.0   # process start, discovery and the first diagnostics
REPLY_TIMEOUT_S = 10.0   # one service reply or one message


@pytest.fixture
def ros():
    """The modules under test, imported only when the ``ros`` marker let the test run."""
    from sensor_msgs.msg import PointCloud2

    return ros_modules(PointCloud2=PointCloud2)


start_server = node_fixture(PACKAGE, EXECUTABLE)


class Client(GraphClient):
    """The test's node: the server's statuses, its terrain when subscribed, its parameter services."""

    def __init__(self, domain_id, ros):
        super().__init__(domain_id, "terrain_server_test", target=EXECUTABLE, spin_period_s=0.1,
                         reply_timeout_s=REPLY_TIMEOUT_S)
        self.ros = ros
        self.clouds = []
        self.watch_status("terrain_server: terrain")

    def subscribe_terrain(self):
        """Subscribe to /terrain now (with the latched TERRAIN_QOS); clouds go to ``self.clouds``."""
        self.node.create_subscription(self.ros.PointCloud2, self.ros.iface.TERRAIN_TOPIC, self.clouds.append,
                                      self.ros.iface.TERRAIN_QOS)


@pytest.fixture
def client(ros, graph_client):
    """A :class:`Client` on the domain of ``ros_env``, closed after the test."""
    return graph_client(Client, ros)


def _wait_ok_status(client, server, **expected):
    """Spin until a status with level OK (and the expected values) arrives; return it."""
    return client.wait_status(server, client.ros.DiagnosticStatus.OK, timeout_s=START_TIMEOUT_S, **expected)


def test_named_terrain_parameters_diagnostics_and_sigint(ros, client, start_server):
    from rover_model import terrain as terrain_mod

    server = start_server()
    # (3) The status is OK once the terrain is out; it tells the default terrain's grid.
    status = _wait_ok_status(client, server, source="step_then_slope", published="1")
    expected = terrain_mod.step_then_slope(width_m=max(1.0, 4 * 0.2902), spacing_m=0.025)
    assert expected.shape == (48, 68)
    assert values(status)["rows"] == "48" and values(status)["cols"] == "68"
    assert float(values(status)["spacing_m"]) == 0.025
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
    stop(server, signal.SIGINT)


def test_terrain_file_and_sigterm(ros, client, start_server, tmp_path):
    # A .npy file states no spacing: the node's spacing_m applies.
    heights = np.random.default_rng(7).uniform(-0.05, 0.05, size=(5, 7))
    path = tmp_path / "patch.npy"
    np.save(path, heights)
    server = start_server("-p", f"terrain:={path}", "-p", "spacing_m:=0.05")
    status = _wait_ok_status(client, server, source=str(path), rows="5", cols="7")
    assert float(values(status)["spacing_m"]) == 0.05

    client.subscribe_terrain()
    assert client.spin_until(lambda: client.clouds, REPLY_TIMEOUT_S, server), "no latched terrain received"
    terrain = ros.conv.pointcloud_to_terrain(client.clouds[0])
    assert_allclose(terrain.heights_m, heights, atol=1e-7)
    assert_allclose(terrain.spacing_m, 0.05, rtol=1e-6)

    stop(server, signal.SIGTERM)


def test_invalid_start_value_stops_with_reason(start_server):
    server = start_server("-p", "terrain:=moon")
    assert_refused_at_start(server, START_TIMEOUT_S, "terrain 'moon' is neither a named terrain")
