# The three-step cell of three_step.yaml as it runs in a fab: the two parallel deposition chambers vary by 10 %
# from glass to glass and fail about once an hour each, for 10 minutes; the anneal varies by 5 %. A cell a new
# user might write to see whether a dispatcher keeps up when the future is uncertain.
name: three_step_faults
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
  - {name: DEP1, role: process, step: 2, process_time_s: 60, process_time_cv: 0.1, mtbf_h: 1, mttr_min: 10}
  - {name: DEP2, role: process, step: 2, process_time_s: 60, process_time_cv: 0.1, mtbf_h: 1, mttr_min: 10}
  - {name: ANL, role: process, step: 3, process_time_s: 25, process_time_cv: 0.05}
  - {name: ULD, role: unloader}
observation: compact
