"""Where everything of a cell is: the one place that turns recipe numbers into positions (metres).

The layout compiler draws what this module computes and the cell logic moves the robot to what it
computes, so a stage is never in one place for the MJCF and another for the planner. The checks a
recipe needs geometry for (overlapping stages, reach, glass larger than the hand or the stage) live
here too, beside the numbers they test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from glasstwin.recipe import Placement, Recipe, Role
from glasstwin.scene.kinematics import RobotKinematics, robot_kinematics

MM = 1e-3
STAGE_HEIGHT_M = 0.9  # top of the support pins
TURRET_RADIUS_M = 0.3
HAND_MARGIN_M = 0.05  # between turret and the retracted glass
SWEEP_CLEARANCE_M = 0.12  # between the swept circle of the robot and the nearest stage edge
LIFT_CLEARANCE_M = 0.02  # pads this far below (get) or glass this far above (put) the support pins
PAD_RADIUS_M = 0.008
TINE_HALF_THICKNESS_M = 0.005  # a tine is a box this thick on each side of its centre, 2 pad radii under the pad tops
PIN_RADIUS_M = 0.01
GUIDE_PIN_RADIUS_M = 0.006
GUIDE_PIN_HEIGHT_M = 0.006  # above the pad tops
STAGE_MARGIN_M = 0.1  # default stage size: the glass plus this on every side
HOUSING_MARGIN_M = 0.15  # a chamber housing or cassette frame is this much larger than its stage on each side
INLINE_PITCH_MARGIN_M = 0.3


@dataclass(frozen=True)
class StationGeometry:
    """One chamber's stage, in the world frame."""

    name: str
    role: Role
    x_m: float
    y_m: float
    heading_rad: float  # turret angle at which hand 0 faces this stage
    track_m: float  # robot track position to serve it (0 for cluster)
    stroke_m: float  # hand extension from retracted to the stage centre
    stage_w_m: float
    stage_l_m: float
    process_time_s: float
    step: int  # 0 loader, 1..n process, n+1 unloader


@dataclass(frozen=True)
class CellGeometry:
    """All positions and sizes of a compiled cell."""

    placement: Placement
    glass_w_m: float
    glass_l_m: float
    glass_t_m: float
    r_home_m: float  # glass centre radius on a retracted hand
    sweep_radius_m: float
    chamber_radius_m: float
    stations: list[StationGeometry]
    n_hands: int
    kinematics: RobotKinematics  # how the robot type works its hands (glasstwin.scene.kinematics)
    hand_yaw_rad: list[float]  # each hand's direction on the turret
    hand_base_z_m: list[float]  # pad-top height of each hand at lift 0
    stack_pitch_m: float
    stage_z_m: float = STAGE_HEIGHT_M
    track_length_m: float = 0.0
    problems: list[str] = field(default_factory=list)

    def lift_target_m(self, hand: int, level: str) -> float:
        """Lift joint value that puts ``hand``'s pads at 'low' (under the glass) or 'high' (glass raised).

        Stacked hands share a column: both lifts always move together, so one value serves both.
        """
        offset = -LIFT_CLEARANCE_M if level == "low" else LIFT_CLEARANCE_M
        return self.stage_z_m + offset - self.hand_base_z_m[hand]

    @property
    def glass_rest_z_m(self) -> float:
        """Height of a glass centre resting on a stage's pins."""
        return self.stage_z_m + self.glass_t_m / 2

    @property
    def lift_range_m(self) -> tuple[float, float]:
        lows = [self.lift_target_m(h, "low") for h in range(self.n_hands)]
        highs = [self.lift_target_m(h, "high") for h in range(self.n_hands)]
        return min(lows) - 0.05, max(highs) + 0.05

    @property
    def max_stroke_m(self) -> float:
        return max(s.stroke_m for s in self.stations)


def _stage_size(recipe: Recipe, i: int) -> tuple[float, float]:
    c = recipe.chambers[i]
    if c.stage_size_mm is not None:
        return c.stage_size_mm[0] * MM, c.stage_size_mm[1] * MM
    w, length = recipe.glass.size_mm
    return w * MM + 2 * STAGE_MARGIN_M, length * MM + 2 * STAGE_MARGIN_M


def _spread(n: int, span_m: float) -> list[float]:
    """``n`` positions evenly over ``span_m``, centred on 0."""
    return [span_m * (k / (n - 1) - 0.5) for k in range(n)]


