# The mission's case (docs/terrain.md): COBRA on a 30 degree lunar crater slope strewn
# with half-buried rocks, starting as the real robot does: latched and standing, it
# shifts its CoM downhill to tip into the tumble and returns to the hexagon once
# rolling. `cobra-drake simulate scenarios/crater_slope.yaml --out out/crater_slope`;
# `cobra-drake terrain-study scenarios/crater_slope.yaml --grid "slope=4,8,16,24,30;gravity=earth,moon" --seeds 20 --out out/crater_study`.
# Fields left out keep the defaults of cobra_drake.config.
name: crater_slope
duration: 10.0
environment:
  slope_deg: 30.0
  gravity: moon
  terrain:
    seed: 0
    start: -1.0           # m along the fall line; the lane holds the start
    length: 100.0         # m: the loop covers tens of metres in 10 s on steep slopes
    width: 3.0            # m across the slope
    rocks:
      density: 1.67       # per m^2: about 500 rocks over the 100 m x 3 m lane
      shape: ellipsoid    # ellipsoid | box
      size: {mean: 0.12, spread: 0.4, law: lognormal}   # m across; our choice, see docs
      height_ratio: 0.6   # whole height / size
      buried: 0.5         # half the height below the ground
      clear_start: 1.0    # m around the start kept free
contact:
  model: point            # point | hydroelastic (compliant terrain, rigid shells)
initial:
  spin_rate: 0.0          # standing still
maneuver:
  enabled: true
  start: standing
  commands:
    - {mode: initiating, at: 0.2}   # s
output:
  log_period: 0.001
  recording: true
