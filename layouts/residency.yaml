# A two-step route (a 40 s coat then a 25 s bake) where a coated glass must leave its chamber within
# 8 s of the end of coating, or it is scrapped (a queue-time limit), served by a one-hand robot. The
# backward sequence serves the bake first and leaves coated glass waiting; a push-first rule fills
# the bake while it is still busy. What makes it hard: being at the coater when it finishes, with
# the bake free, without starving the input.
name: residency
placement: cluster
line:
  input_interval_s: 30
glass:
  size_mm: [1000, 1000]
  thickness_mm: 0.5
  mass_kg: 1.2
robot:
  arms: 1
  rotation_speed_dps: 90
chambers:
  - {name: LD, role: loader, angle_deg: 0}
  - {name: COAT, role: process, step: 1, process_time_s: 40, max_wait_s: 8, angle_deg: 90}
  - {name: BAKE, role: process, step: 2, process_time_s: 25, angle_deg: 180}
  - {name: ULD, role: unloader, angle_deg: 270}
observation: compact
