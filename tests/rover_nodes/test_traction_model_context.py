"""The traction controller node hands a model-based controller its model context; the others get none.

A controller that uses the context (registered for this test, as a new controller would be in
:mod:`rover_traction.registry`) runs in a ``TractionControllerNode`` of the test process; another node of the
process publishes a terrain, the estimated pose on it and the six contact wrenches, then samples, and the
contexts the controller received are compared with the posture solved here and the forces sent.  Switching to a
controller that uses no context drops the context's subscriptions.
"""

import time

import numpy as np
import pytest
from numpy.testing import assert_allclose

pytestmark = pytest.mark.ros

TIMEOUT_S = 10.0


@pytest.fixture
def probe_registered(monkeypatch):
    """The registry with one more controller, ``context_probe``, which records its contexts (zero torques)."""
    from rover_nodes import traction_controller_node as node_module
    from rover_traction import registry
    from rover_traction.controller import TractionController

    class ContextProbe(TractionController):
        name = "context_probe"
        uses_model_context = True
        contexts = []

        def __init__(self):
            super().__init__()
            self.params = None

        def reset(self, initial_torques_nm):
            self.torques_nm = np.zeros_like(self._validated_reset(initial_torques_nm))

        def step(self, measurements, dt_s):
            self._start_step(measurements, dt_s)
            ContextProbe.contexts.append(measurements.context)
            return np.zeros(6)

    entry = registry.ControllerEntry("context_probe", ContextProbe, None, "records its model contexts")
    monkeypatch.setitem(registry._BY_NAME, entry.name, entry)
    monkeypatch.setattr(node_module, "CONTROLLERS", (*node_module.CONTROLLERS, entry))
    return ContextProbe


def test_the_node_fills_the_context_of_a_controller_that_uses_it(probe_registered, ros_domain_id):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from rover_model import terrain as terrain_mod
    from rover_model.geometry import preset
    from rover_model.kinematics import solve_posture
    from rover_msgs_py import conversions as conv
    from rover_msgs_py import interface as iface
    from rover_nodes.traction_controller_node import TractionControllerNode

    rclpy.init()
    try:
        node = TractionControllerNode(parameter_overrides=[Parameter("controller", value="context_probe"),
                                                           Parameter("joint_states_timeout_s", value=30.0)])
        peer = rclpy.create_node("context_peer")
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.add_node(peer)

        def spin_until(predicate):
            deadline = time.monotonic() + TIMEOUT_S
            while time.monotonic() < deadline and not predicate():
                executor.spin_once(timeout_sec=0.02)
            return predicate()

        pubs = {topic: iface.create_publisher(peer, topic)
                for topic in (iface.TERRAIN_TOPIC, iface.POSTURE_TOPIC, iface.JOINT_STATES_TOPIC,
                              *iface.WHEEL_CONTACT_TOPICS)}
        assert spin_until(lambda: all(p.get_subscription_count() for p in pubs.values()))
        g = preset("fsrl")
        slope = conv.pointcloud_to_terrain(conv.terrain_to_pointcloud(
            terrain_mod.slope(np.radians(18.0), length_m=1.5, width_m=1.2, spacing_m=0.05), 0.0))
        truth = solve_posture(slope, g, 0.6, 0.5, 0.3)
        normal = np.array([4.0, 5.0, 6.0, 4.5, 5.5, 6.5])

        def sample(stamp_s):
            count = len(probe_registered.contexts)
            pubs[iface.JOINT_STATES_TOPIC].publish(conv.wheel_joint_state(np.zeros(6), np.zeros(6), np.zeros(6),
                                                                          stamp_s))
            assert spin_until(lambda: len(probe_registered.contexts) > count)
            return probe_registered.contexts[-1]

        first = sample(1.0)   # nothing received yet: the geometry only
        assert first.geometry.name == g.name and first.posture is None and first.normal_forces_n is None
        pubs[iface.TERRAIN_TOPIC].publish(conv.terrain_to_pointcloud(slope, 0.0))
        pubs[iface.POSTURE_TOPIC].publish(conv.posture_to_pose_stamped(truth, 1.0))
        for i, topic in enumerate(iface.WHEEL_CONTACT_TOPICS):
            pubs[topic].publish(conv.contact_wrench(i, normal[i], 0.1, 0.0, 0.0, 1.0))
        stamp = [1.0]

        def complete():
            stamp[0] += 0.02
            context = sample(stamp[0])
            return context if context.posture is not None and context.normal_forces_n is not None else None

        deadline = time.monotonic() + TIMEOUT_S
        context = None
        while context is None and time.monotonic() < deadline:
            context = complete()
        assert context is not None, "the context never held the posture and the normal forces"
        assert_allclose(context.posture.wheel_centers_m, truth.wheel_centers_m, atol=1e-6)
        assert_allclose(context.normal_forces_n, normal, rtol=0, atol=0)
        assert context.mu_static is None
        # A controller without a context: the context's subscriptions go.
        assert node.set_parameters([Parameter("controller", value="pi")])[0].successful
        assert spin_until(lambda: pubs[iface.POSTURE_TOPIC].get_subscription_count() == 0)
        assert pubs[iface.TERRAIN_TOPIC].get_subscription_count() == 0
        assert all(pubs[t].get_subscription_count() == 0 for t in iface.WHEEL_CONTACT_TOPICS)
        executor.shutdown()
        node.destroy_node()
        peer.destroy_node()
    finally:
        rclpy.try_shutdown()
