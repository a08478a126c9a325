"""Rerun recordings of a run: the cell in 3D on a simulated-time timeline, KPIs and the event log.

What a recording holds (entity paths):

* ``cell/bodies/<body>``: every body of the MJCF scene with its geoms (boxes, spheres, cylinders,
  capsules); moving bodies get a ``Transform3D`` per sample (``hz`` per simulated second, from
  the twin's substeps), so the robot, its hands and the glass move as they did in the physics.
* glass colours by state (unprocessed blue, processing orange, processed green, broken red; a
  parked pool glass is hidden) and a status tile per chamber in the same colours;
* ``kpi/*``: delivered per hour so far, cumulative reward, work in process, glass lost;
* ``events``: the event log, one JSON object per line (breaks, drops and divergence as errors,
  slips and invalid actions as warnings), which :mod:`glasstwin.review.read` reads back;
* ``meta/summary`` and ``meta/recipe``: the layout, policy, duration, KPIs and every lost glass,
  as JSON and YAML text documents.

The default blueprint puts the 3D view beside the KPI plots and the event log.
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import yaml

from glasstwin.errors import GlasstwinError
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin import rules
from glasstwin.twin.events import LOST_EVENTS
from glasstwin.twin.model import CellModel
from glasstwin.twin.rules import PROCESSED, PROCESSING, UNPROCESSED

TIMELINE = "sim_time"
COLORS = {
    "empty": (90, 90, 90, 255),
    "unprocessed": (70, 130, 230, 255),
    "processing": (240, 150, 40, 255),
    "processed": (60, 190, 90, 255),
    "hidden": (0, 0, 0, 0),
}
LEVEL = {
    "broken": "ERROR",
    "dropped": "ERROR",
    "divergence": "ERROR",
    "slipped": "WARN",
    "invalid_action": "WARN",
    "get_missed": "WARN",
    "overdue": "ERROR",
    "fault_scrapped": "ERROR",
    "fault": "WARN",
    "process_hold": "WARN",
}
STATE_NAMES = {0: "empty", UNPROCESSED: "unprocessed", PROCESSING: "processing", PROCESSED: "processed"}


def _rgba(rgba: np.ndarray) -> tuple[int, int, int, int]:
    return tuple(int(round(255 * float(x))) for x in rgba)  # type: ignore[return-value]


def check_recordable(engine: str) -> None:
    """Recordings need the physics engine: they show the bodies' motion, which only it simulates."""
    if engine != "physics":
        raise GlasstwinError(
            f"--rrd: a recording shows the bodies' motion, which only the physics engine simulates "
            f"(this run uses '{engine}'); record with --engine physics"
        )


