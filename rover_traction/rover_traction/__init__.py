"""Traction control for rocker-bogie rovers, free of ROS.

Controllers that turn the quasi-static model of :mod:`rover_model` into wheel
torque commands: the thesis's fuzzy slip controller and the PI controller it
is compared with, built by name from one registry; the skid steering that
gives their desired wheel speeds; the closed-loop simulator
(:mod:`rover_traction.simulation`), the tasks (:mod:`rover_traction.tasks`)
and the Monte Carlo evaluation (:mod:`rover_traction.evaluation`), imported
from their modules.  Nothing here imports ROS: the controller's node is
:mod:`rover_nodes.traction_controller_node`.

Public names outside code can rely on::

    from rover_traction import make_controller, CONTROLLER_NAMES, WheelMeasurements, ModelContext
"""

from rover_traction.controller import (ControllerError, ModelContext, TractionController, WheelMeasurements,
                                       ZeroController)
from rover_traction.fuzzy import FuzzyParams, FuzzyTractionController
from rover_traction.pi import PIController, PIParams
from rover_traction.registry import (CONTROLLER_NAMES, CONTROLLERS, ControllerEntry, GainField, controller_entry,
                                     gain_fields, make_controller, params_from_gains)
from rover_traction.steering import desired_wheel_speeds

__all__ = [
    "make_controller", "CONTROLLER_NAMES", "CONTROLLERS", "ControllerEntry", "controller_entry", "GainField",
    "gain_fields", "params_from_gains", "TractionController", "WheelMeasurements", "ModelContext",
    "ControllerError", "ZeroController", "PIController", "PIParams", "FuzzyTractionController", "FuzzyParams",
    "desired_wheel_speeds",
]
