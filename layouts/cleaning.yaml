# Two parallel deposition chambers, each cleaned (purged) for 150 s after every 2 glasses, behind a
# 20 s pre-clean step, with an opposed two-hand robot. Cleanings take a chamber out for longer than
# a process, so the chamber that is up is the one to feed; a rule that alternates the two, or that
# always feeds the first free one, lets both clean at once and starves the line. What makes it hard:
# staggering the cleanings.
name: cleaning
placement: cluster
line:
  input_interval_s: 25
glass:
  size_mm: [1000, 1000]
  thickness_mm: 0.5
  mass_kg: 1.2
robot:
  arms: 2
  hands: opposed
  rotation_speed_dps: 120
chambers:
  - {name: LD, role: loader, angle_deg: 0}
  - {name: CLN, role: process, step: 1, process_time_s: 20, angle_deg: 72}
  - {name: DEP1, role: process, step: 2, process_time_s: 40, clean_every: 2, clean_time_s: 150, angle_deg: 144}
  - {name: DEP2, role: process, step: 2, process_time_s: 40, clean_every: 2, clean_time_s: 150, angle_deg: 216}
  - {name: ULD, role: unloader, angle_deg: 288}
observation: compact
