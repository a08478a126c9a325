"""A station of the cell: a loader, an unloader or a process chamber, and what its entry in a recipe may say.

``count: N`` on a process chamber stands for N identical parallel chambers; :func:`expand_counts` writes them
out before the recipe is validated, so that every reader sees ordinary chambers.
"""

from __future__ import annotations

from enum import Enum
from typing import Annotated, Literal

from pydantic import Field, model_validator

from glasstwin.recipe.base import PositiveFloat, Strict


class Role(str, Enum):
    loader = "loader"
    process = "process"
    unloader = "unloader"


class Chamber(Strict):
    """One station of the cell: the loader, a process chamber or the unloader."""

    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z][A-Za-z0-9_\-]*$")] = Field(
        description="Unique name; letters, digits, '_' and '-'."
    )
    role: Role = Field(description="'loader', 'process' or 'unloader'.")
    process_time_s: PositiveFloat | None = Field(None, description="Process time in s (process chambers only; default 30 s).")
    step: Annotated[int, Field(ge=1)] | None = Field(
        None,
        description="Route step served, 1 for the first process step (process chambers only; default 1). "
        "Several chambers on one step run in parallel.",
    )
    count: Annotated[int, Field(ge=1, le=26)] = Field(
        1,
        description="Identical parallel chambers this entry stands for (process chambers only): NAMEa, NAMEb, ... on "
        "the same step, placed like any other chamber (angle_deg and track_position_mm then place none of them). "
        "Sweep it as chambers.NAME.count.",
    )
    angle_deg: float | None = Field(
        None, description="Angle around the robot in degrees (cluster only); placed automatically if omitted."
    )
    track_position_mm: float | None = Field(
        None, description="Position along the linear track in mm (inline only); placed automatically if omitted."
    )
    side: Literal["left", "right"] | None = Field(
        None, description="Side of the track (inline only); alternates automatically if omitted."
    )
    stage_size_mm: tuple[PositiveFloat, PositiveFloat] | None = Field(
        None, description="[width, length] in mm of the stage; default: the glass plus 100 mm each side."
    )
    process_time_cv: Annotated[float, Field(ge=0, le=1)] = Field(
        0.0,
        description="Coefficient of variation of the process time (process chambers only): each glass's time is "
        "drawn from a gamma distribution with mean process_time_s and this CV (0: every glass alike; at most 1).",
    )
    process_time_min_s: Annotated[float, Field(ge=0)] | None = Field(
        None, description="Lower clip of a drawn process time in s (process chambers only)."
    )
    process_time_max_s: PositiveFloat | None = Field(
        None, description="Upper clip of a drawn process time in s (process chambers only)."
    )
    clean_every: Annotated[int, Field(ge=1)] | None = Field(
        None,
        description="Clean the chamber after this many glasses (process chambers only): cleaning starts when the "
        "last of them is taken out, lasts clean_time_s, and the chamber takes no glass meanwhile. The robot "
        "cannot start a cleaning early.",
    )
    clean_time_s: PositiveFloat | None = Field(None, description="Duration of a cleaning in s (with clean_every).")
    max_wait_s: PositiveFloat | None = Field(
        None,
        description="Residency (queue-time) limit in s (process chambers only): a processed glass left in the "
        "chamber longer than this is scrapped ('overdue', a loss). The clock stops when a get of it starts.",
    )
    mtbf_h: PositiveFloat | None = Field(
        None,
        description="Mean time between failures in hours (process chambers only; exponential, counted in calendar "
        "time): a failed chamber takes no glass and gives none until it is repaired.",
    )
    mttr_min: PositiveFloat | None = Field(None, description="Mean time to repair in minutes (exponential; with mtbf_h).")
    on_fault: Literal["hold", "scrap"] = Field(
        "hold",
        description="What a fault does to the glass inside: 'hold' (processing pauses and resumes after the "
        "repair; a finished glass waits) or 'scrap' (it is scrapped, a loss).",
    )

    preheat_after_idle_s: Annotated[float, Field(ge=0)] | None = Field(
        None,
        description="Pre-heat (process chambers only): a chamber that has stood empty for longer than this (s; "
        "from the run's start for its first glass) heats for preheat_s before its next glass processes. The "
        "glass rests in the chamber meanwhile and cannot be taken out.",
    )
    preheat_s: PositiveFloat | None = Field(None, description="Duration of a pre-heat in s (with preheat_after_idle_s).")
    pins: tuple[Annotated[int, Field(ge=2, le=20)], Annotated[int, Field(ge=2, le=20)]] = Field(
        (2, 2),
        description="[across, along] the grid of support pins the glass rests on in this station, evenly over pin_span_mm "
        "(large glass needs more than four).",
    )
    pin_span_mm: tuple[PositiveFloat, PositiveFloat] | None = Field(
        None,
        description="[across, along] in mm between the outer pins of the grid. Default: 0.8 x the glass width and "
        "0.76 x its length.",
    )
    slot_mm: PositiveFloat | None = Field(
        None,
        description="Height in mm of the slot valve's opening that a hand passes through into this station, centred on "
        "the plane the sheet is carried in (None: an open stage). With the bending model, while the hand moves through: "
        "an edge of the sheet outside it meets a lip head-on and chips (broken, cause 'slot_valve'); a sag past half "
        "of it rides over the lower lip, whose push breaks the sheet above glass.strength_mpa and scrapes it below "
        "(a slot_touch event). validate warns where the sag alone does not fit.",
    )

    cassette_pitch_mm: PositiveFloat | None = Field(
        None,
        description="A loader or unloader only: the station is a cassette whose slots lie this far apart, each sheet "
        "on the station's pins, and the robot serves the slot at the stage's height with the slots above and below "
        "it full (None: a single stage). validate warns where the sheet on the fork (its sag and curl), or the empty "
        "fork's tines, do not fit between the neighbours; with the bending model a carried sheet whose ringing "
        "reaches a neighbour touches it (a cassette_touch event).",
    )

    @model_validator(mode="after")
    def _process_fields(self) -> Chamber:
        if self.cassette_pitch_mm is not None and self.role not in (Role.loader, Role.unloader):
            raise ValueError(f"cassette_pitch_mm is only for a loader or an unloader, not a {self.role.value}")
        if self.role is Role.process:
            if self.process_time_s is None:
                self.process_time_s = 30.0
            if self.step is None:
                self.step = 1
            if (self.clean_every is None) != (self.clean_time_s is None):
                raise ValueError("clean_every and clean_time_s go together: give both or neither")
            if (self.mtbf_h is None) != (self.mttr_min is None):
                raise ValueError("mtbf_h and mttr_min go together: give both or neither")
            if (self.preheat_after_idle_s is None) != (self.preheat_s is None):
                raise ValueError("preheat_after_idle_s and preheat_s go together: give both or neither")
            lo, hi = self.process_time_min_s, self.process_time_max_s
            if lo is not None and hi is not None and lo > hi:
                raise ValueError(f"process_time_min_s ({lo:g}) is above process_time_max_s ({hi:g})")
            if lo is not None and lo > self.process_time_s or hi is not None and hi < self.process_time_s:
                raise ValueError(f"process_time_min_s/max_s must bracket process_time_s ({self.process_time_s:g})")
        else:
            for name in PROCESS_ONLY:  # a dumped recipe carries the defaults: only other values are errors
                if getattr(self, name) != type(self).model_fields[name].default:
                    raise ValueError(f"{name} is only for process chambers, not a {self.role.value}")
        return self


