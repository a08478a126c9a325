# Gen 8.5 mother glass: 2200 x 2500 mm, 0.5 mm thick, 6.5 kg (2.38 g/cm^3). A sheet this thin and this large
# hangs between its supports (on the paper's four pins even a 1 m sheet hangs 59 mm: glasstwin sag
# layouts/basic.yaml), so the fork has six tines 400 mm apart (100 mm in from the side edges) with five pads each,
# and every stage a grid of 5 x 5 pins midway between the tines, so that the fork lowers between them (glasstwin
# sag layouts/gen85.yaml gives the sag, stress, ringing and clearance on each: 12.5 mm, 7.5 mm clear). The
# robot turns slower than for smaller glass: the sheet sits 1.6 m from the turret axis. The sheet bends in a run
# (glass.model is 'bending' from generation 8.5): a get waits for it to stop ringing before it retracts, and the
# process chamber's slot valve opens 40 mm (20 mm under the carried sheet's plane, docs/physics.md).
name: gen85
placement: cluster
line:
  input_interval_s: 40
glass:
  generation: 8.5
  thickness_mm: 0.5
  friction: 0.6
  break_force_n: 120
robot:
  arms: 2
  hands: stacked
  hand_size_mm: [2300, 2600]
  reach_mm: 3200
  tines: 6
  tine_span_mm: 2000
  pads_per_tine: 5
  pad_span_mm: 2400
  rotation_speed_dps: 45
  rotation_accel_dps2: 60
chambers:
  - {name: LD, role: loader, pins: [5, 5], pin_span_mm: [1600, 2400]}
  - {name: PC1, role: process, step: 1, process_time_s: 60, slot_mm: 40, pins: [5, 5], pin_span_mm: [1600, 2400]}
  - {name: ULD, role: unloader, pins: [5, 5], pin_span_mm: [1600, 2400]}
observation: compact
