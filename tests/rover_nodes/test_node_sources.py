"""Every node file makes its endpoints and parameters the one way: through rover_msgs_py's helpers.

The sources of ``rover_nodes/rover_nodes/*.py`` are read with :mod:`ast`: a publisher, subscription, service or
client is made with :mod:`rover_msgs_py.interface`'s ``create_*`` functions (which take the name, type and QoS
from the topic table), never with a node's own ``create_*`` methods; no node builds a QoS profile or imports one
from rclpy; no node writes an interface topic or service name as a literal; parameters are declared by a
:class:`rover_msgs_py.parameters.ParameterTable`, never one by one.  The scanner is checked on sources that break
each rule.
"""

import ast
from pathlib import Path

import pytest

NODE_SOURCES = sorted((Path(__file__).resolve().parents[2] / "rover_nodes" / "rover_nodes").glob("*.py"))
ENDPOINT_METHODS = {"create_publisher", "create_subscription", "create_service", "create_client"}
DECLARE_METHODS = {"declare_parameter", "declare_parameters"}
INTERFACE = "rover_msgs_py.interface"


def violations(source: str, names: set[str]) -> list[str]:
    """What in ``source`` makes an endpoint, a QoS profile or a parameter another way, or names ``names``."""
    tree = ast.parse(source)
    interface_aliases = set()
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            interface_aliases |= {a.asname for a in node.names if a.name == INTERFACE and a.asname}
            found += [f"line {node.lineno}: imports rclpy.qos" for a in node.names if a.name == "rclpy.qos"]
        elif isinstance(node, ast.ImportFrom):
            if node.module == "rover_msgs_py" and any(a.name == "interface" for a in node.names):
                interface_aliases |= {a.asname or a.name for a in node.names if a.name == "interface"}
            if node.module in ("rclpy.qos", "rclpy.qos_overriding_options"):
                found.append(f"line {node.lineno}: imports from {node.module}")
            if node.module != INTERFACE:
                found += [f"line {node.lineno}: imports {a.name} from {node.module}" for a in node.names
                          if a.name in ENDPOINT_METHODS]
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            attr, owner = node.func.attr, node.func.value
            through_interface = isinstance(owner, ast.Name) and owner.id in interface_aliases
            if attr in ENDPOINT_METHODS and not through_interface:
                found.append(f"line {node.lineno}: {ast.unparse(node.func)}(...) outside rover_msgs_py.interface")
            if attr in DECLARE_METHODS:
                found.append(f"line {node.lineno}: {ast.unparse(node.func)}(...) outside a ParameterTable")
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "QoSProfile":
            found.append(f"line {node.lineno}: builds a QoSProfile")
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in names:
            found.append(f"line {node.lineno}: writes the interface name {node.value!r}")
    return found


@pytest.fixture(scope="module")
def interface_names():
    from rover_msgs_py.interface import SERVICES, TOPICS

    return set(TOPICS) | set(SERVICES)


pytestmark = pytest.mark.ros   # the names come from rover_msgs_py.interface (rclpy)


def test_there_are_node_sources():
    assert {p.name for p in NODE_SOURCES} >= {"sim_node.py", "terrain_server_node.py", "traction_controller_node.py",
                                              "posture_estimator_node.py", "force_estimator_node.py", "stack.py"}


@pytest.mark.parametrize("path", NODE_SOURCES, ids=lambda p: p.name)
def test_node_makes_endpoints_and_parameters_through_the_helpers(path, interface_names):
    assert violations(path.read_text(), interface_names) == []


@pytest.mark.parametrize("source, expected", [
    ("self.pub = self.create_publisher(Odometry, ODOM_TOPIC, 10)", "self.create_publisher"),
    ("node.create_subscription(Imu, IMU_TOPIC, cb, SENSOR_QOS)", "node.create_subscription"),
    ("self.srv = self.create_service(Trigger, SIM_RESET_SERVICE, cb)", "self.create_service"),
    ("self.node.create_client(SetBool, SIM_PAUSE_SERVICE)", "self.node.create_client"),
    ("from rclpy.qos import QoSProfile", "rclpy.qos"),
    ("import rclpy.qos", "rclpy.qos"),
    ("qos = QoSProfile(depth=1)", "QoSProfile"),
    ("topic = '/odom'", "'/odom'"),
    ("client = make('/sim/reset')", "'/sim/reset'"),
    ("self.declare_parameter('rate_hz', 20.0)", "declare_parameter"),
    ("from rclpy.node import Node as N, create_publisher", "create_publisher"),
])
def test_the_scanner_finds_each_kind_of_violation(source, expected, interface_names):
    found = violations(source, interface_names)
    assert len(found) == 1 and expected in found[0], found


def test_the_scanner_accepts_the_helpers(interface_names):
    source = '''
from rover_msgs_py import interface as iface
from rover_msgs_py.interface import ODOM_TOPIC, create_publisher
pub = create_publisher(self, ODOM_TOPIC)
sub = iface.create_subscription(self, iface.IMU_TOPIC, cb)
PARAMETERS.declare(self)
text = f"no odometry on {ODOM_TOPIC}: waiting for /odom"
'''
    assert violations(source, interface_names) == []
