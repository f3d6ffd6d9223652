# A rough hillside on Earth (docs/terrain.md): 16 degrees, half-buried rocks and grooves
# across the slope, standing start. `cobra-drake simulate scenarios/rocky_hill.yaml --out out/rocky_hill`.
name: rocky_hill
duration: 10.0
environment:
  slope_deg: 16.0
  gravity: earth
  terrain:
    seed: 0
    length: 100.0
    width: 3.0
    rocks:
      density: 0.8
      shape: box
      size: {mean: 0.1, spread: 0.4, law: lognormal}
      height_ratio: 0.5
      buried: 0.4
    cracks:
      enabled: true
      first: 2.0                                         # m downhill of the start
      width: {mean: 0.12, spread: 0.3, law: lognormal}   # m along the fall line
      depth: {mean: 0.05, spread: 0.3, law: lognormal}   # m
      spacing: {mean: 4.0, law: exponential}             # m between cracks
contact:
  model: point
initial:
  spin_rate: 0.0
maneuver:
  enabled: true
  start: standing
  commands:
    - {mode: initiating, at: 0.2}
output:
  log_period: 0.001
  recording: true
