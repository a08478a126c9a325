"""The recipe language: what a process engineer writes to describe a glass-flow cell.

A recipe is YAML validated by the pydantic models below. Every physical quantity carries its unit in
its name (``process_time_s``, ``mass_kg``) so that a recipe reads unambiguously without the docs.
Defaults come from the seed paper's "Process parameters" table: 20 s input interval, 30 s process
time, 1000 x 1000 mm glass, cluster placement, a two-hand robot.

Validation happens in two layers: field-level checks (types, ranges, unknown keys) are pydantic's;
cell-level checks (a loader and an unloader exist, route steps are contiguous, chambers fit) are in
``Recipe._check_cell`` and in :mod:`glasstwin.scene.geometry`, which knows where things are placed.
The ``rewards:`` and ``physics:`` blocks, which say how a cell is scored and simulated rather than
what it is, are in :mod:`glasstwin.recipe.settings`.
"""

from __future__ import annotations

from enum import Enum
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from glasstwin.recipe.base import PositiveFloat, Strict
from glasstwin.recipe.chamber import Chamber, Role, expand_counts
from glasstwin.recipe.glass import Glass
from glasstwin.recipe.settings import Physics, Rewards


class Placement(str, Enum):
    cluster = "cluster"
    inline = "inline"


class Line(Strict):
    """Glass input at the loader: one glass every input interval (the paper's rule) or a fixed schedule."""

    input_interval_s: PositiveFloat = Field(
        20.0,
        description="Seconds between glass arrivals at the loader. While the loader is occupied, "
        "input stops; the next glass comes once the current one is taken (the paper's rule).",
    )
    arrivals_per_h: PositiveFloat | None = Field(
        None,
        description="Instead of input_interval_s: a fixed schedule of this many glasses per hour, the i-th due at "
        "i * 3600 / arrivals_per_h s (plus jitter), whatever the cell does. A glass due while the loader is "
        "occupied waits upstream and enters as soon as the loader is free, so a slow cell builds a queue "
        "rather than shifting the schedule. Set one of the two.",
    )
    input_jitter_s: float = Field(
        0.0,
        ge=0.0,
        description="Each interval between arrivals (or each scheduled arrival time) is moved by a uniform draw "
        "in [-input_jitter_s, +input_jitter_s], from the run's seed (0: periodic input, every seed alike).",
    )

    @property
    def period_s(self) -> float:
        """The nominal time between arrivals, in either mode."""
        return 3600.0 / self.arrivals_per_h if self.arrivals_per_h is not None else self.input_interval_s

    @property
    def scheduled(self) -> bool:
        return self.arrivals_per_h is not None

    @model_validator(mode="after")
    def _jitter_below_interval(self) -> Line:
        if self.arrivals_per_h is not None and "input_interval_s" in self.model_fields_set:
            raise ValueError("input_interval_s and arrivals_per_h both given: set one")
        if self.input_jitter_s >= self.period_s:
            name = "3600 / arrivals_per_h" if self.scheduled else "input_interval_s"
            raise ValueError(f"input_jitter_s ({self.input_jitter_s:g}) must be smaller than {name} ({self.period_s:g})")
        return self


class HandLayout(str, Enum):
    stacked = "stacked"
    opposed = "opposed"


