# Gen 10.5 mother glass: 2940 x 3370 mm, 0.5 mm thick, 11.8 kg (2.38 g/cm^3), the largest sheet made. The fork
# has eight tines 390 mm apart (105 mm in from the side edges) with six pads each, every stage a grid of 7 x 6
# pins midway between the tines (glasstwin sag layouts/gen105.yaml gives the sag, stress and ringing on each).
# The stages stand 5.9 m from the turret axis, so every stroke is close to 4 m and the robot turns slowly. The
# sheet bends in a run (glass.model 'bending'), and the process chamber's slot valve opens 40 mm.
name: gen105
placement: cluster
line:
  input_interval_s: 60
glass:
  generation: 10.5
  thickness_mm: 0.5
  friction: 0.6
  break_force_n: 200
robot:
  arms: 2
  hands: stacked
  hand_size_mm: [3050, 3450]
  reach_mm: 4000
  tines: 8
  tine_span_mm: 2730
  pads_per_tine: 6
  pad_span_mm: 3150
  rotation_speed_dps: 30
  rotation_accel_dps2: 30
  extension_speed_mm_s: 1000
chambers:
  - {name: LD, role: loader, pins: [7, 6], pin_span_mm: [2340, 3150]}
  - {name: PC1, role: process, step: 1, process_time_s: 90, slot_mm: 40, pins: [7, 6], pin_span_mm: [2340, 3150]}
  - {name: ULD, role: unloader, pins: [7, 6], pin_span_mm: [2340, 3150]}
observation: compact
