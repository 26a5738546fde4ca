# Rover geometry preset "lsr1": JPL LSR-1 (thesis 2.2.3), SI units.
# Generated from rover_model.geometry.preset("lsr1"); which numbers are published and which derived is documented
# in rover_model/rover_model/geometry.py. Load with RoverGeometry.load_yaml or pass to a node with --params-file.
/**:
  ros__parameters:
    geometry:
      name: lsr1
      l1_m: 0.3564495055404061
      l2_m: 0.32538678906802593
      l3_m: 0.17822475277020305
      l4_m: 0.32538678906802593
      alpha_rad: 1.6621806977655855
      beta_rad: 1.6621806977655855
      track_width_m: 0.6
      wheel_radius_m: 0.1
      wheel_width_m: 0.1
      bogie_limit_rad: 1.2217304763960306
      rocker_limit_rad: 0.8726646259971648
      max_wheel_torque_nm: 2.0
      mass:
        body_mass_kg: 3.2
        body_com_m:
        - 0.12
        - 0.0
        - 0.03
        wheel_mass_kg: 0.35
        rocker_mass_kg: 0.25
        bogie_mass_kg: 0.1
        manipulator:
          enabled: true
          base_position_m:
          - 0.2
          - 0.0
          - 0.05
          upper_arm_length_m: 0.35
          forearm_length_m: 0.35
          upper_arm_mass_kg: 0.45
          forearm_mass_kg: 0.35
          tool_mass_kg: 0.2
          held_sample_mass_kg: 0.0
          joint_angles_rad:
          - 0.0
          - 0.3
          - -2.2
