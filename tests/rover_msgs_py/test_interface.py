"""rover_msgs_py.interface: the one topic table, its renderings, and the endpoint helpers on real rclpy nodes.

The module docstring and the README's topic and service tables are renderings of the table: they are compared
here with what the table renders now.  The helpers are used by nodes of the test process, whose endpoints are
read back from the graph (``get_publishers_info_by_topic``); a QoS override is given as a start-up parameter
(``parameter_overrides``, what ``--ros-args -p`` gives).
"""

import copy
import dataclasses
import re
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

README = Path(__file__).resolve().parents[2] / "README.md"


@pytest.fixture(scope="module")
def iface():
    from rover_msgs_py import interface

    return interface


def _markdown_tables(text):
    """Every Markdown table of ``text`` (consecutive lines starting with '|'), as strings."""
    return ["\n".join(block) for block in re.findall(r"((?:^\|.*\n)+)", text + "\n", flags=re.M)
            for block in [block.rstrip("\n").split("\n")]]


def test_docstring_and_readme_tables_are_the_table_s(iface):
    assert iface.topic_table_rst() in iface.__doc__
    tables = _markdown_tables(README.read_text())
    fix = "replace it with the output of python -m rover_msgs_py.interface"
    assert iface.topic_table_markdown() in tables, f"the README's topic table is not the interface's: {fix}"
    assert iface.service_table_markdown() in tables, f"the README's service table is not the interface's: {fix}"


def test_renderings_follow_the_table(iface, monkeypatch):
    original = iface.TOPIC_TABLE
    row = next(r for r in original if r.name == iface.ODOM_TOPIC)
    for profile in (row.qos, iface.SENSOR_QOS if row.qos is not iface.SENSOR_QOS else iface.RELIABLE_QOS):
        table = tuple(dataclasses.replace(r, qos=profile) if r is row else r for r in original)
        monkeypatch.setattr(iface, "TOPIC_TABLE", table)
        reliability = "best effort" if profile is iface.SENSOR_QOS else "reliable"
        depth = profile.depth
        assert (f"| `/odom` | `nav_msgs/Odometry` | `{iface.qos_name(profile)}` ({reliability}, volatile, depth "
                f"{depth}) | sim |") in iface.topic_table_markdown()
        assert re.search(rf"``/odom``\s+``nav_msgs/Odometry``\s+{iface.qos_name(profile)}", iface.topic_table_rst())


def test_topics_expand_the_wheel_contact_row(iface):
    rows = [r.name for r in iface.TOPIC_TABLE]
    assert "/wheel_contacts/<wheel joint>" in rows
    assert set(iface.TOPICS) == (set(rows) - {"/wheel_contacts/<wheel joint>"}) | set(iface.WHEEL_CONTACT_TOPICS)
    assert iface.WHEEL_CONTACT_TOPICS[5] == "/wheel_contacts/wheel_front_left"
    assert iface.TOPICS["/wheel_contacts/wheel_front_left"].type_name == "geometry_msgs/msg/WrenchStamped"
    assert all(iface.qos_name(spec.qos) in iface.QOS_PROFILES for spec in iface.TOPICS.values())
    assert iface.SUSPENSION_JOINTS == ("rocker_right", "bogie_right", "rocker_left", "bogie_left")


@pytest.fixture
def rclpy_session(ros_domain_id):
    import rclpy

    rclpy.init()
    nodes = []

    def make(name, overrides=()):
        from rclpy.parameter import Parameter

        node = rclpy.create_node(name, parameter_overrides=[Parameter(k, value=v) for k, v in overrides])
        nodes.append(node)
        return node

    yield make
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown()


def _wait_endpoint(node, lookup, topic, name, timeout_s=10.0):
    import time

    import rclpy

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        infos = [i for i in lookup(topic) if i.node_name == name]
        if infos:
            return infos
        rclpy.spin_once(node, timeout_sec=0.05)
    raise AssertionError(f"no endpoint of {name} on {topic}")


def test_helpers_take_the_table_s_profile_and_start_up_overrides(iface, rclpy_session):
    from rclpy.qos import ReliabilityPolicy

    before = copy.copy(iface.SENSOR_QOS), copy.copy(iface.RELIABLE_QOS)
    plain = rclpy_session("plain_endpoints")
    overridden = rclpy_session("overridden_endpoints", [
        ("qos_overrides./odom.subscription.reliability", "best_effort"),
        ("qos_overrides./wheel_contacts/wheel_front_left.publisher.reliability", "best_effort"),
        ("qos_overrides./imu.publisher.reliability", "reliable")])
    for node in (plain, overridden):
        iface.create_subscription(node, iface.ODOM_TOPIC, lambda msg: None)
        iface.create_publisher(node, iface.wheel_contact_topic("wheel_front_left"))
        iface.create_publisher(node, iface.IMU_TOPIC)
    watcher = rclpy_session("watcher")
    table = {topic: iface.TOPICS[topic].qos.reliability
             for topic in (iface.ODOM_TOPIC, "/wheel_contacts/wheel_front_left", iface.IMU_TOPIC)}
    expected = {**{("plain_endpoints", topic): reliability for topic, reliability in table.items()},
                ("overridden_endpoints", iface.ODOM_TOPIC): ReliabilityPolicy.BEST_EFFORT,
                ("overridden_endpoints", "/wheel_contacts/wheel_front_left"): ReliabilityPolicy.BEST_EFFORT,
                ("overridden_endpoints", iface.IMU_TOPIC): ReliabilityPolicy.RELIABLE}
    for (name, topic), reliability in expected.items():
        lookup = (watcher.get_subscriptions_info_by_topic if topic == iface.ODOM_TOPIC
                  else watcher.get_publishers_info_by_topic)
        (info,) = _wait_endpoint(watcher, lookup, topic, name)
        assert info.qos_profile.reliability == reliability, (name, topic)
        assert info.topic_type == iface.TOPICS[topic].type_name
    # The overrides went into the endpoints' own profiles, not into the interface's.
    assert (iface.SENSOR_QOS, iface.RELIABLE_QOS) == before
    depth = overridden.get_parameter("qos_overrides./odom.subscription.depth").value
    assert depth == iface.TOPICS[iface.ODOM_TOPIC].qos.depth


def test_helpers_refuse_what_the_interface_does_not_name(iface, rclpy_session):
    from rclpy.qos_overriding_options import InvalidQosOverridesError

    node = rclpy_session("bad_endpoints", [("qos_overrides./odom.publisher.reliability", "sometimes")])
    with pytest.raises(iface.MessageError, match="not a topic of the rover's interface"):
        iface.create_publisher(node, "/odometry")
    with pytest.raises(iface.MessageError, match="not a service"):
        iface.create_client(node, "/sim/restart")
    with pytest.raises(InvalidQosOverridesError, match="/odom"):
        iface.create_publisher(node, iface.ODOM_TOPIC)
    client = iface.create_client(node, iface.SIM_RESET_SERVICE)
    assert client.srv_name == "/sim/reset"