class RerunRecorder:
    """Record cell ``c`` of a :class:`CellModel` to an ``.rrd`` file while it runs."""

    def __init__(self, path: str | Path, scene: CompiledScene, policy: str, cell_index: int = 0, hz: float = 10.0):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.scene, self.policy, self.c, self.period_s = scene, policy, cell_index, 1.0 / hz
        self.rec = rr.RecordingStream("glasstwin", recording_id=f"{scene.recipe.name}-{policy}")
        blueprint = rrb.Blueprint(
            rrb.Horizontal(
                rrb.Spatial3DView(origin="/cell", name="cell"),
                rrb.Vertical(
                    rrb.TimeSeriesView(origin="/kpi", name="KPIs"),
                    rrb.TextLogView(origin="/events", name="events"),
                    rrb.TextDocumentView(origin="/meta/summary", name="summary"),
                ),
                column_shares=[3, 2],
            ),
            collapse_panels=False,
        )
        self.rec.save(str(self.path), default_blueprint=blueprint)
        self.model = m = scene.model
        self.data = mujoco.MjData(m)
        self.moving = [b for b in range(1, m.nbody) if self._moves(b)]
        self.body_names = [m.body(b).name or f"body{b}" for b in range(m.nbody)]
        self.samples: dict[int, tuple[list[float], list[np.ndarray], list[np.ndarray]]] = {b: ([], [], []) for b in self.moving}
        self.last_sample_t = -np.inf
        self.n_events = 0
        self.reward = 0.0
        self.glass_color: list[str | None] = []
        self.chamber_color: list[str | None] = []
        self._log_static()

    def _moves(self, b: int) -> bool:
        m = self.model
        while b > 0:
            if m.body_jntnum[b] > 0:
                return True
            b = m.body_parentid[b]
        return False

    def _log_static(self) -> None:
        m, rec = self.model, self.rec
        rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        mujoco.mj_forward(m, self.data)
        for b in range(1, m.nbody):
            path = f"cell/bodies/{self.body_names[b]}"
            geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == b]
            by_type: dict[int, list[int]] = {}
            for g in geoms:
                by_type.setdefault(int(m.geom_type[g]), []).append(g)
            q = lambda gs: [np.roll(m.geom_quat[g], -1) for g in gs]  # noqa: E731  wxyz -> xyzw
            c = lambda gs: [_rgba(m.geom_rgba[g]) for g in gs]  # noqa: E731
            T = mujoco.mjtGeom
            if gs := by_type.get(int(T.mjGEOM_BOX)):
                rec.log(
                    f"{path}/boxes",
                    rr.Boxes3D(
                        half_sizes=[m.geom_size[g] for g in gs],
                        centers=[m.geom_pos[g] for g in gs],
                        quaternions=q(gs),
                        colors=c(gs),
                        fill_mode="solid",
                    ),
                    static=True,
                )
            if gs := by_type.get(int(T.mjGEOM_SPHERE)):
                rec.log(
                    f"{path}/spheres",
                    rr.Ellipsoids3D(
                        half_sizes=[[m.geom_size[g][0]] * 3 for g in gs],
                        centers=[m.geom_pos[g] for g in gs],
                        colors=c(gs),
                        fill_mode="solid",
                    ),
                    static=True,
                )
            if gs := by_type.get(int(T.mjGEOM_CYLINDER)):
                rec.log(
                    f"{path}/cylinders",
                    rr.Cylinders3D(
                        lengths=[2 * m.geom_size[g][1] for g in gs],
                        radii=[m.geom_size[g][0] for g in gs],
                        centers=[m.geom_pos[g] for g in gs],
                        quaternions=q(gs),
                        colors=c(gs),
                    ),
                    static=True,
                )
            if gs := by_type.get(int(T.mjGEOM_CAPSULE)):
                rec.log(
                    f"{path}/capsules",
                    rr.Capsules3D(
                        lengths=[2 * m.geom_size[g][1] for g in gs],
                        radii=[m.geom_size[g][0] for g in gs],
                        translations=[m.geom_pos[g] - self._capsule_half(g) for g in gs],
                        quaternions=q(gs),
                        colors=c(gs),
                    ),
                    static=True,
                )
            if b not in self.moving:
                rec.log(
                    path,
                    rr.Transform3D(translation=self.data.xpos[b], quaternion=np.roll(self.data.xquat[b], -1)),
                    static=True,
                )
        for k, st in enumerate(self.scene.geometry.stations):
            name = self.scene.recipe.chambers[k].name
            rec.log(
                f"cell/status/{name}",
                rr.Boxes3D(centers=[[st.x_m, st.y_m, 0.05]], half_sizes=[[0.15, 0.15, 0.05]], labels=[name], fill_mode="solid"),
                static=True,
            )
        rec.log(
            "meta/recipe",
            rr.TextDocument(yaml.safe_dump(self.scene.recipe.model_dump(mode="json"), sort_keys=False)),
            static=True,
        )

    def _capsule_half(self, g: int) -> np.ndarray:
        """Capsules3D starts at its translation and runs along its local z; MuJoCo's are centred."""
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, self.model.geom_quat[g])
        return R.reshape(3, 3)[:, 2] * self.model.geom_size[g][1]

    # -- hooks -----------------------------------------------------------------------------------
    def attach(self, cell: CellModel) -> None:
        check_recordable(cell.engine)
        cell.trace = self.trace
        self.sample(float(cell.time[self.c]), cell.qpos[self.c].copy())
        self.on_step(cell)

    def trace(self, c: int, times: np.ndarray, qpos: np.ndarray) -> None:
        """Called by the twin with every substep's time and qpos of a chunk of a cell."""
        if c != self.c:
            return
        for t, q in zip(times, qpos, strict=True):
            if t - self.last_sample_t >= self.period_s - 1e-9:
                self.sample(float(t), q)

    def sample(self, t: float, qpos: np.ndarray) -> None:
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        for b in self.moving:
            ts, ps, qs = self.samples[b]
            ts.append(t)
            ps.append(self.data.xpos[b].copy())
            qs.append(np.roll(self.data.xquat[b], -1))
        self.last_sample_t = t
        if len(self.samples[self.moving[0]][0]) >= 2000:
            self._flush_samples()

    def _flush_samples(self) -> None:
        for b, (ts, ps, qs) in self.samples.items():
            if not ts:
                continue
            self.rec.send_columns(
                f"cell/bodies/{self.body_names[b]}",
                indexes=[rr.TimeColumn(TIMELINE, duration=np.array(ts))],
                columns=rr.Transform3D.columns(translation=np.array(ps), quaternion=np.array(qs)),
            )
            self.samples[b] = ([], [], [])

    def on_step(self, cell: CellModel, reward: float = 0.0) -> None:
        """After each decision: new events, state colours and KPI scalars."""
        c, rec = self.c, self.rec
        t = float(cell.time[c])
        self.reward += reward
        events = cell.events[c]
        for e in events[self.n_events :]:
            rec.set_time(TIMELINE, duration=float(e["t"]))
            rec.log("events", rr.TextLog(json.dumps(e), level=LEVEL.get(e["event"], "INFO")))
        self.n_events = len(events)
        rec.set_time(TIMELINE, duration=t)
        states = cell.chamber_state()[c]
        names = [ch.name for ch in cell.recipe.chambers]
        colors = [STATE_NAMES[int(s)] for s in states]
        if colors != self.chamber_color:
            for k, name in enumerate(names):
                rec.log(f"cell/status/{name}", rr.Boxes3D.from_fields(colors=[COLORS[colors[k]]]))
            self.chamber_color = colors
        glass = []
        route_done = rules.route_done(cell, c)
        for g in range(cell.G):
            where = int(cell.glass_where[c, g])
            if where < 0:
                glass.append("hidden")
            elif where < cell.K and states[where] in (PROCESSING, PROCESSED):
                glass.append(STATE_NAMES[int(states[where])])
            else:
                glass.append("processed" if route_done[g] else "unprocessed")
        if glass != self.glass_color:
            for g, body in enumerate(cell.scene.names.glass_bodies):
                rec.log(f"cell/bodies/{body}/boxes", rr.Boxes3D.from_fields(colors=[COLORS[glass[g]]]))
            self.glass_color = glass
        delivered = int(cell.counters.delivered[c])
        rec.log("kpi/delivered_per_h", rr.Scalars(3600.0 * delivered / t if t > 0 else 0.0))
        rec.log("kpi/reward", rr.Scalars(self.reward))
        rec.log("kpi/work_in_process", rr.Scalars(float(cell.inside_count()[c])))
        rec.log("kpi/lost", rr.Scalars(float(cell.counters.lost()[c])))

    def close(self, summary: dict) -> None:
        """Write the summary (KPIs and every lost glass) and close the file."""
        self._flush_samples()
        self.rec.log("meta/summary", rr.TextDocument(json.dumps(summary, indent=2, default=str)), static=True)
        self.rec.flush()
        self.rec.disconnect()


def recording_summary(scene: CompiledScene, policy: str, cell: CellModel, kpis: dict, bound_per_h: float | None) -> dict:
    """What ``meta/summary`` holds: enough to review the run without the recipe or the twin."""
    c = 0
    lost = [
        {"t": e["t"], "glass": e["glass"], "cause": e["event"], "chamber": e.get("chamber"), "hand": e.get("hand")}
        for e in cell.events[c]
        if e["event"] in LOST_EVENTS
    ]
    return {
        "format": "glasstwin-recording/1",
        "recipe": scene.recipe.name,
        "policy": policy,
        "sim_s": float(cell.time[c]),
        "chambers": [ch.name for ch in scene.recipe.chambers],
        "hands": cell.H,
        "bound_per_h": bound_per_h,
        "kpis": kpis,
        "lost_glass": lost,
    }
