"""How a recording opens in the Rerun viewer: the blueprint (which view shows which entities), the camera, and
the styles of the plots and the occupancy timeline.

The 3D cell and the occupancy timeline take the left; the KPI plots and a set of tabs (events,
timetable, the brain's choices, the summary, the recipe) the right. Every plot and the timeline
show the whole run on the simulated-time timeline, whatever the cursor's position.
"""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from glasstwin.review.scene_to_rerun import hex_rgba
from glasstwin.review.timetable import KIND_COLORS
from glasstwin.scene.compiler import CompiledScene

TIMELINE = "sim_time"
PLAYBACK_SPEED = 10.0  # simulated seconds per second of playback: a half-hour run plays in three minutes

# The KPI plots' series: entity path -> (legend, colour).
SERIES = {
    "kpi/throughput/glass_per_h": ("throughput (steady estimator)", "#2f7ed8"),
    "kpi/throughput/ceiling_per_h": ("ceiling (bound)", "#e0e0e0"),
    "kpi/glass/work_in_process": ("work in process", "#3cbf5a"),
    "kpi/glass/lost": ("lost (broken, dropped, scrapped)", "#c0392b"),
    "kpi/glass/slipped": ("slipped", "#e6a400"),
    "kpi/reward/cumulative": ("cumulative reward", "#8e6fc1"),
}


def occupancy_path(row: str) -> str:
    """``occupancy/hand_0`` for the timetable's row ``hand 0`` (entity paths take no spaces)."""
    return "occupancy/" + row.replace(" ", "_")


def blueprint(scene: CompiledScene) -> rrb.Blueprint:
    """The viewer's layout of a recording of ``scene``."""
    # Every plot shows the whole run: all of its data, on an axis from the start to the end.
    everything = rr.TimeRange(start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite())
    whole_run = rrb.VisibleTimeRange(TIMELINE, range=everything)
    axis = rrb.TimeAxis(view_range=everything, link="Independent")
    plot = lambda origin, name: rrb.TimeSeriesView(origin=origin, name=name, time_ranges=whole_run, axis_x=axis)  # noqa: E731
    plots = rrb.Vertical(
        plot("/kpi/throughput", "throughput (glass/h) vs ceiling"),
        plot("/kpi/glass", "work in process and losses"),
        plot("/kpi/reward", "cumulative reward"),
    )
    docs = rrb.Tabs(
        rrb.TextLogView(origin="/events", name="events"),
        rrb.Spatial2DView(origin="/timetable", name="timetable"),
        rrb.Vertical(
            rrb.BarChartView(origin="/brain/probabilities", name="brain: probabilities"),
            rrb.TextLogView(origin="/brain/action", name="brain: choices"),
            rrb.TextDocumentView(origin="/meta/actions", name="actions"),
            name="brain",
        ),
        rrb.TextDocumentView(origin="/meta/report", name="summary"),
        rrb.TextDocumentView(origin="/meta/recipe", name="recipe"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin="/cell", name="cell", eye_controls=eye_controls(scene)),
                rrb.StateTimelineView(origin="/occupancy", name="occupancy", time_ranges=whole_run, time_view=axis),
                row_shares=[3, 1],
            ),
            rrb.Vertical(plots, docs, row_shares=[1, 1]),
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE, playback_speed=PLAYBACK_SPEED),
    )


def eye_controls(scene: CompiledScene) -> rrb.EyeControls3D:
    """A camera framed on the stations and the robot (the pool's parked glass is far away)."""
    xy = np.array([[st.x_m, st.y_m] for st in scene.geometry.stations] + [[0.0, 0.0]])
    centre = 0.5 * (xy.min(axis=0) + xy.max(axis=0))
    radius = float(np.max(np.linalg.norm(xy - centre, axis=1))) + 1.0
    target = (float(centre[0]), float(centre[1]), 0.6)
    eye = (target[0] + 0.7 * radius, target[1] - 1.1 * radius, 1.2 * radius)
    return rrb.EyeControls3D(kind="Orbital", position=eye, look_target=target, eye_up=(0.0, 0.0, 1.0))


def log_styles(rec: rr.RecordingStream, scene: CompiledScene) -> None:
    """The KPI series' names and colours, and the occupancy rows' states in the timetable's colours (static)."""
    for path, (name, color) in SERIES.items():
        rec.log(path, rr.SeriesLines(names=[name], colors=[hex_rgba(color)], widths=[2.0]), static=True)
    states = list(KIND_COLORS) + ["idle"]
    config = rr.StateConfiguration(values=states, colors=[hex_rgba(c) for c in KIND_COLORS.values()] + [hex_rgba("#f4f4f4")])
    for row in [*scene.recipe.chambers]:
        rec.log(occupancy_path(row.name), config, static=True)
    for h in range(len(scene.geometry.hand_yaw_rad)):
        rec.log(occupancy_path(f"hand {h}"), config, static=True)
