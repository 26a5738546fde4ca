"""Traction control for rocker-bogie rovers, free of ROS.

Controllers that turn the quasi-static model of :mod:`rover_model` into wheel
torque commands: the thesis's torque allocation, and the PI and fuzzy slip
controllers that track it. Nothing here imports ``rclpy`` except the ROS node
module :mod:`rover_traction.traction_controller_node`, which no other module imports.
"""

__all__ = []