class Robot(Strict):
    """The transfer robot: a turret rotating about the vertical axis, hands that extend and lift."""

    arms: Literal[1, 2] = Field(2, description="Number of hands (1 or 2).")
    hands: HandLayout = Field(
        HandLayout.stacked,
        description="With two hands: 'stacked' (one above the other, switched by the lift) or "
        "'opposed' (180 degrees apart on the turret, switched by a half turn; a rotate turns the hand that "
        "acts first at the station to it).",
    )
    rotation_speed_dps: PositiveFloat = Field(90.0, description="Cruise rotation speed in deg/s.")
    rotation_accel_dps2: PositiveFloat | None = Field(
        None,
        description="Rotation acceleration limit in deg/s^2. If omitted, rotation_speed_dps / rotation_ramp_s, so "
        "that a speed change scales the whole profile as a robot controller's speed override does.",
    )
    rotation_ramp_s: PositiveFloat = Field(
        0.5, description="Time in s to reach cruise rotation speed, used when rotation_accel_dps2 is omitted."
    )
    extension_speed_mm_s: PositiveFloat = Field(1000.0, description="Hand extension cruise speed in mm/s.")
    extension_accel_mm_s2: PositiveFloat | None = Field(
        None, description="Hand extension acceleration limit in mm/s^2; if omitted, extension_speed_mm_s / extension_ramp_s."
    )
    extension_ramp_s: PositiveFloat = Field(
        0.5, description="Time in s to reach cruise extension speed, used when extension_accel_mm_s2 is omitted."
    )
    lift_speed_mm_s: PositiveFloat = Field(150.0, description="Hand lift cruise speed in mm/s.")
    lift_accel_mm_s2: PositiveFloat | None = Field(
        None, description="Hand lift acceleration limit in mm/s^2; if omitted, lift_speed_mm_s / lift_ramp_s."
    )
    lift_ramp_s: PositiveFloat = Field(
        0.25, description="Time in s to reach cruise lift speed, used when lift_accel_mm_s2 is omitted."
    )
    travel_speed_mm_s: PositiveFloat = Field(1500.0, description="Linear track speed in mm/s (inline only).")
    travel_accel_mm_s2: PositiveFloat | None = Field(
        None,
        description="Linear track acceleration limit in mm/s^2 (inline only); if omitted, travel_speed_mm_s / travel_ramp_s.",
    )
    travel_ramp_s: PositiveFloat = Field(
        1.0, description="Time in s to reach cruise track speed (inline only), used when travel_accel_mm_s2 is omitted."
    )
    reach_mm: PositiveFloat = Field(
        2500.0, description="Longest hand extension stroke in mm; chambers farther away are out of reach."
    )
    hand_size_mm: tuple[PositiveFloat, PositiveFloat] = Field(
        (1700.0, 2000.0),
        description="[width, length] in mm of the largest glass the fork carries between its guide pins.",
    )
    model: str | None = Field(
        None,
        description="The robot's MJCF model: a shipped one by name (one_hand, two_stacked, two_opposed, inline_track, "
        "examples/kestrel_gt2) or a path to your own .xml file, relative to the recipe file. If omitted, the shipped model "
        "for the placement and hands. docs/assets.md states the names and axes a model must have.",
    )
    stack_pitch_mm: PositiveFloat = Field(200.0, description="Vertical distance in mm between stacked hands (stacked only).")
    tines: int = Field(2, ge=2, le=12, description="Tines per fork, evenly spaced across it (large glass needs more).")
    tine_span_mm: PositiveFloat | None = Field(
        None, description="Distance in mm between the two outer tines. Default: 0.4 x the glass width."
    )
    pads_per_tine: int = Field(2, ge=2, le=12, description="Support pads the glass rests on along each tine.")
    pad_span_mm: PositiveFloat | None = Field(
        None, description="Distance in mm between the first and the last pad of a tine. Default: 0.7 x the glass length."
    )
    guide_pin_clearance_mm: Annotated[float, Field(ge=0)] = Field(
        8.0, description="Gap in mm between a centred glass edge and the hand's guide pins."
    )
    in_position_mm: PositiveFloat = Field(
        0.5,
        description="A motion ends when every linear joint (lift, extension, track) is within this many mm of its "
        "target and moving slower than this many mm per 0.1 s: the controller's in-position window. A lift's "
        "window counts from where its servo settles under the glass's weight.",
    )
    in_position_deg: PositiveFloat = Field(
        0.02,
        description="The turret's in-position window in degrees (0.02 deg is 0.75 mm at a 2.16 m stage), "
        "with the same rest condition.",
    )

    @model_validator(mode="after")
    def _one_profile_per_axis(self) -> Robot:
        for axis in MOTION_AXES:
            accel, ramp = AXIS_FIELDS[axis][1], f"{axis}_ramp_s"
            if getattr(self, accel) is not None and ramp in self.model_fields_set:
                raise ValueError(f"{accel} and {ramp} both given: set one (the acceleration wins over the ramp)")
        return self

    def speed_and_accel(self, axis: str) -> tuple[float, float]:
        """Cruise speed and acceleration limit of a motion axis, in the recipe's units (deg or mm).

        The one rule for the planner, the bound and the warnings: an explicit acceleration wins,
        else speed / ramp time.
        """
        speed_field, accel_field = AXIS_FIELDS[axis]
        speed = float(getattr(self, speed_field))
        accel = getattr(self, accel_field)
        return speed, float(accel) if accel is not None else speed / float(getattr(self, f"{axis}_ramp_s"))


# Each motion axis of the robot: its speed and acceleration fields (deg/s and deg/s^2 for rotation, mm otherwise).
MOTION_AXES = ("rotation", "extension", "lift", "travel")
AXIS_FIELDS = {
    "rotation": ("rotation_speed_dps", "rotation_accel_dps2"),
    "extension": ("extension_speed_mm_s", "extension_accel_mm_s2"),
    "lift": ("lift_speed_mm_s", "lift_accel_mm_s2"),
    "travel": ("travel_speed_mm_s", "travel_accel_mm_s2"),
}


