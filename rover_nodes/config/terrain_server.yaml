# Parameters of terrain_server (ros2 run rover_nodes terrain_server --ros-args --params-file <this file>).
terrain_server:
  ros__parameters:
    # A named course of rover_model.courses (the README's table) or a terrain file (.npz, .npy, .csv, .yaml).
    terrain: step_then_slope
    # Grid spacing of the named terrains and of files that do not state their own, m, in (0.001, 1.0].
    spacing_m: 0.025
    # Seed of the rough terrain, >= 0.
    seed: 0
    # Header frame of the cloud (read-only).
    frame_id: map
