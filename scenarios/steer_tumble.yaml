# Steering the tumble by posture (docs/steering.md): on 10 deg, the controller holds
# the fall line, then is commanded 30 deg off it at 2 s. The loop turns toward the
# side it leans to, so the heading error adds to the lean-equivalent the curvature
# law steers by (the closed, cone-like bend). Fields left out keep the defaults.
name: steer_tumble
duration: 12.0
environment:
  slope_deg: 10.0
contact:
  model: point
integrator:
  scheme: discrete
  time_step: 0.001
initial:
  spin_rate: 3.2
observer:
  enabled: false
steering:
  enabled: true
  family: closed_bend
  u_max_deg: 45.0
  curvature_per_deg: 0.25   # deg/m of turn per deg of bend (docs/steering.md)
  # lean-equivalents per lean, lean rate, heading error, heading rate, integral (rad, s)
  gains: [0.5, 0.3, -0.3, -0.05, -0.05]
  heading_steps:
    - {at: 0.0, heading_deg: 0.0}
    - {at: 2.0, heading_deg: 30.0}
  imu: {module: L01, orientation_noise_deg: 0.5, rate_noise: 0.02, seed: 1}
output:
  log_period: 0.01
  recording: true
