# From snake to wheel (README, "From snake to wheel"): COBRA lies open on its side on a
# 10 degree slope, head uphill; the mode supervisor curls it into the hexagon, latches
# head to tail, leans the loop downhill until it tips, and returns to the hexagon as
# it rolls into a steady tumble. Fields left out keep the defaults of cobra_drake.config.
name: latch_and_tumble
duration: 10.0
environment:
  slope_deg: 10.0
  gravity: earth
contact:
  model: point
integrator:
  scheme: discrete
  time_step: 0.001
controller:           # stiffer than the paper scenario: the curl lifts half the robot,
  kp: 80.0            # and the head must reach the socket within the latch tolerance
  ki: 0.0             # no integral: with the gearmotor's friction and reflected inertia
  kd: 2.0             # it winds up and hunts (README, "Actuators"); ki: 60 was needed
                      # only by the bare clamp (model.actuator.preset: clamp)
maneuver:
  enabled: true
  commands:
    - {mode: curling, at: 0.3}      # s; starts lying still
    - {mode: initiating, at: 0.3}   # as soon as latched
    # - {mode: unlatching, at: 9.0} # uncomment to open the loop again
  fold_deg: 80.0
  fold_duration: 1.0
  lift_duration: 2.0
  approach_offset: 0.08
  insert_duration: 0.6
  latch_tolerance: 0.01             # m
  latch_angle_tolerance_deg: 5.0
  engagement_time: 0.3
  shift_vertex_deg: 30.0            # J07, J01 (hexagon 60)
  shift_opposite_deg: 85.0          # J05, J11
  shift_duration: 0.6
  return_spin: 1.0                  # rad/s of the bottom side
  return_duration: 0.3
output:
  log_period: 0.001
  recording: true
  recording_fps: 30.0
