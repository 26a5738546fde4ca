"""Conversions between ROS 2 messages and the rover's numpy data types.

Each message is turned into numpy arrays or :mod:`rover_model` dataclasses once,
at the boundary, so that nothing past it touches ROS.
"""

__all__ = []
