# The seed paper's extension experiment (the default layout): a two-hand stacked robot with a
# loader, one 30 s process chamber and an unloader. The process chamber is the bottleneck, so the
# swap sequence (take the processed glass with one hand, put the next one with the other) is the
# schedule to beat.
name: extension
placement: cluster
line:
  input_interval_s: 20
glass:
  size_mm: [1000, 1000]
  thickness_mm: 0.5
  mass_kg: 1.2
  friction: 0.6
robot:
  arms: 2
  hands: stacked
  rotation_speed_dps: 90
chambers:
  - {name: LD, role: loader}
  - {name: PC1, role: process, step: 1, process_time_s: 30}
  - {name: ULD, role: unloader}
observation: compact
