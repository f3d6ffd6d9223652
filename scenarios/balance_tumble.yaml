# Balancing the tumble by posture (docs/steering.md): the hexagon rolls down 10 deg
# at about the passive tumble's spin, starting with a 5 deg lean (passive: it topples
# within a second); the tumbling controller (steering:) steers into the lean with the
# closed (cone-like) bend: the curvature law asks for the turn whose centrifugal effect
# holds the lean at the loop's speed, seeing only a noisy IMU on L01 and the encoders.
# A sideways kick at 6 s tests the recovery. Fields left out keep the defaults.
name: balance_tumble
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
  lateral_tilt_deg: 5.0
kicks:
  - {start: 6.0, duration: 0.05, magnitude: 30.0, module: top}   # N peak, along the loop normal
observer:
  enabled: false            # the controller does not use them; they cost run time
steering:
  enabled: true
  family: closed_bend
  u_max_deg: 45.0
  curvature_per_deg: 0.25   # deg/m of turn per deg of bend (docs/steering.md)
  gains: [0.5, 0.3, 0.0, 0.0, 0.0]   # lean-equivalents per lean (rad), lean rate (rad/s)
  imu: {module: L01, orientation_noise_deg: 0.5, rate_noise: 0.02, seed: 1}
output:
  log_period: 0.01
  recording: true
