# Parameters of the posture_estimator node, every one at its default value.
# Use: posture_estimator --ros-args --params-file <share>/rover_nodes/config/posture_estimator.yaml
posture_estimator:
  ros__parameters:
    geometry: fsrl                  # preset (fsrl, lsr1) or geometry parameter file (.yaml); read-only
    contact_model: exact            # exact | plane
    rate_hz: 20.0                   # most estimates per second, Hz, [0.1, 1000]
    suspension_warn_rad: 0.05       # WARN above this suspension disagreement, rad, [0, pi]
    tilt_warn_rad: 0.05             # WARN above this tilt disagreement, rad, [0, pi]
    odom_timeout_s: 1.0             # stale odometry (ERROR) / measurements not compared beyond this, s
    odom_origin_in_map: [0.0, 0.0, 0.0]   # pose [x_m, y_m, yaw_rad] of the odom frame in map
    diagnostics_period_s: 1.0       # period of the /diagnostics status, s, [0.05, 60]
    imu_time_constant_s: 0.5        # accelerometer low-pass time constant, s, [0, 60] (0: none)
    imu_static_tolerance_m_s2: 0.5  # tilt compared while | |f| - g | is within this, m/s^2
    gravity_m_s2: 9.80665           # magnitude of gravity, m/s^2, [0.1, 100]
