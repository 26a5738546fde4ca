"""The plant table: names, lazy classes, and the error for an unknown name."""

from __future__ import annotations

import pytest

from rover_model.errors import RoverModelError
from rover_traction.plants import DEFAULT_PLANT, PLANT_NAMES, PLANTS, plant_entry, plant_factory
from rover_traction.simulation import RoverSimulator


def test_names_and_classes():
    assert PLANT_NAMES == ("quasi_static", "mujoco") and DEFAULT_PLANT in PLANT_NAMES
    assert plant_factory("quasi_static") is RoverSimulator
    from rover_traction.mujoco_plant import MujocoPlant
    assert plant_factory("mujoco") is MujocoPlant
    assert [plant_entry(name) for name in PLANT_NAMES] == list(PLANTS)


def test_unknown_plant_names_the_choices():
    with pytest.raises(RoverModelError, match="unknown plant 'gazebo'; choose one of quasi_static, mujoco"):
        plant_factory("gazebo")