def wall_warnings(recipe: Recipe, geometry: CellGeometry) -> list[str]:
    """One line per station whose walls (its housing or cassette frame, drawn, not contacts) a sheet could reach
    on the hand: the guide pins let it slide ``robot.guide_pin_clearance_mm`` before they stop it, and the walls
    stand ``HOUSING_MARGIN_M`` outside the stage. Within that, no sheet on a hand meets a wall."""
    g_w, g_l = geometry.glass_w_m, geometry.glass_l_m
    slide_m = recipe.robot.guide_pin_clearance_mm * MM
    lines = []
    for st in geometry.stations:
        wall_m = HOUSING_MARGIN_M + min(st.stage_w_m - g_w, st.stage_l_m - g_l) / 2
        if slide_m >= wall_m:
            lines.append(
                f"robot.guide_pin_clearance_mm = {recipe.robot.guide_pin_clearance_mm:g} lets the sheet slide to "
                f"{st.name}'s walls ({1e3 * wall_m:.0f} mm from a centred sheet), which the twin draws but does not "
                "collide with: keep the guide pins closer"
            )
    return lines


def fork_tines_y_m(recipe: Recipe) -> list[float]:
    """Each tine's place across the fork (m, from the glass centre line), in ascending order."""
    rb = recipe.robot
    span = rb.tine_span_mm * MM if rb.tine_span_mm is not None else 0.4 * recipe.glass.size_mm[0] * MM
    return _spread(rb.tines, span)


def fork_pads_xy_m(recipe: Recipe) -> list[tuple[float, float]]:
    """Where the glass rests on a fork: (along the stroke, across) from the glass centre, in m, pad by pad (every
    tine's pads at the first place along it, then at the next)."""
    rb = recipe.robot
    span = rb.pad_span_mm * MM if rb.pad_span_mm is not None else 0.7 * recipe.glass.size_mm[1] * MM
    return [(x, y) for x in _spread(rb.pads_per_tine, span) for y in fork_tines_y_m(recipe)]


def stage_pins_xy_m(recipe: Recipe, k: int) -> list[tuple[float, float]]:
    """Where the glass rests on station k's pins: (along the stroke, across) from the stage centre, in m."""
    c = recipe.chambers[k]
    across, along = c.pins
    gw, gl = (v * MM for v in recipe.glass.size_mm)
    span_w, span_l = (c.pin_span_mm[0] * MM, c.pin_span_mm[1] * MM) if c.pin_span_mm is not None else (0.8 * gw, 0.76 * gl)
    return [(x, y) for x in _spread(along, span_l) for y in _spread(across, span_w)]


def _route_step(recipe: Recipe, i: int) -> int:
    c = recipe.chambers[i]
    if c.role is Role.loader:
        return 0
    if c.role is Role.unloader:
        return recipe.n_steps + 1
    return int(c.step or 1)


