# A three-step cell a new user might write: a 20 s clean, a 60 s deposition served by two parallel
# chambers, a 25 s anneal, and a stacked two-hand robot. The parallel chambers halve the middle step's
# workload, so the three steps, the robot and the input interval all come close to the bottleneck,
# and the rules part ways on which glass to move first.
name: three_step
placement: cluster
line:
  input_interval_s: 30
glass:
  size_mm: [1000, 1000]
  thickness_mm: 0.5
  mass_kg: 1.2
robot:
  arms: 2
  hands: stacked
  rotation_speed_dps: 120
  rotation_accel_dps2: 240
chambers:
  - {name: LD, role: loader}
  - {name: CLN, role: process, step: 1, process_time_s: 20}
  - {name: DEP1, role: process, step: 2, process_time_s: 60}
  - {name: DEP2, role: process, step: 2, process_time_s: 60}
  - {name: ANL, role: process, step: 3, process_time_s: 25}
  - {name: ULD, role: unloader}
observation: compact
