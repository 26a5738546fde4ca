"""ROS 2 nodes that simulate a rocker-bogie rover and run its traction control.

The nodes wrap the ROS-free :mod:`rover_model` and :mod:`rover_traction`
libraries; message conversion lives in :mod:`rover_msgs_py`.
"""

__all__ = []
