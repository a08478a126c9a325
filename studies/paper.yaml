# The paper's split test whole (its table "Process parameters"): each parameter swept alone from the paper's
# optimal cell (layouts/extension.yaml: loader, one 30 s process chamber, unloader, a two-hand robot, glass
# every 20 s), on the timed engine (calibrated on the physics engine for each point's recipe); the weight and
# the speed on the physics engine, where glass slips, breaks and drops.
#   glasstwin study studies/paper.yaml
name: paper
recipe: ../layouts/extension.yaml
policy: fetch-ahead
engine: timed
hours: 1.0
seeds: 1
splits:
  - parameter: Glass input interval
    set: line.input_interval_s=10,15,20,25,30,40
    paper_initial: "-"
    paper_optimal: 20 s
    prefer: high
  - parameter: Glass size
    set: glass.size_mm=[730,920],[1000,1000],[1500,1850]
    paper_initial: 1500 x 1850 mm (6G)
    paper_optimal: 1000 x 1000 mm
    note: >-
      the mass follows from the size (0.5 mm, 2380 kg/m^3). Glass per hour favours the smaller sheet; a fab
      compares area per hour, which the larger sheet wins (see the split's folder).
  - parameter: Glass weight
    set: glass.mass_kg=1,2,3,4,5
    paper_initial: 1 ~ 5 kg
    paper_optimal: "500"
    prefer: high
    engine: physics
    hours: 0.5
    note: the paper's "500" has no unit; the table's range is 1 to 5 kg.
  - parameter: Number of chambers
    set: chambers.PC1.count=1:8:1
    paper_initial: 2 ~ 10
    paper_optimal: "3"
    note: a count of N process chambers makes a cell of N + 2 stations (loader and unloader).
  - parameter: Placement of chambers
    set: placement=cluster,inline
    paper_optimal: cluster
  - parameter: Transfer speed
    set: robot.rotation_speed_dps=30,60,90,120,180,240
    paper_optimal: "0.01"
    prefer: low
    engine: physics
    hours: 0.5
    note: >-
      the paper's "0.01" is a Unity speed with no unit; here the turn in deg/s (the ramp scales its acceleration).
      The paper's cell is bound by its chamber, not its robot, so a faster turn moves no more glass there.
  - parameter: Transfer speed, on a robot-bound cell
    recipe: ../layouts/examples/robot_bound.yaml
    set: robot.rotation_speed_dps=30,45,60,90,120,150,180,240
    prefer: low
    engine: physics
    hours: 0.5
    note: >-
      three 30 s chambers and glass every 10 s: the robot is the bottleneck, and the turn's speed sets the glass
      per hour until the glass starts to slip and break.
  - parameter: Transfer robot type
    set:
      - robot.arms=1,2
      - robot.hands=stacked,opposed
    paper_optimal: two-hands type
  - parameter: Process time
    set: chambers.PC1.process_time_s=20,30,45,60,90
    paper_optimal: 30 s
    prefer: high
    note: a process time is the recipe's, not a choice; the split shows from where the chamber bounds the cell.
