# Parameters of the force_estimator node, every one at its default value.
# Use: force_estimator --ros-args --params-file <share>/rover_nodes/config/force_estimator.yaml
force_estimator:
  ros__parameters:
    geometry: fsrl                    # preset (fsrl, lsr1) or geometry parameter file (.yaml), the posture
                                      # estimator's; read-only
    contact_model: exact              # exact | plane, the posture estimator's
    mu_static: 0.6                    # static friction under every wheel, [0.01, 2]
    mu_dynamic: 0.5                   # dynamic friction of a slipping wheel, [0, 2], <= mu_static
    rate_hz: 20.0                     # most wrench / slip / marker updates per second, Hz, [0.1, 100]
    force_arrow_scale_m_per_n: 0.01   # force arrow length per newton, m/N, [1e-5, 1]
    terrain_marker_max_points: 20000  # point budget of the terrain mesh marker (6 per cell), [6, 2000000]
    input_timeout_s: 1.0              # a pose or joint state older than this is stale (ERROR), s, [0.01, 3600]
    stability_warn_margin: 0.3        # rover WARN at a stability margin (3-46) at or below this, [0, 1]
    stability_error_margin: 0.1       # rover ERROR at or below this, [0, 1], <= stability_warn_margin
    diagnostics_period_s: 1.0         # period of the /diagnostics statuses, s, [0.05, 60]
