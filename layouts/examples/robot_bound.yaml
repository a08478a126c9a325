# A cell bound by its robot, not by its chambers or its input: three parallel 30 s chambers (count: 3) and
# glass every 10 s, so the ceiling's bottleneck is the robot's gets, puts and turns (17.8 s per glass at
# 90 deg/s). A speed split test here shows a faster turn moving more glass, until the glass slips and breaks:
#   glasstwin sweep layouts/examples/robot_bound.yaml --set robot.rotation_speed_dps=30,45,60,90,120,150,180,240
name: robot_bound
placement: cluster
line:
  input_interval_s: 10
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
  - {name: PC1, role: process, step: 1, process_time_s: 30, count: 3}
  - {name: ULD, role: unloader}
observation: compact
