"""Traction control for rocker-bogie rovers, free of ROS.

Controllers that turn the quasi-static model of :mod:`rover_model` into wheel
torque commands: the thesis's torque allocation, and the PI and fuzzy slip
controllers that track it, the closed-loop simulator and the Monte Carlo
evaluation. Nothing here imports ROS: the controller's node is
:mod:`rover_nodes.traction_controller_node`.
"""

__all__ = []
