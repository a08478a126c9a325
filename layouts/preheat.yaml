# Chamber pre-heat, the "first-glass effect": two parallel bake chambers that cool when they stand empty.
# A bake left empty for more than 30 s heats for 25 s before its next glass processes (preheat_after_idle_s,
# preheat_s), and the glass waits in the chamber meanwhile. Glass comes every 40 s and each bake takes 60 s,
# so the line needs both bakes, and each stands empty for a while between its glasses: a rule that lets one
# bake sit idle past 30 s pays 25 s on its next glass. What makes it hard: keeping each bake's empty spells
# short, feeding the bake that emptied last only when the other is still warm.
name: preheat
placement: cluster
line:
  input_interval_s: 35
glass:
  size_mm: [1000, 1000]
  thickness_mm: 0.5
  mass_kg: 1.2
robot:
  arms: 2
  hands: stacked
  rotation_speed_dps: 120
chambers:
  - {name: LD, role: loader, angle_deg: 0}
  - {name: BAKE1, role: process, step: 1, process_time_s: 60, preheat_after_idle_s: 20, preheat_s: 25, angle_deg: 90}
  - {name: BAKE2, role: process, step: 1, process_time_s: 60, preheat_after_idle_s: 20, preheat_s: 25, angle_deg: 180}
  - {name: ULD, role: unloader, angle_deg: 270}
observation: compact