def expand_counts(chambers: list) -> list:
    """Each entry with ``count: N`` as N entries named NAMEa, NAMEb, ... (before validation, count 1 each).

    Why here: every reader of a recipe (compiler, cell, bound, KPIs, the stored recipe) then sees N ordinary
    chambers, so parallel chambers need no rule of their own, and a sweep over ``chambers.NAME.count`` is a sweep
    over one field. A count the language refuses (not a whole number from 1 to 26, or on a loader) is left for
    its own error.
    """
    out = []
    for c in chambers:
        fields = c.model_dump(exclude_unset=True) if isinstance(c, Chamber) else c
        n = fields.get("count", 1) if isinstance(fields, dict) else 1
        if (
            not isinstance(n, int)
            or isinstance(n, bool)
            or not 2 <= n <= 26
            or getattr(fields.get("role"), "value", fields.get("role")) != "process"
        ):
            out.append(c)
            continue
        if fields.get("angle_deg") is not None or fields.get("track_position_mm") is not None:
            raise ValueError(
                f"chambers: '{fields.get('name')}' has count {n} and a place (angle_deg or track_position_mm): give "
                "each chamber its own entry to place them, or drop the place"
            )
        out += [{**fields, "name": f"{fields.get('name')}{chr(ord('a') + i)}", "count": 1} for i in range(n)]
    return out


# Chamber fields that only a process chamber may set.
PROCESS_ONLY = (
    "count",
    "process_time_s",
    "step",
    "process_time_cv",
    "process_time_min_s",
    "process_time_max_s",
    "clean_every",
    "clean_time_s",
    "max_wait_s",
    "mtbf_h",
    "mttr_min",
    "on_fault",
    "preheat_after_idle_s",
    "preheat_s",
)
