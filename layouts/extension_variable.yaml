# The extension cell with process times that vary from glass to glass (gamma, CV 0.3, clipped to
# 15-60 s). A fixed sequence no longer knows when the chamber will be done: the swap sequence parks
# its next glass in front of the chamber and waits, while the loader behind it stops; waiting at the
# loader instead keeps input flowing but leaves the chamber idle. What makes it hard: when to commit.
name: extension_variable
placement: cluster
line:
  input_interval_s: 20
  input_jitter_s: 4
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
  - {name: PC1, role: process, step: 1, process_time_s: 30, process_time_cv: 0.3, process_time_min_s: 15, process_time_max_s: 60}
  - {name: ULD, role: unloader}
observation: compact
