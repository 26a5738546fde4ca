"""The posture of a rover at each new estimate of its body pose, solved as the posture estimator solves it.

A pose estimate (``/posture``: body centre and orientation) carries no suspension angles or contacts; a node that
needs the full posture solves it again on the terrain with :func:`rover_model.body_pose.solve_posture_at_body`,
heading from the orientation (:func:`rover_model.attitude.yaw_roll_pitch_rad`), starting from the previous
solution's wheel-to-body offset as the posture estimator starts.  The posture is deterministic for a pose, a
terrain and a contact model except where a wheel climbs a step and several postures share one body position:
there both follow the branch continuous with their previous pose.  :class:`PoseTracker` solves again only when the
terrain, the pose or the contact model changed.
"""

from __future__ import annotations

import numpy as np

from rover_model.attitude import yaw_roll_pitch_rad
from rover_model.body_pose import solve_posture_at_body
from rover_model.errors import OffMapError, RoverModelError
from rover_model.geometry import RoverGeometry
from rover_model.kinematics import Posture
from rover_model.terrain import Terrain

__all__ = ["PoseTracker"]


class PoseTracker:
    """The posture at the newest body pose on the newest terrain.

    Parameters
    ----------
    geometry : rover_model.geometry.RoverGeometry

    Attributes
    ----------
    posture : rover_model.kinematics.Posture or None
        The posture of the last pose given, None before one or when it has none.
    fault : str
        Why there is no posture (off the map, no solution); ``''`` when there is one.
    solves : int
        Postures solved so far.
    """

    def __init__(self, geometry: RoverGeometry) -> None:
        self.geometry = geometry
        self.posture: Posture | None = None
        self.fault = ""
        self.solves = 0
        self._key = None
        self._offset_m = None

    def update(self, terrain: Terrain, position_m, quaternion_xyzw, contact: str = "exact") -> bool:
        """Solve the posture of a body pose unless it is the last one solved; whether a solve happened.

        Parameters
        ----------
        terrain : rover_model.terrain.Terrain
        position_m : array_like, shape (3,)
            Body centre in the map, m (z is not used).
        quaternion_xyzw : array_like, shape (4,)
            Body orientation; its heading is used.
        contact : {"exact", "plane"}
            Contact model.

        Returns
        -------
        bool
            True when the posture (or the fault) is new.
        """
        position = np.asarray(position_m, dtype=np.float64)
        quaternion = np.asarray(quaternion_xyzw, dtype=np.float64)
        key = (terrain.fingerprint, position.tobytes(), quaternion.tobytes(), contact)
        if key == self._key:
            return False
        self._key, self.posture = key, None
        try:
            yaw = float(yaw_roll_pitch_rad(quaternion)[0])
            solution = solve_posture_at_body(terrain, self.geometry, float(position[0]), float(position[1]), yaw,
                                             contact=contact, offset_guess_m=self._offset_m)
        except OffMapError as error:
            self.fault = f"posture off the map: {error}"
        except RoverModelError as error:
            self.fault = f"no posture solution: {error}"
        else:
            self.posture, self.fault, self._offset_m = solution.posture, "", solution.offset_m
            self.solves += 1
        return True
