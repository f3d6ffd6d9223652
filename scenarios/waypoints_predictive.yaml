# The waypoint course with the workbench's best path controller, the predictive bend
# steered along a spline (docs/steering-predictive.md, "The waypoint course along a
# path"): three waypoints over 40 m downhill and 8 m across on 10 deg, each to pass
# within 1 m. The heading command is the bearing to the point 6 m along the spline
# past the nearest point on it, and its rate is fed forward to the lean reference
# (the heading step's predictive bend otherwise, scenarios/steer_predictive.yaml). The
# bench task predictive_waypoints_spline_rate (studies/steering_runs.py); a test checks
# the two agree. About 20-30 min of CPU for the 45 s. Fields left out keep the defaults.
name: waypoints_predictive
duration: 45.0
environment:
  slope_deg: 10.0
contact:
  model: point
integrator:
  scheme: discrete
  time_step: 0.001
initial:
  spin_rate: 3.2            # rad/s, about the passive tumble's on 10 deg
  lateral_tilt_deg: 0.0
observer:
  enabled: false            # the controller does not use them; they cost run time
steering:
  enabled: true
  mode: predictive
  family: lateral_shift
  u_max_deg: 60.0
  imu: {module: L01, orientation_noise_deg: 0.5, rate_noise: 0.02, seed: 1}
  waypoints: [[13.0, 4.0], [27.0, 0.0], [40.0, 8.0]]   # m: x downhill, y across
  waypoint_radius: 1.0      # m
  waypoint_path: spline     # a natural cubic spline through the waypoints
  waypoint_lookahead: 6.0   # m along it
  predictive:
    horizon: 1.2
    decision_period: 0.15
    lean_from: vertical
    turn_gain: 1.0
    turn_lean_max_deg: 2.0
    command_rate_feedforward: true   # the spline's command turns as the loop goes
output:
  log_period: 0.01
  recording: false
