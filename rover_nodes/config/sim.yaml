# Parameters of the rover simulator node `sim` (rover_nodes/sim_node.py), every one at its default.
# Use: ros2 run rover_nodes sim --ros-args --params-file \
#        $(ros2 pkg prefix rover_nodes)/share/rover_nodes/config/sim.yaml
# Setting a model parameter at run time restarts the trial on the new model; start_paused is read-only.
sim:
  ros__parameters:
    # --- model (a change builds a new simulator and restarts the trial)
    scenario: "step_then_slope"     # a task of rover_traction.tasks.TASK_NAMES (flat, slope18, step_then_slope, ...)
    custom_slope_deg: 20.0          # custom scenario: slope after the step, degrees, in [0, 45] (0: none)
    custom_step_height_m: 0.0762    # custom scenario: step height, m, in [0, 0.3] (0: none)
    geometry: "fsrl"                # rover geometry preset: fsrl (MIT/FSRL lab rover) or lsr1 (JPL LSR-1)
    mu_static: 0.0                  # static friction coefficient, in [0, 5] (0: the scenario's own)
    mu_dynamic: 0.0                 # dynamic friction coefficient, <= mu_static, in [0, 5] (0: the scenario's own)
    seed: 0                         # seed of the randomisation and of the sensor noise, in [0, 2147483647]
    randomise: false                # true: friction, start and motors randomised around nominal; false: nominal rover
    tach_noise_sd_rad_s: 0.01       # tachometer noise standard deviation, rad/s, in [0, 10]
    tach_resolution_rad_s: 0.005    # tachometer quantisation step, rad/s, in [0, 1] (0: none)
    tach_rate_hz: 100.0             # tachometer sample rate, Hz, in [1, 10000] (held in between)
    pot_noise_sd_rad: 0.002         # suspension potentiometer noise standard deviation, rad, in [0, 0.5]
    accel_noise_sd_m_s2: 0.02       # accelerometer noise standard deviation, m/s^2, in [0, 10]
    control_rate_hz: 100.0          # control (and integration) rate, Hz, in [1, 1000]
    # --- pacing (applied at once)
    real_time_factor: 1.0           # real-time mode: simulated seconds per wall second, in [0.01, 100]
    lockstep: false                 # true: step on each command; false: on a steady wall-clock timer
    command_timeout_s: 0.1          # commands older than this (simulated s) give zero torques, in [0.001, 10]
    lockstep_timeout_s: 1.0         # lockstep: wall s to wait for an answer before a zero-torque step, in [0.001, 60]
    on_finish: "hold"               # at the trial's end: hold (stop, keep reporting) or reset (restart the trial)
    clock_period_s: 0.0             # simulated s between /clock messages (0: every step), in [0, 1]
    # --- start-up (read-only)
    start_paused: false             # start paused; resume with /sim/pause (std_srvs/srv/SetBool, data false)
