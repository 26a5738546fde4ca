"""A QoS override given as a start-up parameter takes effect on the installed nodes; without one, the table's.

``posture_estimator`` is started with its ``/odom`` subscription's reliability overridden
(``qos_overrides./odom.subscription.reliability:=...``, the other reliability than the table's) and
``force_estimator`` with a best-effort ``/wheel_contacts/wheel_front_left`` publisher (one per-wheel topic, the
other five left alone), both as ``ros2 run`` starts them; their endpoints are read back from the graph.  An
override that names no policy stops a node at start-up with the reason.
"""

import signal

import pytest
from ros_helpers import GraphClient, assert_refused_at_start, stop

pytestmark = pytest.mark.ros

START_TIMEOUT_S = 20.0


def _endpoint(client, lookup, topic, node_name, process):
    found = []

    def seen():
        found[:] = [i for i in lookup(topic) if i.node_name == node_name]
        return bool(found)

    assert client.spin_until(seen, START_TIMEOUT_S, process), f"no endpoint of {node_name} on {topic}:\n" \
                                                                f"{process.log()}"
    (info,) = found
    return info


def test_start_up_qos_overrides_take_effect(installed, graph_client):
    from rclpy.qos import ReliabilityPolicy

    from rover_msgs_py.interface import IMU_TOPIC, ODOM_TOPIC, TOPICS, WHEEL_CONTACT_TOPICS

    table = TOPICS[ODOM_TOPIC].qos.reliability
    other = ReliabilityPolicy.BEST_EFFORT if table == ReliabilityPolicy.RELIABLE else ReliabilityPolicy.RELIABLE
    posture = installed.node("rover_nodes", "posture_estimator")(
        "-p", f"qos_overrides./odom.subscription.reliability:={other.name.lower()}")
    forces = installed.node("rover_nodes", "force_estimator")(
        "-p", f"qos_overrides.{WHEEL_CONTACT_TOPICS[5]}.publisher.reliability:=best_effort",
        "-p", f"qos_overrides.{WHEEL_CONTACT_TOPICS[5]}.publisher.depth:=2")
    client = graph_client(GraphClient, "qos_override_test")
    graph = client.node
    odom = _endpoint(client, graph.get_subscriptions_info_by_topic, ODOM_TOPIC, "posture_estimator", posture)
    assert odom.qos_profile.reliability == other
    imu = _endpoint(client, graph.get_subscriptions_info_by_topic, IMU_TOPIC, "posture_estimator", posture)
    assert imu.qos_profile.reliability == TOPICS[IMU_TOPIC].qos.reliability
    front_left = _endpoint(client, graph.get_publishers_info_by_topic, WHEEL_CONTACT_TOPICS[5], "force_estimator",
                           forces)
    assert front_left.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    for topic in WHEEL_CONTACT_TOPICS[:5]:
        info = _endpoint(client, graph.get_publishers_info_by_topic, topic, "force_estimator", forces)
        assert info.qos_profile.reliability == TOPICS[topic].qos.reliability == ReliabilityPolicy.RELIABLE, topic
    stop(posture, signal.SIGINT)
    stop(forces, signal.SIGINT)


def test_an_override_that_names_no_policy_stops_the_node(installed):
    node = installed.node("rover_nodes", "traction_controller")(
        "-p", "qos_overrides./cmd_vel.subscription.reliability:=sometimes")
    assert_refused_at_start(node, START_TIMEOUT_S, "traction_controller:", "/cmd_vel", "sometimes")
