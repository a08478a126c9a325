# The two-step cluster with chambers that fail: each deposition chamber fails on average every 2 h
# and takes about 10 minutes to repair (exponential), and a glass inside a failing chamber is held
# and resumes after the repair. While one chamber is down the other carries the step alone, and a
# fixed sequence that waits for the failed one stalls. What makes it hard: re-routing around a fault.
# Long runs (several hours) are needed for the figures to settle.
name: faults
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
  - {name: DEP1, role: process, step: 2, process_time_s: 60, mtbf_h: 2, mttr_min: 10, angle_deg: 144}
  - {name: DEP2, role: process, step: 2, process_time_s: 60, mtbf_h: 2, mttr_min: 10, angle_deg: 216}
  - {name: ULD, role: unloader, angle_deg: 288}
observation: compact
