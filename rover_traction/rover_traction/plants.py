"""The rover plants by name: the one table every user of a plant name (``rover-eval --plant``, the sim node's
``plant`` parameter) derives from.

Two plants run a :class:`~rover_traction.tasks.Task` behind one interface: ``quasi_static``, the suite's own model
(:class:`rover_traction.simulation.RoverSimulator`: the posture table and the planar statics along the path), and
``mujoco``, the dynamic plant (:class:`rover_traction.mujoco_plant.MujocoPlant`: rigid bodies and soft contacts).
:func:`plant_factory` gives the callable :func:`rover_traction.simulation.simulate` takes as ``plant``.  The MuJoCo
plant is imported only when it is asked for (MuJoCo and its compiled kernels take a while to load).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from rover_model.errors import RoverModelError

__all__ = ["PlantEntry", "PLANTS", "PLANT_NAMES", "DEFAULT_PLANT", "plant_entry", "plant_factory"]


@dataclass(frozen=True)
class PlantEntry:
    """One plant of the table.

    Attributes
    ----------
    name : str
        Name it is chosen by.
    module, attribute : str
        Where its class is (imported on first use).
    summary : str
        What it is, in a few words.
    """

    name: str
    module: str
    attribute: str
    summary: str


#: Every plant, in the order they are listed to users.
PLANTS: tuple[PlantEntry, ...] = (
    PlantEntry("quasi_static", "rover_traction.simulation", "RoverSimulator",
               "the suite's quasi-static model (posture table and planar statics along the path)"),
    PlantEntry("mujoco", "rover_traction.mujoco_plant", "MujocoPlant",
               "MuJoCo rigid-body dynamics with soft contacts on the terrain's height field"),
)
#: The plant names, in order.
PLANT_NAMES: tuple[str, ...] = tuple(p.name for p in PLANTS)
#: The plant used when none is named.
DEFAULT_PLANT = "quasi_static"


def plant_entry(name: str) -> PlantEntry:
    """The table's entry of a plant name.

    Raises
    ------
    rover_model.errors.RoverModelError
        For a name not in :data:`PLANT_NAMES`.
    """
    for entry in PLANTS:
        if entry.name == name:
            return entry
    raise RoverModelError(f"unknown plant {name!r}; choose one of {', '.join(PLANT_NAMES)}")


def plant_factory(name: str):
    """The plant class of a name, called as ``plant(task, n_trials=, seed=, control_rate_hz=, sensors=,
    randomisation=, hold_start=)`` (the ``plant`` argument of :func:`rover_traction.simulation.simulate`).

    Raises
    ------
    rover_model.errors.RoverModelError
        For a name not in :data:`PLANT_NAMES`.
    """
    entry = plant_entry(name)
    return getattr(importlib.import_module(entry.module), entry.attribute)