class Recipe(Strict):
    """A whole glass-flow cell."""

    name: Annotated[str, Field(min_length=1)] = Field("cell", description="Layout name.")
    placement: Placement = Field(
        Placement.cluster,
        description="'cluster': chambers on a circle around the robot; 'inline': chambers in two rows "
        "along a linear track the robot travels on.",
    )
    chamber_radius_mm: PositiveFloat | None = Field(
        None,
        description="Distance in mm from the robot axis (cluster) or the track (inline) to each stage "
        "centre; computed from the glass size if omitted.",
    )
    line: Line = Field(default_factory=Line)
    glass: Glass = Field(default_factory=Glass)
    robot: Robot = Field(default_factory=Robot)
    chambers: list[Chamber] = Field(
        default_factory=lambda: [
            Chamber(name="LD", role=Role.loader),
            Chamber(name="PC1", role=Role.process),
            Chamber(name="ULD", role=Role.unloader),
        ],
        description="The stations: exactly one loader, one unloader, any number of process chambers.",
    )
    rewards: Rewards = Field(default_factory=Rewards)
    observation: Literal["full", "compact"] = Field(
        "compact",
        description="'full': positions and distances of chambers, robot and glass (the paper's basic "
        "experiment); 'compact': glass state per chamber and hand, remaining times, robot heading.",
    )
    physics: Physics = Field(default_factory=Physics)

    @model_validator(mode="before")
    @classmethod
    def _parallel_chambers(cls, data: Any) -> Any:
        if isinstance(data, dict) and isinstance(data.get("chambers"), list):
            data = {**data, "chambers": expand_counts(data["chambers"])}
        return data

    @model_validator(mode="after")
    def _check_cell(self) -> Recipe:
        problems: list[str] = []
        roles = [c.role for c in self.chambers]
        if roles.count(Role.loader) != 1:
            problems.append(f"chambers: need exactly one loader, found {roles.count(Role.loader)}")
        if roles.count(Role.unloader) != 1:
            problems.append(f"chambers: need exactly one unloader, found {roles.count(Role.unloader)}")
        seen: set[str] = set()
        for c in self.chambers:
            if c.name in seen:
                problems.append(f"chambers: duplicate chamber name '{c.name}'")
            seen.add(c.name)
        steps = sorted({c.step for c in self.chambers if c.role is Role.process})
        if steps and steps != list(range(1, steps[-1] + 1)):
            missing = sorted(set(range(1, steps[-1] + 1)) - set(steps))
            problems.append(f"chambers: route step(s) {missing} have no chamber (steps must be 1..n)")
        if problems:
            raise ValueError("; ".join(problems))
        return self

    # --- derived views used by the compiler and the cell ---------------------------------------
    @property
    def n_steps(self) -> int:
        """Serial process steps between loader and unloader."""
        return max((c.step or 0 for c in self.chambers if c.role is Role.process), default=0)

    def chamber_index(self, role: Role) -> int:
        return next(i for i, c in enumerate(self.chambers) if c.role is role)

    @property
    def loader_index(self) -> int:
        return self.chamber_index(Role.loader)

    @property
    def unloader_index(self) -> int:
        return self.chamber_index(Role.unloader)

    def stored_dump(self) -> dict:
        """Every field of the recipe as JSON data that loads back as the same recipe (a run's ``recipe.yaml``).

        Every default is written, so a later change of a default does not change a stored run, except the
        fields that an alternative given in their place overrides (:func:`drop_overridden_fields`): the
        recipe refuses both of a pair given together, so a dump with both would not load again
        (``glasstwin export-brain`` would fail so on every run of ``faults``, ``fab_mix`` and
        ``two_step_cluster``).
        """
        return drop_overridden_fields(self.model_dump(mode="json"))


def drop_overridden_fields(data: dict) -> dict:
    """Recipe data without the fields that an alternative given in their place overrides (in place).

    A robot axis's ramp time where its acceleration is given, and ``line.input_interval_s`` where
    ``line.arrivals_per_h`` is. Also makes loadable a stored ``recipe.yaml`` that holds both (one written
    by a plain ``model_dump`` rather than :meth:`Recipe.stored_dump`).
    """
    robot, line = data.get("robot"), data.get("line")
    if isinstance(robot, dict):
        for axis in MOTION_AXES:
            if robot.get(AXIS_FIELDS[axis][1]) is not None:
                robot.pop(f"{axis}_ramp_s", None)
    if isinstance(line, dict) and line.get("arrivals_per_h") is not None:
        line.pop("input_interval_s", None)
    return data
