# An inline cell: chambers in two rows along a linear track; the robot travels along the track
# and turns to face the left or right row. Loader and unloader at the two ends of the left row,
# two process steps in between.
name: inline
placement: inline
line:
  input_interval_s: 25
glass:
  size_mm: [1000, 1000]
  thickness_mm: 0.5
  mass_kg: 1.2
robot:
  arms: 2
  hands: stacked
  travel_speed_mm_s: 1500
chambers:
  - {name: LD, role: loader, track_position_mm: 0, side: left}
  - {name: PC1, role: process, step: 1, process_time_s: 25, track_position_mm: 0, side: right}
  - {name: PC2, role: process, step: 2, process_time_s: 25, track_position_mm: 1500, side: right}
  - {name: ULD, role: unloader, track_position_mm: 1500, side: left}
observation: compact
