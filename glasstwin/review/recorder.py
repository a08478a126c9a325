"""Rerun recordings of a run: the cell in 3D on a simulated-time timeline, KPIs, events, the brain's choices.

What a recording holds (entity paths), and why each is logged the way it is:

* ``cell/bodies/<body>``: every body of the MJCF scene with its geoms, solid and in their material
  colours; moving bodies get a ``Transform3D`` per sample (``hz`` per simulated second), so the
  robot, its hands and the glass move as they did in the physics.
* ``cell/bodies/glass<slot>/boxes``: each glass's sheet, logged only on the timeline (a static colour
  would hide every later one) in the colour of its state: unprocessed, processing, processed, on a
  hand. A glass that is not in the cell (parked in the pool, delivered, lost) is cleared, so it is not
  drawn and does not pull the camera out. A lost glass leaves a red box where it was lost
  (``cell/lost/glass<id>``).
* ``cell/status/<chamber>``: a tile on the stage of each chamber in its state's colour (idle,
  waiting, processing, done waiting, cleaning, failed), labelled with the chamber's name and state;
  the chambers themselves are neutral grey.
* ``kpi/throughput`` (the KPI module's steady estimator against the ceiling), ``kpi/glass`` (work in
  process and losses) and ``kpi/reward``: three plots, each over the whole run.
* ``events``: one readable line per event of the log ("612.4 s  hand 0 put glass 7 in PC1"), losses
  and divergence at ERROR, slips and faults at WARN, with the fields as columns and the event itself
  as JSON in ``record`` (which :mod:`glasstwin.review.read` reads back).
* ``brain/action`` and ``brain/probabilities``: for a brain, at each decision, the action it chose
  with the probabilities over the valid actions (a line and a bar chart; ``meta/actions`` names the
  bars).
* ``occupancy/<row>``: the timetable's rows as a state timeline, and ``timetable``: the
  ``glasstwin timetable`` chart, one image per window of the run, shown as the cursor moves.
* ``meta/report`` (Markdown), ``meta/summary`` (JSON, read back by ``review``), ``meta/recipe`` (YAML).

Each recording has its own id; its name and properties give the layout, the policy and the seed.
"""

from __future__ import annotations

import json
import tempfile
import uuid
from collections import deque
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import yaml

from glasstwin.errors import GlasstwinError
from glasstwin.metrics.kpis import steady_throughput_per_h
from glasstwin.review.timetable import KIND_COLORS, plot_timetable, timetable_rows
from glasstwin.scene.compiler import PIN_LENGTH_M, CompiledScene
from glasstwin.twin import rules
from glasstwin.twin.events import EXITS, LOST_EVENTS, describe_event
from glasstwin.twin.model import CellModel
from glasstwin.twin.rules import CLEANING, FAILED, PROCESSED, PROCESSING, UNPROCESSED

TIMELINE = "sim_time"
FORMAT = "glasstwin-recording/2"


def _hex(color: str, alpha: int = 255) -> tuple[int, int, int, int]:
    return int(color[1:3], 16), int(color[3:5], 16), int(color[5:7], 16), alpha


# Glass colours: the state a reviewer follows a glass through.
GLASS_COLORS = {
    "unprocessed": _hex("#2f7ed8"),
    "processing": _hex(KIND_COLORS["processing"]),
    "processed": _hex("#3cbf5a"),
    "on a hand": _hex("#f2d13a"),
    "lost": _hex("#c0392b"),
}
# Chamber tiles: the timetable's colours where the state is the same.
CHAMBER_COLORS = {
    "idle": _hex("#f4f4f4"),
    "glass waiting": _hex("#9ec5f0"),
    "processing": _hex(KIND_COLORS["processing"]),
    "done waiting": _hex(KIND_COLORS["waiting"]),
    "cleaning": _hex(KIND_COLORS["cleaning"]),
    "failed": _hex(KIND_COLORS["failed"]),
}
LEVEL = {name: "ERROR" for name in LOST_EVENTS} | {
    "divergence": "ERROR",
    "slipped": "WARN",
    "invalid_action": "WARN",
    "get_missed": "WARN",
    "in_position_timeout": "WARN",
    "fault": "WARN",
    "process_hold": "WARN",
}
TILE_HALF_HEIGHT_M = 0.006
HIDDEN_GROUP = 3  # geoms in this group and above are not drawn (MuJoCo's viewer hides them too)
KPI_PERIOD_S = 1.0  # one KPI sample per simulated second at most
TIMETABLE_SPAN_S = 600.0
PLAYBACK_SPEED = 10.0  # simulated seconds per second of playback: a half-hour run plays in three minutes
TIMETABLE_IMAGES_MAX = 12


