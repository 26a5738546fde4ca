"""Each node's ``config/<node>.yaml`` lists exactly its parameters (``PARAMETERS``) at their defaults and types.

The parameter files are what ``ros2 run ... --params-file`` and the stack load; a name, default or type that
differs from the node's table is a second copy that disagrees.  Nested YAML keys are the dotted names
(``pi: {kp_nm_s_per_rad: ...}`` is ``pi.kp_nm_s_per_rad``), as ROS reads them.
"""

import importlib
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.ros   # the node modules import rclpy

CONFIG = Path(__file__).resolve().parents[2] / "rover_nodes" / "config"
NODES = ("sim", "terrain_server", "traction_controller", "posture_estimator", "force_estimator")


def _flat(mapping, prefix=""):
    out = {}
    for key, value in mapping.items():
        name = f"{prefix}.{key}" if prefix else key
        out.update(_flat(value, name) if isinstance(value, dict) else {name: value})
    return out


def test_every_parameter_file_belongs_to_a_node():
    assert sorted(p.stem for p in CONFIG.glob("*.yaml")) == sorted(NODES)


@pytest.mark.parametrize("node", NODES)
def test_parameter_file_lists_every_parameter_at_its_default(node):
    table = importlib.import_module(f"rover_nodes.{node}_node").PARAMETERS
    listed = _flat(yaml.safe_load((CONFIG / f"{node}.yaml").read_text())[node]["ros__parameters"])
    assert sorted(listed) == sorted(table.names), "the file's names are not the node's"
    for spec in table:
        value = listed[spec.name]
        assert value == spec.default and type(value) is type(spec.default), (
            f"{node}.yaml: {spec.name} = {value!r} ({type(value).__name__}); the node's default is "
            f"{spec.default!r} ({type(spec.default).__name__})")
        assert spec.refusal(value) == "", spec.name
        descriptor = spec.descriptor()
        assert descriptor.description, spec.name
        for r in (*descriptor.floating_point_range, *descriptor.integer_range):
            assert r.from_value <= value <= r.to_value, spec.name
