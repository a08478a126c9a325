# Gen 6 mother glass: 1500 x 1850 mm, 0.5 mm thick, about 3.3 kg (2.38 g/cm^3). The larger sheet
# puts the stages farther out, lengthens every stroke and raises the friction demand of each turn
# (the glass sits at a larger radius), so the robot runs slower than for 1 m glass.
name: gen6
placement: cluster
line:
  input_interval_s: 30
glass:
  size_mm: [1500, 1850]
  thickness_mm: 0.5
  mass_kg: 3.3
  friction: 0.6
  break_force_n: 90
robot:
  arms: 2
  hands: stacked
  rotation_speed_dps: 60
  rotation_accel_dps2: 90
  reach_mm: 3000
chambers:
  - {name: LD, role: loader}
  - {name: PC1, role: process, step: 1, process_time_s: 40}
  - {name: ULD, role: unloader}
observation: compact
