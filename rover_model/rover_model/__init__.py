"""rover_model: ROS-free physics of rocker-bogie planetary rovers (after H. Hacot, MIT 1998).

Public names outside code can rely on::

    from rover_model import Terrain, RoverGeometry, solve_posture, stability_margin

* :class:`~rover_model.terrain.Terrain` - the ground as an altitude grid joined by planes (thesis 2.4.2), with
  constructors in :mod:`rover_model.terrain` (flat, slope, step, ditch, step_then_slope, mars_platform,
  random_rough, from_file).
* :class:`~rover_model.geometry.RoverGeometry` - the kinematic parameters of Appendix A and the mass distribution
  of 3.2.2; presets with :func:`~rover_model.geometry.preset` (``"fsrl"``, ``"lsr1"``).
* :func:`~rover_model.kinematics.solve_posture` / :func:`~rover_model.kinematics.solve_posture_batch` - the 3-D
  inverse kinematics of 2.4.5-2.4.6.
* :func:`~rover_model.stability.stability_margin` - the margins of 3.5.1 from a posture.
* :func:`~rover_model.statics.solve_statics` - the quasi-static 3-D force analysis and the optimal wheel torque
  distribution of chapter 3; :func:`~rover_model.statics.planar_response` - the rover's response to given wheel
  torques (4.2).

Units are SI and frames REP 103 throughout; wheel order is rear right, middle right, front right, rear left,
middle left, front left.
"""

from rover_model.errors import (GeometryError, OffMapError, PostureError, RoverModelError, StaticsError,
                                TerrainError)
from rover_model.geometry import RoverGeometry, preset
from rover_model.kinematics import (WHEEL_NAMES, Posture, PostureBatch, PostureStatus, solve_posture,
                                    solve_posture_batch)
from rover_model.mass import Manipulator, MassDistribution, PointMass
from rover_model.stability import StabilityMargins, stability_margin
from rover_model.statics import RoverResponse, StaticsResult, planar_response, solve_statics
from rover_model.terrain import Terrain

__all__ = [
    "Terrain", "RoverGeometry", "preset", "solve_posture", "solve_posture_batch", "stability_margin",
    "StabilityMargins", "solve_statics", "StaticsResult", "planar_response", "RoverResponse", "Posture", "PostureBatch", "PostureStatus", "WHEEL_NAMES", "MassDistribution",
    "Manipulator", "PointMass", "RoverModelError", "GeometryError", "TerrainError", "OffMapError", "PostureError",
    "StaticsError",
]
