# The seed paper's basic experiment: a one-hand transfer robot between a loader and an unloader.
# Glass arrives every 20 s; the robot gets it at the loader, turns and puts it at the unloader.
# With no process step the cell is bound by the input interval (180 glass per hour).
name: basic
placement: cluster
line:
  input_interval_s: 20
glass:
  size_mm: [1000, 1000]
  thickness_mm: 0.5
  mass_kg: 1.2
  friction: 0.6
robot:
  arms: 1
  rotation_speed_dps: 90
chambers:
  - {name: LD, role: loader}
  - {name: ULD, role: unloader}
observation: full
