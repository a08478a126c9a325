# The extension cell (layouts/extension.yaml) with a robot model from outside glasstwin: the example
# Kestrel GT-2 (assets/robots/examples/kestrel_gt2.xml, a path relative to this file). Its heavier turret
# and forks and its own servo gains give it its own motion times, measured by the physics engine; the
# recipe still sets the speeds, the glass, the stroke and where the chambers are.
name: kestrel_extension
placement: cluster
line:
  input_interval_s: 20
glass:
  size_mm: [1000, 1000]
  thickness_mm: 0.5
  mass_kg: 1.2
  friction: 0.6
robot:
  model: ../../assets/robots/examples/kestrel_gt2.xml
  arms: 2
  hands: stacked
  rotation_speed_dps: 90
chambers:
  - {name: LD, role: loader}
  - {name: PC1, role: process, step: 1, process_time_s: 30}
  - {name: ULD, role: unloader}
observation: compact
