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
* ``cell/bodies/glass<slot>/sheet``: with the bending model (docs/physics.md), the sheet as it bends, true
  to scale in its body's frame, coloured by its stress over its strength (green to red), logged at each
  decision while it rings on a fork and once on each stage.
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
import yaml

from glasstwin.errors import GlasstwinError
from glasstwin.metrics.kpis import steady_throughput_per_h
from glasstwin.review.layout import TIMELINE, blueprint, log_styles, occupancy_path
from glasstwin.review.report import (
    FORMAT,
    recording_summary,  # noqa: F401  (the recorder's callers import it from here)
    report_markdown,
)
from glasstwin.review.scene_to_rerun import glass_box, hex_rgba, log_scene, moving_bodies, sheet_mesh
from glasstwin.review.timetable import KIND_COLORS, plot_timetable, timetable_rows
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin import rules
from glasstwin.twin.chambers import BEHAVIOURS
from glasstwin.twin.describe import describe_event
from glasstwin.twin.events import EXITS, LOST_EVENTS
from glasstwin.twin.model import CellModel
from glasstwin.twin.rules import PROCESSED, PROCESSING, UNPROCESSED

# Glass colours: the state a reviewer follows a glass through.
GLASS_COLORS = {
    "unprocessed": hex_rgba("#2f7ed8"),
    "processing": hex_rgba(KIND_COLORS["processing"]),
    "processed": hex_rgba("#3cbf5a"),
    "on a hand": hex_rgba("#f2d13a"),
    "lost": hex_rgba("#c0392b"),
}
# Chamber tiles: the timetable's colours where the state is the same.
CHAMBER_COLORS = {
    "idle": hex_rgba("#f4f4f4"),
    "glass waiting": hex_rgba("#9ec5f0"),
    "processing": hex_rgba(KIND_COLORS["processing"]),
    "done waiting": hex_rgba(KIND_COLORS["waiting"]),
} | {B.display: hex_rgba(KIND_COLORS[B.display]) for B in BEHAVIOURS if B.display}
LEVEL = {name: "ERROR" for name in LOST_EVENTS} | {
    "divergence": "ERROR",
    "slipped": "WARN",
    "invalid_action": "WARN",
    "get_missed": "WARN",
    "in_position_timeout": "WARN",
    "fault": "WARN",
    "process_hold": "WARN",
}
KPI_PERIOD_S = 1.0  # one KPI sample per simulated second at most
TIMETABLE_SPAN_S = 600.0
TIMETABLE_IMAGES_MAX = 12


def check_recordable(engine: str) -> None:
    """Recordings need a contact-physics engine (physics, or warp): they show the bodies' motion."""
    from glasstwin.engines import CONTACT_ENGINES

    if engine not in CONTACT_ENGINES:
        raise GlasstwinError(
            f"--rrd: a recording shows the bodies' motion, which only the physics engine simulates "
            f"(this run uses '{engine}'); record with --engine physics"
        )


def chamber_display_states(cell: CellModel, c: int) -> list[str]:
    """Each station's state as the tile shows it (a chamber behaviour's state, failed first, over the glass's)."""
    states, shown = rules.chamber_state(cell)[c], cell.display_state()[c]
    out = []
    for k in range(cell.K):
        if shown[k]:
            out.append(shown[k])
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
        self.rec.save(str(self.path), default_blueprint=blueprint(scene))
        self.rec.send_recording_name(f"{scene.recipe.name} · {policy} · seed {seed}")
        self.rec.send_property("run", rr.AnyValues(layout=scene.recipe.name, policy=policy, seed=seed))
        self.model = m = scene.model
        self.data = mujoco.MjData(m)
        self.moving = moving_bodies(m)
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
        self.sheet_logged: dict[int, tuple] = {}  # what each slot's bent sheet was last logged as
        self.chamber_state: list[str] = []
        self.brain_decisions = 0
        self.cell: CellModel | None = None
        log_scene(self.rec, scene, self.data, self.moving, self.body_names, self.glass_body_ids)
        log_styles(self.rec, scene)
        self.rec.log("meta/recipe", rr.TextDocument(yaml.safe_dump(scene.recipe.stored_dump(), sort_keys=False)), static=True)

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
                rec.log(path, glass_box(self.scene, GLASS_COLORS[state]))
        self.glass_state = glass
        rec.set_time(TIMELINE, duration=t)
        if cell.bending is not None:
            self._log_sheets(cell)
        if t - self.last_kpi_t >= KPI_PERIOD_S:
            self._log_kpis(cell, t)

    def _log_sheets(self, cell: CellModel) -> None:
        """Each sheet as the bending model has it now (its sag and ringing, true to scale, coloured by its stress
        over the strength: green none, red at breaking), on a grid of at most ``SHEET_NODES`` a side."""
        strength = cell.bending.strength_pa
        for g in range(cell.G):
            path = f"cell/bodies/{self.glass_bodies[g]}/sheet"
            shape = cell.sheet_shape(self.c, g)
            if shape is None:
                if self.sheet_logged.pop(g, None) is not None:
                    self.rec.log(path, rr.Clear(recursive=False))
                continue
            w, stress, modes = shape
            key = (modes.name, round(float(np.abs(w).max()), 5))
            if self.sheet_logged.get(g) == key:
                continue  # unchanged (a sheet resting on a stage)
            self.sheet_logged[g] = key
            self.rec.log(path, sheet_mesh(modes.x_m, modes.y_m, w, stress / strength, self.scene.geometry.glass_t_m))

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