def _rgba(rgba: np.ndarray) -> tuple[int, int, int, int]:
    return tuple(int(round(255 * float(x))) for x in rgba)  # type: ignore[return-value]


def check_recordable(engine: str) -> None:
    """Recordings need a contact-physics engine (physics, or warp): they show the bodies' motion."""
    from glasstwin.twin import CONTACT_ENGINES

    if engine not in CONTACT_ENGINES:
        raise GlasstwinError(
            f"--rrd: a recording shows the bodies' motion, which only the physics engine simulates "
            f"(this run uses '{engine}'); record with --engine physics"
        )


def chamber_display_states(cell: CellModel, c: int) -> list[str]:
    """Each station's state as the tile shows it (a failure shows over anything else)."""
    states, avail = rules.chamber_state(cell)[c], rules.availability_state(cell)[c]
    out = []
    for k in range(cell.K):
        if avail[k] == FAILED:
            out.append("failed")
        elif avail[k] == CLEANING:
            out.append("cleaning")
        elif states[k] == PROCESSING:
            out.append("processing")
        elif states[k] == PROCESSED and not cell.is_loader[k]:
            out.append("done waiting")
        elif states[k] in (UNPROCESSED, PROCESSED):
            out.append("glass waiting")
        else:
            out.append("idle")
    return out


def glass_display_states(cell: CellModel, c: int) -> list[str | None]:
    """Each pool slot's glass state; None for a slot whose glass is not in the cell."""
    states = rules.chamber_state(cell)[c]
    route_done = rules.route_done(cell, c)
    out: list[str | None] = []
    for g in range(cell.G):
        where = int(cell.glass_where[c, g])
        if where < 0:
            out.append(None)
        elif where >= cell.K:
            out.append("on a hand")
        elif states[where] == PROCESSING:
            out.append("processing")
        else:
            out.append("processed" if route_done[g] or states[where] == PROCESSED else "unprocessed")
    return out


def occupancy_path(row: str) -> str:
    """``occupancy/hand_0`` for the timetable's row ``hand 0`` (entity paths take no spaces)."""
    return "occupancy/" + row.replace(" ", "_")


def occupancy_changes(rows: dict[str, list[tuple[float, float, str]]]) -> dict[str, tuple[list[float], list[str]]]:
    """The timetable's rows as state changes: at each instant the interval drawn on top (``holding`` under
    moves, gets and puts; else the latest started), ``idle`` where nothing is drawn."""
    out = {}
    for name, intervals in rows.items():
        cuts = sorted({t for t0, t1, _ in intervals for t in (t0, t1)})
        times, states = [], []
        for a, b in zip(cuts, cuts[1:], strict=False):
            mid = 0.5 * (a + b)
            cover = [(kind != "holding", t0, kind) for t0, t1, kind in intervals if t0 <= mid < t1]
            state = max(cover)[2] if cover else "idle"
            if not states or states[-1] != state:
                times.append(a)
                states.append(state)
        if cuts and (not states or states[-1] != "idle"):
            times.append(cuts[-1])
            states.append("idle")
        out[name] = (times, states)
    return out