def compute_geometry(recipe: Recipe, lines: dict | None = None) -> CellGeometry:
    """Place every chamber and size the robot; collect geometric problems instead of raising."""
    lines = lines or {}
    problems: list[str] = []

    def where(*path: str | int) -> str:
        from glasstwin.recipe.paths import format_path

        line = lines.get(tuple(path))
        return format_path(tuple(path)) + (f" (line {line})" if line else "")

    gw, gl = (v * MM for v in recipe.glass.size_mm)
    gt = recipe.glass.thickness_mm * MM
    hw, hl = (v * MM for v in recipe.robot.hand_size_mm)
    clear = recipe.robot.guide_pin_clearance_mm * MM
    if gw + 2 * clear > hw or gl + 2 * clear > hl:
        problems.append(
            f"{where('glass', 'size_mm')}: glass {recipe.glass.size_mm[0]:g} x {recipe.glass.size_mm[1]:g} mm "
            f"does not fit the hand ({recipe.robot.hand_size_mm[0]:g} x {recipe.robot.hand_size_mm[1]:g} mm "
            f"between guide pins, with {recipe.robot.guide_pin_clearance_mm:g} mm clearance each side)"
        )

    r_home = TURRET_RADIUS_M + HAND_MARGIN_M + gl / 2
    sweep = math.hypot(r_home + gl / 2, gw / 2)
    stage_sizes = [_stage_size(recipe, i) for i in range(len(recipe.chambers))]
    for i, (sw, sl) in enumerate(stage_sizes):
        if gw > sw or gl > sl:
            problems.append(
                f"{where('chambers', i, 'stage_size_mm')}: glass {recipe.glass.size_mm[0]:g} x "
                f"{recipe.glass.size_mm[1]:g} mm is larger than the stage of '{recipe.chambers[i].name}' "
                f"({sw / MM:g} x {sl / MM:g} mm)"
            )
    max_stage_l = max(sl for _, sl in stage_sizes)
    radius_min = sweep + SWEEP_CLEARANCE_M + max_stage_l / 2
    n = len(recipe.chambers)
    if recipe.placement is Placement.cluster and n >= 2 and all(c.angle_deg is None for c in recipe.chambers):
        # Evenly spaced stages must not overlap at their inner edges: a chord of 2 pi / n there holds the widest.
        max_stage_w = max(sw for sw, _ in stage_sizes)
        radius_min = max(radius_min, max_stage_w / (2 * math.sin(math.pi / n)) + max_stage_l / 2)
    if recipe.chamber_radius_mm is None:
        radius = radius_min
    else:
        radius = recipe.chamber_radius_mm * MM
        if radius < radius_min - 1e-9:
            problems.append(
                f"{where('chamber_radius_mm')}: value {recipe.chamber_radius_mm:g}: stages would lie inside "
                f"the robot's swept circle; need at least {radius_min / MM:.0f} mm for this glass and stage size"
            )
    stroke = radius - r_home
    if stroke > recipe.robot.reach_mm * MM + 1e-9:
        problems.append(
            f"{where('robot', 'reach_mm')}: value {recipe.robot.reach_mm:g}: chambers at {radius / MM:.0f} mm "
            f"need a {stroke / MM:.0f} mm stroke, beyond the robot's reach"
        )

    n = len(recipe.chambers)
    stations: list[StationGeometry] = []
    track_length = 0.0
    if recipe.placement is Placement.cluster:
        for i, c in enumerate(recipe.chambers):
            if c.track_position_mm is not None or c.side is not None:
                problems.append(f"{where('chambers', i)}: track_position_mm and side are for inline placement only")
        angles = [c.angle_deg if c.angle_deg is not None else 360.0 * i / n for i, c in enumerate(recipe.chambers)]
        for i, c in enumerate(recipe.chambers):
            a = math.radians(angles[i])
            sw, sl = stage_sizes[i]
            stations.append(
                StationGeometry(
                    c.name,
                    c.role,
                    radius * math.cos(a),
                    radius * math.sin(a),
                    _wrap(a),
                    0.0,
                    stroke,
                    sw,
                    sl,
                    float(c.process_time_s or 0.0),
                    _route_step(recipe, i),
                )
            )
        for i in range(n):
            for j in range(i + 1, n):
                d = abs(_wrap(stations[i].heading_rad - stations[j].heading_rad))
                chord = 2 * radius * math.sin(d / 2) if d < math.pi else 2 * radius
                need = (stations[i].stage_w_m + stations[j].stage_w_m) / 2
                # The inner corners come closer than the centres: compare at the inner edge.
                inner = radius - max(stations[i].stage_l_m, stations[j].stage_l_m) / 2
                chord_inner = 2 * inner * math.sin(d / 2) if d < math.pi else 2 * inner
                if min(chord, chord_inner) < need - 1e-9:
                    problems.append(
                        f"{where('chambers', j)}: chamber '{stations[j].name}' overlaps '{stations[i].name}' "
                        f"(angles {math.degrees(stations[i].heading_rad):.1f} and "
                        f"{math.degrees(stations[j].heading_rad):.1f} deg are too close at {radius / MM:.0f} mm)"
                    )
    else:
        for i, c in enumerate(recipe.chambers):
            if c.angle_deg is not None:
                problems.append(f"{where('chambers', i, 'angle_deg')}: angle_deg is for cluster placement only")
        pitch = max(sw for sw, _ in stage_sizes) + INLINE_PITCH_MARGIN_M
        for i, c in enumerate(recipe.chambers):
            side = c.side or ("left" if i % 2 == 0 else "right")
            x = c.track_position_mm * MM if c.track_position_mm is not None else (i // 2) * pitch
            sign = 1.0 if side == "left" else -1.0
            sw, sl = stage_sizes[i]
            stations.append(
                StationGeometry(
                    c.name,
                    c.role,
                    x,
                    sign * radius,
                    sign * math.pi / 2,
                    x,
                    stroke,
                    sw,
                    sl,
                    float(c.process_time_s or 0.0),
                    _route_step(recipe, i),
                )
            )
        xs = [s.track_m for s in stations]
        track_length = max(xs) - min(xs)
        for i in range(n):
            for j in range(i + 1, n):
                a, b = stations[i], stations[j]
                if (a.y_m > 0) == (b.y_m > 0) and abs(a.x_m - b.x_m) < (a.stage_w_m + b.stage_w_m) / 2 - 1e-9:
                    problems.append(
                        f"{where('chambers', j)}: chamber '{b.name}' overlaps '{a.name}' on the "
                        f"{'left' if a.y_m > 0 else 'right'} side (track positions {a.x_m / MM:.0f} and "
                        f"{b.x_m / MM:.0f} mm)"
                    )

    kin = robot_kinematics(recipe)
    yaws = list(kin.hand_yaw_rad)
    base_z = [STAGE_HEIGHT_M + dz for dz in kin.hand_z_offset_m]
    return CellGeometry(
        recipe.placement,
        gw,
        gl,
        gt,
        r_home,
        sweep,
        radius,
        stations,
        kin.n_hands,
        kin,
        yaws,
        base_z,
        recipe.robot.stack_pitch_mm * MM,
        track_length_m=track_length,
        problems=problems,
    )


def check_geometry(recipe: Recipe, lines: dict | None = None) -> list[str]:
    """The geometric problems of a recipe, one readable line each (empty when it fits)."""
    return compute_geometry(recipe, lines).problems


def _wrap(a: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    a = math.fmod(a + math.pi, 2 * math.pi)
    if a <= 0:
        a += 2 * math.pi
    return a - math.pi
