# Balancing the tumble with the predictive bend (docs/steering-predictive.md): the
# hexagon rolls down 10 deg at about the passive tumble's spin from a 5 deg lean
# (passive: it topples within 1.5 s). Every 0.15 s the robot rebuilds its state from a
# noisy IMU on L01 (0.5 deg, 0.02 rad/s; its attitude through a complementary filter)
# and the encoders, simulates 13 held lateral shifts for 1.2 s on its own model, and
# commands the one that keeps the lean smallest. About 25-27 s of CPU per simulated
# second on one core of this workplace's machine (pruned rollouts; 45-56 unpruned).
# Fields left out keep the defaults.
name: balance_predictive
duration: 35.0
environment:
  slope_deg: 10.0
contact:
  model: point
integrator:
  scheme: discrete
  time_step: 0.001
initial:
  spin_rate: 3.2            # rad/s, about the passive tumble's on 10 deg
  lateral_tilt_deg: 5.0
observer:
  enabled: false            # the controller does not use them; they cost run time
steering:
  enabled: true
  mode: predictive
  family: lateral_shift
  u_max_deg: 60.0
  imu: {module: L01, orientation_noise_deg: 0.5, rate_noise: 0.02, seed: 1}
  predictive:
    horizon: 1.2
    decision_period: 0.15
output:
  log_period: 0.01
  recording: false
