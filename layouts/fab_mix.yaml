# Everything at once, as on a fab floor: a fixed arrival schedule (110 glasses per hour with jitter),
# varying coat times (CV 0.25), a 10 s residency limit after coating, two parallel bake chambers
# cleaned for 120 s every 3 glasses, and faults (MTBF 3 h, MTTR 8 min; a glass in a failing coater
# is scrapped). What makes it hard: every rule above at once, with a queue building upstream when
# the cell falls behind.
name: fab_mix
placement: cluster
line:
  arrivals_per_h: 110
  input_jitter_s: 5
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
  - {name: COAT, role: process, step: 1, process_time_s: 25, process_time_cv: 0.25, process_time_min_s: 12, process_time_max_s: 50, max_wait_s: 10, mtbf_h: 3, mttr_min: 8, on_fault: scrap, angle_deg: 72}
  - {name: BAKE1, role: process, step: 2, process_time_s: 45, clean_every: 3, clean_time_s: 120, angle_deg: 144}
  - {name: BAKE2, role: process, step: 2, process_time_s: 45, clean_every: 3, clean_time_s: 120, mtbf_h: 3, mttr_min: 8, angle_deg: 216}
  - {name: ULD, role: unloader, angle_deg: 288}
observation: compact
