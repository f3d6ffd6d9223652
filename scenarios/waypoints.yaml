# A course of three waypoints over 40 m downhill and 8 m across on 10 deg
# (docs/steering.md): the controller steers toward the next waypoint from its own
# dead-reckoned position (spin x rolling radius along the estimated heading).
name: waypoints
duration: 45.0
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
  waypoints: [[13.0, 4.0], [27.0, 0.0], [40.0, 8.0]]   # m: x downhill, y across
  waypoint_radius: 1.0
  # straight at the next waypoint; legs or spline steer along a path through them
  waypoint_path: pursuit
  imu: {module: L01, orientation_noise_deg: 0.5, rate_noise: 0.02, seed: 1}
output:
  log_period: 0.01
  recording: false
