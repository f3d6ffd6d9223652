# The heading step with the workbench's best heading controller, the predictive bend
# (docs/steering-predictive.md, "Heading by a lean reference"): on 10 deg, from upright,
# it holds the fall line, then is commanded 30 deg off it at 2 s. Every 0.15 s the robot
# rebuilds its state from a noisy IMU on L01 (0.5 deg, 0.02 rad/s) and the encoders,
# simulates 13 held lateral shifts for 1.2 s on its own model and commands the one whose
# lean from the vertical stays nearest the lean that turns it to the command (the turn
# law, at 1 /s of the heading error, within 2 deg). The bench task
# predictive_heading_step (studies/steering_runs.py); a test checks the two agree. About
# 25-30 s of CPU per simulated second on one core. Fields left out keep the defaults.
name: steer_predictive
duration: 12.0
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
  heading_steps:
    - {at: 0.0, heading_deg: 0.0}
    - {at: 2.0, heading_deg: 30.0}
  predictive:
    horizon: 1.2
    decision_period: 0.15
    lean_from: vertical     # the lean that turns the loop off the fall line
    turn_gain: 1.0          # 1/s: the turn asked for per rad of heading error
    turn_lean_max_deg: 2.0  # deg, the largest lean asked for to turn
output:
  log_period: 0.01
  recording: false
