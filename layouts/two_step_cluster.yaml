# A two-step cluster tool: a 20 s clean step and a slow 60 s deposition step served by two
# parallel chambers, with an opposed two-hand robot (hands 180 degrees apart). The parallel
# chambers halve the slow step's workload, so the robot and the input interval compete as the
# bottleneck.
name: two_step_cluster
placement: cluster
line:
  input_interval_s: 30
glass:
  size_mm: [1000, 1000]
  thickness_mm: 0.5
  mass_kg: 1.2
robot:
  arms: 2
  hands: opposed
  rotation_speed_dps: 120
  rotation_accel_dps2: 240
chambers:
  - {name: LD, role: loader, angle_deg: 0}
  - {name: CLN, role: process, step: 1, process_time_s: 20, angle_deg: 72}
  - {name: DEP1, role: process, step: 2, process_time_s: 60, angle_deg: 144}
  - {name: DEP2, role: process, step: 2, process_time_s: 60, angle_deg: 216}
  - {name: ULD, role: unloader, angle_deg: 288}
observation: compact
