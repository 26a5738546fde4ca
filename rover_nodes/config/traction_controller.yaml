# Parameters of the traction_controller node (package rover_nodes), every one at its default.
# Units are in the names; ranges and meanings: `ros2 param describe /traction_controller <name>` or the
# docstring of rover_nodes/traction_controller_node.py (its PARAMETERS).
#
#   ros2 run rover_nodes traction_controller --ros-args \
#     --params-file $(ros2 pkg prefix rover_nodes)/share/rover_nodes/config/traction_controller.yaml
#
# use_sim_time (declared by every node) is not listed: set it to true when a simulator publishes /clock.
traction_controller:
  ros__parameters:
    controller: fuzzy            # a name of rover_traction.registry.CONTROLLER_NAMES; settable at run time
    geometry: fsrl               # preset (fsrl | lsr1) or geometry parameter file
    default_speed_m_s: 0.025     # desired speed before any /cmd_vel (0.5 rad/s on 0.05 m wheels)
    cmd_vel_timeout_s: 0.0       # 0: a /cmd_vel holds until the next
    control_period_s: 0.01       # nominal period, for the step of a restart
    max_period_s: 0.1            # longer gaps between sample stamps restart the controller
    joint_states_timeout_s: 0.5  # zero torque when the last valid sample is older (steady clock)
    diagnostics_period_s: 1.0    # read-only
    pi:
      kp_nm_s_per_rad: 0.5
      ki_nm_per_rad: 1.0
      max_torque_nm: 0.7061551814226043  # 100 oz-in, the lab rover's motors
      anti_windup: conditional   # conditional | back_calculation | none
      tracking_time_s: 0.0       # 0: Kp / Ki
    fuzzy:
      tau_0_nm: 0.01
      omega_0_rad_s: 0.1
      max_torque_nm: 0.7061551814226043  # 100 oz-in
