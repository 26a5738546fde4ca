# Rover geometry preset "fsrl": MIT/FSRL lab rover (thesis chapter 5), SI units.
# Generated from rover_model.geometry.preset("fsrl"); which numbers are published and which derived is documented
# in rover_model/rover_model/geometry.py. Load with RoverGeometry.load_yaml or pass to a node with --params-file.
/**:
  ros__parameters:
    geometry:
      name: fsrl
      l1_m: 0.15389350213702982
      l2_m: 0.12484879855248908
      l3_m: 0.06797648490470803
      l4_m: 0.11308060178474466
      alpha_rad: 1.3034759497517314
      beta_rad: 1.5008022872921751
      track_width_m: 0.2902
      wheel_radius_m: 0.05
      wheel_width_m: 0.04
      bogie_limit_rad: 1.2217304763960306
      rocker_limit_rad: 0.8726646259971648
      max_wheel_torque_nm: 0.7061551814226045
      mass:
        body_mass_kg: 2.5
        body_com_m:
        - 0.068
        - 0.0
        - 0.02
        wheel_mass_kg: 0.3
        rocker_mass_kg: 0.3
        bogie_mass_kg: 0.2
        manipulator:
          enabled: false