class RerunRecorder:
    """Record cell ``cell_index`` of a :class:`CellModel` to an ``.rrd`` file while it runs."""

    def __init__(
        self,
        path: str | Path,
        scene: CompiledScene,
        policy: str,
        cell_index: int = 0,
        hz: float = 10.0,
        seed: int = 0,
        bound_per_h: float | None = None,
    ):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.scene, self.policy, self.c, self.period_s = scene, policy, cell_index, 1.0 / hz
        self.seed, self.bound_per_h = seed, bound_per_h
        self.recording_id = str(uuid.uuid4())
        self.rec = rr.RecordingStream("glasstwin", recording_id=self.recording_id)
        self.rec.save(str(self.path), default_blueprint=self._blueprint())
        self.rec.send_recording_name(f"{scene.recipe.name} · {policy} · seed {seed}")
        self.rec.send_property("run", rr.AnyValues(layout=scene.recipe.name, policy=policy, seed=seed))
        self.model = m = scene.model
        self.data = mujoco.MjData(m)
        self.moving = [b for b in range(1, m.nbody) if self._moves(b)]
        self.body_names = [m.body(b).name or f"body{b}" for b in range(m.nbody)]
        self.glass_bodies = list(scene.names.glass_bodies)
        self.glass_body_ids = [m.body(name).id for name in self.glass_bodies]
        self.samples: dict[int, tuple[list[float], list[np.ndarray], list[np.ndarray]]] = {b: ([], [], []) for b in self.moving}
        self.recent_pose = {b: deque(maxlen=200) for b in self.glass_body_ids}  # where a lost glass was
        self.last_sample_t = -np.inf
        self.last_kpi_t = -np.inf
        self.n_events = 0  # events of the cell's log seen so far
        self.n_logged = 0  # events written (their order, for events at the same instant)
        self.reward = 0.0
        self.deliveries: list[float] = []
        self.lost = 0
        self.slipped = 0
        self.glass_state: list[str | None] = []
        self.chamber_state: list[str] = []
        self.brain_decisions = 0
        self.cell: CellModel | None = None
        self._log_static()

    # -- layout of the viewer --------------------------------------------------------------------
    def _blueprint(self) -> rrb.Blueprint:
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
                    rrb.Spatial3DView(origin="/cell", name="cell", eye_controls=self._eye()),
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

    def _eye(self) -> rrb.EyeControls3D:
        """A camera framed on the stations and the robot (the pool's parked glass is far away)."""
        xy = np.array([[st.x_m, st.y_m] for st in self.scene.geometry.stations] + [[0.0, 0.0]])
        centre = 0.5 * (xy.min(axis=0) + xy.max(axis=0))
        radius = float(np.max(np.linalg.norm(xy - centre, axis=1))) + 1.0
        target = (float(centre[0]), float(centre[1]), 0.6)
        eye = (target[0] + 0.7 * radius, target[1] - 1.1 * radius, 1.2 * radius)
        return rrb.EyeControls3D(kind="Orbital", position=eye, look_target=target, eye_up=(0.0, 0.0, 1.0))

    # -- what never changes ----------------------------------------------------------------------
    def _moves(self, b: int) -> bool:
        m = self.model
        while b > 0:
            if m.body_jntnum[b] > 0:
                return True
            b = m.body_parentid[b]
        return False

    def _geom_colors(self, gs: list[int]) -> list[tuple[int, int, int, int]]:
        """A geom's colour is its material's where it has one (MuJoCo keeps the default in geom_rgba)."""
        m = self.model
        return [_rgba(m.mat_rgba[m.geom_matid[g]] if m.geom_matid[g] >= 0 else m.geom_rgba[g]) for g in gs]

    def _log_static(self) -> None:
        m, rec = self.model, self.rec
        rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        mujoco.mj_forward(m, self.data)
        T = mujoco.mjtGeom
        glass = set(self.glass_body_ids)
        for b in range(1, m.nbody):
            path = f"cell/bodies/{self.body_names[b]}"
            if b not in self.moving:
                pose = rr.Transform3D(translation=self.data.xpos[b], quaternion=np.roll(self.data.xquat[b], -1))
                rec.log(path, pose, static=True)
            if b in glass:
                continue  # drawn on the timeline, in its state's colour (see on_step)
            by_type: dict[int, list[int]] = {}
            for g in range(m.ngeom):
                # Groups 0-2 are what MuJoCo's viewer shows by default; the models keep the primitives
                # that only carry mass or collide under a visual mesh in group 3.
                if m.geom_bodyid[g] == b and m.geom_group[g] < HIDDEN_GROUP:
                    by_type.setdefault(int(m.geom_type[g]), []).append(g)
            for g in by_type.get(int(T.mjGEOM_MESH), []):
                rec.log(f"{path}/meshes/{m.geom(g).name or g}", self._mesh(g), static=True)
            q = lambda gs: [np.roll(m.geom_quat[g], -1) for g in gs]  # noqa: E731  wxyz -> xyzw
            if gs := by_type.get(int(T.mjGEOM_BOX)):
                rec.log(
                    f"{path}/boxes",
                    rr.Boxes3D(
                        half_sizes=[m.geom_size[g] for g in gs],
                        centers=[m.geom_pos[g] for g in gs],
                        quaternions=q(gs),
                        colors=self._geom_colors(gs),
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
                        colors=self._geom_colors(gs),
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
                        colors=self._geom_colors(gs),
                        fill_mode="solid",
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
                        colors=self._geom_colors(gs),
                        fill_mode="solid",
                    ),
                    static=True,
                )
        top_z = self.scene.geometry.stage_z_m - PIN_LENGTH_M + TILE_HALF_HEIGHT_M + 0.001  # on the pedestal, under the pins
        for k, st in enumerate(self.scene.geometry.stations):
            rec.log(
                f"cell/status/{self.scene.recipe.chambers[k].name}",
                rr.Boxes3D.from_fields(
                    centers=[[st.x_m, st.y_m, top_z]],
                    half_sizes=[[st.stage_l_m / 2, st.stage_w_m / 2, TILE_HALF_HEIGHT_M]],
                    quaternions=[[0.0, 0.0, np.sin(st.heading_rad / 2), np.cos(st.heading_rad / 2)]],
                    fill_mode="solid",
                    show_labels=True,
                ),
                static=True,
            )
        series = {
            "kpi/throughput/glass_per_h": ("throughput (steady estimator)", "#2f7ed8"),
            "kpi/throughput/ceiling_per_h": ("ceiling (bound)", "#e0e0e0"),
            "kpi/glass/work_in_process": ("work in process", "#3cbf5a"),
            "kpi/glass/lost": ("lost (broken, dropped, scrapped)", "#c0392b"),
            "kpi/glass/slipped": ("slipped", "#e6a400"),
            "kpi/reward/cumulative": ("cumulative reward", "#8e6fc1"),
        }
        for path, (name, color) in series.items():
            rec.log(path, rr.SeriesLines(names=[name], colors=[_hex(color)], widths=[2.0]), static=True)
        states = list(KIND_COLORS) + ["idle"]
        config = rr.StateConfiguration(values=states, colors=[_hex(c) for c in KIND_COLORS.values()] + [_hex("#f4f4f4")])
        for row in [*self.scene.recipe.chambers]:
            rec.log(occupancy_path(row.name), config, static=True)
        for h in range(len(self.scene.geometry.hand_yaw_rad)):
            rec.log(occupancy_path(f"hand {h}"), config, static=True)
        rec.log(
            "meta/recipe",
            rr.TextDocument(yaml.safe_dump(self.scene.recipe.stored_dump(), sort_keys=False)),
            static=True,
        )

    def _mesh(self, g: int) -> rr.Mesh3D:
        """A mesh geom, solid in its material's colour, its vertices in its body's frame."""
        m = self.model
        mid = m.geom_dataid[g]
        v0, nv = m.mesh_vertadr[mid], m.mesh_vertnum[mid]
        f0, nf = m.mesh_faceadr[mid], m.mesh_facenum[mid]
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, m.geom_quat[g])
        verts = m.mesh_vert[v0 : v0 + nv] @ R.reshape(3, 3).T + m.geom_pos[g]
        faces = m.mesh_face[f0 : f0 + nf]
        normals = np.zeros_like(verts)  # per vertex, the area-weighted mean of its faces' normals
        face_n = np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]])
        for k in range(3):
            np.add.at(normals, faces[:, k], face_n)
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        return rr.Mesh3D(
            vertex_positions=verts,
            triangle_indices=faces,
            vertex_normals=normals,
            albedo_factor=self._geom_colors([g])[0],
        )

    def _capsule_half(self, g: int) -> np.ndarray:
        """Capsules3D starts at its translation and runs along its local z; MuJoCo's are centred."""
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, self.model.geom_quat[g])
        return R.reshape(3, 3)[:, 2] * self.model.geom_size[g][1]

    # -- hooks -----------------------------------------------------------------------------------
    def attach(self, cell: CellModel) -> None:
        check_recordable(cell.engine)
        self.cell = cell
        cell.trace = self.trace
        names = cell.action_names
        self.rec.log("meta/actions", rr.TextDocument("\n".join(f"{i}: {n}" for i, n in enumerate(names))), static=True)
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
        for b in self.glass_body_ids:
            self.recent_pose[b].append((t, self.data.xpos[b].copy(), np.roll(self.data.xquat[b], -1)))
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

    def on_choice(self, cell: CellModel, c: int, action: int, probabilities: np.ndarray) -> None:
        """A brain's decision in cell ``c``, before it is carried out: the action's name and the probabilities."""
        if c != self.c:
            return
        t = float(cell.time[self.c])
        names = cell.action_names
        valid = [i for i in np.argsort(-probabilities) if probabilities[i] > 0]
        line = "  ·  ".join(f"{names[i]} {probabilities[i]:.2f}" for i in valid[:6])
        self.rec.set_time(TIMELINE, duration=t)
        self.rec.log(
            "brain/action",
            rr.TextLog(f"{t:9.1f} s  {names[action]}  ({line})", level="INFO"),
            rr.AnyValues(
                action=names[action],
                probability=float(probabilities[action]),
                valid_actions=[names[i] for i in valid],
                valid_probabilities=[float(probabilities[i]) for i in valid],
            ),
        )
        self.rec.log("brain/probabilities", rr.BarChart(probabilities.astype(np.float32)))
        self.brain_decisions += 1

    def on_step(self, cell: CellModel, reward: float = 0.0) -> None:
        """After each decision: the new events, then state colours and KPIs where they changed."""
        c, rec = self.c, self.rec
        t = float(cell.time[c])
        self.reward += reward
        new = cell.events[c][self.n_events :]
        self.n_events = len(cell.events[c])
        for e in new:
            self._log_event(cell, e)
        # A state change is stamped at the last event about that glass or chamber in this step.
        last_t_glass = {e["glass"]: float(e["t"]) for e in new if e.get("glass", -1) >= 0}
        last_t_chamber = {e["chamber"]: float(e["t"]) for e in new if e.get("chamber")}
        names = cell.chamber_names
        chambers = chamber_display_states(cell, c)
        for k, state in enumerate(chambers):
            if not self.chamber_state or self.chamber_state[k] != state:
                rec.set_time(TIMELINE, duration=min(last_t_chamber.get(names[k], t), t))
                rec.log(
                    f"cell/status/{names[k]}",
                    rr.Boxes3D.from_fields(colors=[CHAMBER_COLORS[state]], labels=[f"{names[k]}: {state}"]),
                )
        self.chamber_state = chambers
        glass = glass_display_states(cell, c)
        for g, state in enumerate(glass):
            if self.glass_state and self.glass_state[g] == state:
                continue
            rec.set_time(TIMELINE, duration=min(last_t_glass.get(int(cell.glass_id[c, g]), t), t))
            path = f"cell/bodies/{self.glass_bodies[g]}/boxes"
            if state is None:
                rec.log(path, rr.Clear(recursive=False))
            else:
                rec.log(path, self._glass_box(g, GLASS_COLORS[state]))
        self.glass_state = glass
        rec.set_time(TIMELINE, duration=t)
        if t - self.last_kpi_t >= KPI_PERIOD_S:
            self._log_kpis(cell, t)

    def _glass_box(self, g: int, color: tuple[int, int, int, int]) -> rr.Boxes3D:
        geo = self.scene.geometry
        return rr.Boxes3D(
            half_sizes=[[geo.glass_l_m / 2, geo.glass_w_m / 2, geo.glass_t_m / 2]], colors=[color], fill_mode="solid"
        )

    def _log_event(self, cell: CellModel, e: dict) -> None:
        rec = self.rec
        rec.set_time(TIMELINE, duration=float(e["t"]))
        self.n_logged += 1
        columns = {k: v for k, v in e.items() if isinstance(v, (int, float, str)) and not (k == "glass" and v < 0)}
        rec.log(
            "events",
            rr.TextLog(describe_event(e), level=LEVEL.get(e["event"], "INFO")),
            rr.AnyValues(**columns, index=self.n_logged, record=json.dumps(e)),
        )
        ev = e["event"]
        if ev == "delivered":
            self.deliveries.append(float(e["t"]))
        elif ev == "slipped":
            self.slipped += 1
        elif ev in EXITS and EXITS[ev].lost:
            self.lost += 1
            self._mark_loss(cell, e)

    def _mark_loss(self, cell: CellModel, e: dict) -> None:
        """A red sheet where the glass was when it was lost, labelled with its cause; it stays for the run."""
        slots = np.flatnonzero(cell.glass_id[self.c] == e["glass"])
        if len(slots) == 0:
            return
        poses = [p for p in self.recent_pose[self.glass_body_ids[int(slots[0])]] if p[0] <= e["t"] + 1e-9]
        if not poses:
            return
        _, pos, quat = poses[-1]
        geo = self.scene.geometry
        self.rec.log(
            f"cell/lost/glass{e['glass']}",
            rr.Boxes3D(
                centers=[pos],
                half_sizes=[[geo.glass_l_m / 2, geo.glass_w_m / 2, geo.glass_t_m / 2]],
                quaternions=[quat],
                colors=[GLASS_COLORS["lost"]],
                labels=[f"glass {e['glass']} {e['event']}"],
                fill_mode="solid",
            ),
        )

    def _log_kpis(self, cell: CellModel, t: float) -> None:
        rec = self.rec
        rec.log("kpi/throughput/glass_per_h", rr.Scalars(steady_throughput_per_h(self.deliveries, t)))
        if self.bound_per_h is not None:
            rec.log("kpi/throughput/ceiling_per_h", rr.Scalars(self.bound_per_h))
        rec.log("kpi/glass/work_in_process", rr.Scalars(float(cell.inside_count()[self.c])))
        rec.log("kpi/glass/lost", rr.Scalars(float(self.lost)))
        rec.log("kpi/glass/slipped", rr.Scalars(float(self.slipped)))
        rec.log("kpi/reward/cumulative", rr.Scalars(self.reward))
        self.last_kpi_t = t

    # -- the end ---------------------------------------------------------------------------------
    def close(self, summary: dict) -> None:
        """Write the last samples, the occupancy timeline, the timetable images and the documents."""
        self._flush_samples()
        rec = self.rec
        sim_s = float(summary["sim_s"])
        events = self.cell.events[self.c] if self.cell is not None else []
        if self.cell is not None:
            rec.set_time(TIMELINE, duration=sim_s)
            self._log_kpis(self.cell, sim_s)
        if events:
            self._log_occupancy(events, summary, sim_s)
            self._log_timetables(events, summary, sim_s)
        summary = summary | {"format": FORMAT, "recording_id": self.recording_id, "seed": self.seed}
        summary["brain_decisions"] = self.brain_decisions
        rec.log("meta/summary", rr.TextDocument(json.dumps(summary, indent=2, default=str)), static=True)
        rec.log("meta/report", rr.TextDocument(report_markdown(summary), media_type=rr.MediaType.MARKDOWN), static=True)
        rec.flush()
        rec.disconnect()

    def _log_occupancy(self, events: list[dict], summary: dict, sim_s: float) -> None:
        rows = timetable_rows(events, summary["chambers"], summary["hands"], sim_s)
        for name, (times, states) in occupancy_changes(rows).items():
            if times:
                self.rec.send_columns(
                    occupancy_path(name),
                    indexes=[rr.TimeColumn(TIMELINE, duration=np.array(times))],
                    columns=rr.StateChange.columns(state=states),
                )

    def _log_timetables(self, events: list[dict], summary: dict, sim_s: float) -> None:
        """The ``glasstwin timetable`` chart per window (600 s, or a twelfth of a long run), shown from its start."""
        span = max(TIMETABLE_SPAN_S, sim_s / TIMETABLE_IMAGES_MAX)
        with tempfile.TemporaryDirectory() as tmp:
            for i, t0 in enumerate(np.arange(0.0, max(sim_s, 1e-9), span)):
                png = Path(tmp) / f"tt{i}.png"
                title = f"{summary['recipe']} · {summary['policy']}: {t0:.0f} to {t0 + span:.0f} s"
                plot_timetable(events, summary["chambers"], summary["hands"], png, float(t0), span, title=title)
                self.rec.set_time(TIMELINE, duration=float(t0))
                self.rec.log("timetable", rr.EncodedImage(contents=png.read_bytes(), media_type="image/png"))


def report_markdown(summary: dict) -> str:
    """The summary as a page a reviewer reads: the run, its KPIs against the ceiling, every lost glass."""
    k = summary.get("kpis", {})
    lines = [
        f"# {summary['recipe']} · {summary['policy']} · seed {summary.get('seed', 0)}",
        "",
        f"{summary['sim_s'] / 3600.0:.2f} simulated hours, {len(summary['chambers'])} stations, {summary['hands']} hand(s).",
        "",
        "| figure | value |",
        "|---|---|",
    ]
    rows = [
        ("throughput (glass/h)", k.get("throughput_per_h")),
        ("ceiling (glass/h)", summary.get("bound_per_h")),
        ("fraction of the ceiling", k.get("fraction_of_bound")),
        ("delivered", k.get("delivered")),
        ("lost", k.get("lost")),
        ("broken", k.get("broken")),
        ("dropped", k.get("dropped")),
        ("scrapped", k.get("scrapped")),
        ("slipped", k.get("slipped")),
        ("robot utilisation", k.get("robot_utilisation")),
        ("lead time p50 (s)", k.get("lead_time_p50_s")),
    ]
    for name, v in rows:
        if v is not None:
            lines.append(f"| {name} | {v:.4g} |" if isinstance(v, float) else f"| {name} | {v} |")
    lost = summary.get("lost_glass", [])
    lines += ["", f"## Lost glass ({len(lost)})", ""]
    lines += [f"- {g['t']:.1f} s: glass {g['glass']} {g['cause']} ({g.get('chamber') or 'on hand'})" for g in lost] or ["none"]
    return "\n".join(lines) + "\n"


def recording_summary(scene: CompiledScene, policy: str, cell: CellModel, kpis: dict, bound_per_h: float | None) -> dict:
    """What ``meta/summary`` holds: enough to review the run without the recipe or the twin."""
    c = 0
    lost = [
        {"t": e["t"], "glass": e["glass"], "cause": e["event"], "chamber": e.get("chamber"), "hand": e.get("hand")}
        for e in cell.events[c]
        if e["event"] in LOST_EVENTS
    ]
    return {
        "format": FORMAT,
        "recipe": scene.recipe.name,
        "policy": policy,
        "sim_s": float(cell.time[c]),
        "chambers": [ch.name for ch in scene.recipe.chambers],
        "hands": cell.H,
        "bound_per_h": bound_per_h,
        "kpis": kpis,
        "lost_glass": lost,
    }
