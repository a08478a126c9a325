"""The physics engine: N cells of one recipe on ``mujoco.batch``, contact physics and loss detection.

Each cell's macro action becomes acceleration-limited joint profiles (position-actuator controls
sampled per substep, :mod:`glasstwin.motion`) and the cells are stepped together in chunks, each
cell until its own action ends, so cells never idle inside each other's actions. Between chunks
the model's rules run (arrivals, process ends, settling) and the physics is read from every
substep's records:

* a glass held by its grip (``physics.grip: stick_slip``) slips at the substep the force it needs
  exceeds what friction gives (:mod:`glasstwin.engines.grip`),
* a contact force above ``glass.break_force_n`` breaks a glass,
* a glass that falls below every support is dropped,
* a glass sliding on a hand faster than ``SLIP_SPEED_M_S`` has slipped,
* divergence: MuJoCo's warning counters stop the cell; it reports a ``divergence`` and ends.

The breaks, drops, slips and divergence are found by :mod:`glasstwin.engines.detection`, and
the joint segments of each action are planned by :mod:`glasstwin.engines.planner`.

Waits advance to the next event; once everything rests the clocks advance without physics.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import mujoco.batch
import numpy as np

from glasstwin.engines.detection import DROP_DEPTH_M, Detection
from glasstwin.engines.detection import SLIP_SPEED_M_S as SLIP_SPEED_M_S
from glasstwin.engines.grip import _STATE_FIELDS as _STATE_FIELDS
from glasstwin.engines.grip import STATE, Grip
from glasstwin.engines.planner import act_index, actuators_of, home_target, plan_segments, set_base_target
from glasstwin.engines.ringing import Ringing
from glasstwin.motion import plan_controls
from glasstwin.scene.compiler import CompiledScene, park_position
from glasstwin.twin.actions import GET, ROTATE, WAIT
from glasstwin.twin.flow import EPS_S
from glasstwin.twin.model import CellModel

SETTLE_SPEED_M_S = 0.02
MAX_CHUNK_S = 0.5
REST_SPEED = 2e-3
WAIT_SETTLE_S = 0.5
IN_POSITION_HOLD_S = 0.02  # a motion not yet in position holds its target this long, then looks again
IN_POSITION_MAX_S = 2.0  # after this long a motion ends anyway and says so (an in_position_timeout event)


@dataclass
class _Plan:
    controls: np.ndarray
    done_step: int = 0
    action: tuple[int, int] | None = None  # (kind, arg) to finish when the controls have run
    held_steps: int = 0  # substeps held after the profile, waiting to be in position
    marks: list[tuple[int, str, int, int]] = field(default_factory=list)  # (substep, what, glass, hand): MARK_ORDER
    ringing_since: float | None = None  # a sheet's ringing holds the motion since then (s)


# What happens at a substep of a get or a put, in this order where several fall on one: a get's grip takes the
# sheet, its ringing starts and settles before the hand retracts; a put's sheet settles before the grip lets go.
MARK_ORDER = {"engage": 0, "ring_get": 1, "settle": 2, "release": 3, "ring_put": 4}


class PhysicsCell(Grip, Detection, Ringing, CellModel):
    """N cells of one recipe in contact physics, stepped together in native threads.

    The grip (:class:`~glasstwin.engines.grip.Grip`), the loss detection
    (:class:`~glasstwin.engines.detection.Detection`) and the sheets' bending
    (:class:`~glasstwin.engines.ringing.Ringing`) are mixins working on the cell's state.
    """

    engine = "physics"

    def __init__(
        self, scene: CompiledScene, n_cells: int = 1, nthread: int = 0, skip_idle: bool = True, log_events: bool = True
    ) -> None:
        super().__init__(scene, n_cells, log_events)
        self.model = m = scene.model
        self.skip_idle = skip_idle
        self.batch = self._make_batch(m, n_cells, nthread)
        self.act = actuators_of(scene)
        jq = lambda name: int(m.jnt_qposadr[m.joint(name).id])  # noqa: E731
        jv = lambda name: int(m.jnt_dofadr[m.joint(name).id])  # noqa: E731
        has_travel = self.act.travel is not None
        self.q_theta, self.v_theta = jq("theta"), jv("theta")
        self.q_travel = jq("travel") if has_travel else None
        self.v_travel = jv("travel") if has_travel else None
        self.q_ext = [jq(f"hand{h}_extend") for h in range(self.H)]
        self.v_ext = [jv(f"hand{h}_extend") for h in range(self.H)]
        self.q_lift = [jq(f"hand{h}_lift") for h in range(self.H)]
        self.v_lift = [jv(f"hand{h}_lift") for h in range(self.H)]
        self.glass_body = np.array([m.body(b).id for b in scene.names.glass_bodies])
        self.glass_qadr = np.array([jq(f"glass{g}_joint") for g in range(self.G)])
        self.glass_vadr = np.array([jv(f"glass{g}_joint") for g in range(self.G)])
        self.robot_dofs = np.array([jv(j) for j in scene.names.joints])
        self.contact_adr = np.array([int(m.sensor(s).adr[0]) for s in scene.names.contact_sensors])  # found, normal, ...
        self.chamber_sensor_adr = np.array([int(m.sensor(s).adr[0]) for s in scene.names.chamber_sensors])
        self.hand_sensor_adr = np.array([int(m.sensor(s).adr[0]) for s in scene.names.hand_sensors])
        self.park = np.array([park_position(self.geo, g) for g in range(self.G)])
        self.break_force = self.recipe.glass.break_force_n
        lowest_hand = min(self.geo.hand_base_z_m) + self.geo.lift_range_m[0]
        self.drop_z = min(self.geo.stage_z_m, lowest_hand) - DROP_DEPTH_M
        self.rest_z = self.geo.glass_rest_z_m
        # In-position window per robot joint (rad for the turret, m for the rest), in qpos order of joints.
        rb = self.recipe.robot
        self.joint_q = np.array([jq(j) for j in scene.names.joints])
        self.joint_target = np.array([act_index(m, j) for j in scene.names.joints])  # each joint's position actuator
        # A lift's position servo settles below its target by the weight of the glass it carries over its
        # stiffness (about 0.3 mm for 1.2 kg, 0.8 mm for 3.3 kg): the window counts from there.
        sag_m = {
            j: self.recipe.glass.mass_kg * 9.81 / float(m.actuator_gainprm[act_index(m, j), 0])
            for j in scene.names.joints
            if j.endswith("_lift")
        }
        self.in_position_tol = np.array(
            [
                math.radians(rb.in_position_deg) if j == "theta" else rb.in_position_mm * 1e-3 + sag_m.get(j, 0.0)
                for j in scene.names.joints
            ]
        )
        # Live views of the batch's state.
        self.qpos = self.batch.bind("qpos")
        self.qvel = self.batch.bind("qvel")
        self.ctrl = self.batch.bind("ctrl")
        self.time = self.batch.bind("time")
        self.gravcomp = self.batch.expand("body_gravcomp")
        self.target = np.zeros((n_cells, m.nu))  # the commanded pose at the end of each cell's last plan
        # Where each glass sat on its hand (hand frame, m) when it was picked up, and how far it moved since.
        self.carry_ref = np.zeros((n_cells, self.G, 2))
        self.carry_offset_m = np.zeros((n_cells, self.G))
        self._init_grip(scene)
        self._init_ringing(scene)
        # Optional observer of every substep: trace(cell_index, times_s, qpos) (the Rerun recorder).
        self.trace: Callable[[int, np.ndarray, np.ndarray], None] | None = None
        self.reset()

    def _make_batch(self, model: mujoco.MjModel, n_cells: int, nthread: int):
        """The simulator under the cells: CPU MuJoCo's batch (the Warp engine gives the same calls on a GPU)."""
        return mujoco.batch.Batch(model, n_cells, nthread=nthread, persistent=True)

    # ------------------------------------------------------------------------------------------
    # Engine hooks
    # ------------------------------------------------------------------------------------------
    def heading_rad(self) -> np.ndarray:
        return self.qpos[:, self.q_theta].copy()

    def _reset_engine(self, ids: np.ndarray) -> None:
        self.batch.reset(ids)  # also switches every grip weld off (the model's default)
        self.gripped[ids] = -1
        self._reset_ringing(ids)
        home = home_target(self, self.act, self.model.nu)
        for c in ids:
            self.target[c] = home
            q = self.qpos[c]
            q[self.q_theta] = home[self.act.theta]
            if self.q_travel is not None:
                q[self.q_travel] = home[self.act.travel]
            for h in range(self.H):
                q[self.q_lift[h]] = home[self.act.lift[h]]
            self.ctrl[c] = home
            self._park_glass(np.full(self.G, c), np.arange(self.G))
        self.batch.forward(ids)

    def _place_glass(self, ids: np.ndarray, slots: np.ndarray, k: int) -> None:
        st = self.geo.stations[k]
        yaw = st.heading_rad
        for c, g in zip(ids, slots, strict=True):
            a = self.glass_qadr[g]
            self.qpos[c, a : a + 3] = (st.x_m, st.y_m, self.rest_z + 2e-4)
            self.qpos[c, a + 3 : a + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
            self.qvel[c, self.glass_vadr[g] : self.glass_vadr[g] + 6] = 0.0
            self.gravcomp[c, self.glass_body[g]] = 0.0
        self.batch.forward(np.asarray(ids, dtype=np.int64))

    def _park_glass(self, ids: np.ndarray, slots: np.ndarray) -> None:
        """Park glass ``slots[i]`` of cell ``ids[i]`` out of the cell, floating (gravity compensated)."""
        for c, g in zip(ids, slots, strict=True):
            self._release(int(c), int(g))
            a = self.glass_qadr[g]
            self.qpos[c, a : a + 3] = self.park[g]
            self.qpos[c, a + 3 : a + 7] = (1.0, 0.0, 0.0, 0.0)
            v = self.glass_vadr[g]
            self.qvel[c, v : v + 6] = 0.0
            self.gravcomp[c, self.glass_body[g]] = 1.0

    def copy_cells(self, src: np.ndarray, dst: np.ndarray) -> None:
        """Refused: a cell here is also its bodies' MuJoCo state (positions, velocities, contacts, grip welds),
        which the batch cannot copy between cells; schedule searches run on the timed engine."""
        raise NotImplementedError("the physics engine cannot copy cells (their MuJoCo state): search on the timed engine")

    def place_robot(self, c: int, station: int) -> None:
        super().place_robot(c, station)
        set_base_target(self, self.act, self.target[c], station, int(self.front[c]))

    # ------------------------------------------------------------------------------------------
    # Carrying out the actions
    # ------------------------------------------------------------------------------------------
    def _execute(self, ids: np.ndarray, kind: np.ndarray, arg: np.ndarray, wait_s: np.ndarray, terms: dict) -> None:
        plans: dict[int, _Plan] = {}
        waits: dict[int, float] = {}
        for i, c in enumerate(ids):
            c, kd, ag = int(c), int(kind[i]), int(arg[i])
            if kd == WAIT:
                waits[c] = float(wait_s[i])
                continue
            front = int(self.turn_to_front[c] if kd == ROTATE else self.front[c])  # a rotate turns to its approach hand
            segs = plan_segments(self, self.act, self.target[c].copy(), int(self.station[c]), front, kd, ag)
            controls = plan_controls(self.target[c], segs, self.dt)
            if len(controls):
                self.target[c] = controls[-1]
            marks = self._grip_marks(c, kd, ag, segs) + self._ring_marks(c, kd, ag, segs, controls)
            plans[c] = _Plan(controls, action=(kd, ag), marks=sorted(marks, key=lambda m: (m[0], MARK_ORDER[m[1]])))
        if waits:
            self._run_waits(waits, terms)
        if plans:
            self._run_plans(plans, terms)

    def _at_rest(self, c: int) -> bool:
        if self.settling[c].any():
            return False
        v = self.qvel[c]
        if np.abs(v[self.robot_dofs]).max(initial=0.0) > REST_SPEED:
            return False
        for g in np.flatnonzero(self.glass_where[c] >= 0):
            if np.abs(v[self.glass_vadr[g] : self.glass_vadr[g] + 6]).max() > REST_SPEED:
                return False
        return True

    def _hold(self, c: int, n: int) -> _Plan:
        return _Plan(np.repeat(self.target[c][None, :], n, axis=0))

    def _run_waits(self, waits: dict[int, float], terms: dict) -> None:
        """Hold position until the wait ends; once everything rests, advance the clocks without physics.

        A short stepped settle comes first (the servos and the glass come to rest after a move);
        skipping is only taken when every robot joint and glass is still, so the result is the one
        stepping through would give.
        """
        total = {c: max(1, int(math.ceil(dur / self.dt - EPS_S))) for c, dur in waits.items()}
        settle = max(1, int(WAIT_SETTLE_S / self.dt))
        first = {
            c: 0 if self.skip_idle and self._at_rest(c) else (min(n, settle) if self.skip_idle else n) for c, n in total.items()
        }
        stepped = {c: self._hold(c, n) for c, n in first.items() if n > 0}
        if stepped:
            self._run_plans(stepped, terms)
        rest: dict[int, _Plan] = {}
        for c, n in total.items():
            left = n - first[c]
            if left <= 0 or self.fault[c]:
                continue
            if self._at_rest(c):
                self.time[c] += left * self.dt  # nothing moves: advance the clocks, skip the physics
                self._ring_idle(c, left)
            else:
                rest[c] = self._hold(c, left)
        if rest:
            self._run_plans(rest, terms)

    def _run_plans(self, plans: dict[int, _Plan], terms: dict) -> None:
        """Step the planned cells together, each until its own plan ends, checking every substep."""
        max_chunk = max(1, int(MAX_CHUNK_S / self.dt))
        while plans:
            active = np.array(sorted(plans), dtype=np.int64)
            remaining = np.array([len(plans[c].controls) - plans[c].done_step for c in active])
            chunk = int(min(max_chunk, remaining.min()))
            # End chunks exactly at arrivals so that a glass appears at its scheduled time, and at the
            # substeps where a grip is switched on or off.
            waiting = (self.chamber_glass[active, self.loader] < 0) & (self.next_arrival[active] > self.time[active] + EPS_S)
            if waiting.any():
                to_arrival = (self.next_arrival[active[waiting]] - self.time[active[waiting]]) / self.dt
                chunk = max(1, min(chunk, int(math.ceil(to_arrival.min() - EPS_S))))
            for c in active:
                p = plans[c]
                ahead = [step - p.done_step for step, *_ in p.marks if step > p.done_step]
                if ahead:
                    chunk = min(chunk, min(ahead))
            control = np.stack([plans[c].controls[plans[c].done_step : plans[c].done_step + chunk] for c in active])
            qvel_before = self.qvel[active].copy()
            # The full state of every substep only while a weld holds glass (grips change only between chunks).
            held = self.grip and bool((self.gripped[active] >= 0).any())
            record = ("sensordata", "qpos", "qvel", STATE) if held else ("sensordata", "qpos", "qvel")
            rec = self.batch.rollout(
                chunk,
                control=control,
                control_spec=int(mujoco.mjtState.mjSTATE_CTRL),
                record=record,
                ids=active,
            )
            # A cell whose grip let go mid-chunk goes back to that substep; it runs on from there next time.
            steps = np.full(len(active), chunk)
            for i, c in enumerate(active):
                cut = self._grip_cut(int(c), rec["qvel"][i], qvel_before[i], rec["qpos"][i]) if held else None
                if cut is not None:
                    steps[i] = cut + 1
                    self._restore(int(c), rec[STATE][i, cut])
            for n in np.unique(steps):
                idx = np.flatnonzero(steps == n)
                part = {key: value[idx, :n] for key, value in rec.items() if key != STATE}
                self._after_chunk(active[idx], part, int(n), plans, terms)

    def _after_chunk(
        self, active: np.ndarray, rec: dict[str, np.ndarray], chunk: int, plans: dict[int, _Plan], terms: dict
    ) -> None:
        """Read the records of the cells that ran ``chunk`` substeps; finish the actions that ended."""
        self._detect(active, rec, terms)
        self._ring_chunk(active, rec["qpos"], rec["qvel"], terms)
        if self.trace is not None:
            offsets = self.dt * np.arange(chunk - 1, -1, -1)
            for i, c in enumerate(active):
                self.trace(int(c), float(self.time[c]) - offsets, rec["qpos"][i])
        self._process_clock(active)
        for i, c in enumerate(active):
            c = int(c)
            p = plans[c]
            p.done_step += chunk
            self._run_marks(c, p, terms)
            self._settle(c, terms)
            if p.done_step >= len(p.controls) and p.action is not None and not self.fault[c]:
                if not self._in_position(c, rec["qpos"][i, -1], rec["qvel"][i, -1], p):
                    continue  # held a little longer; the action ends once the robot is there
            if self.fault[c] or p.done_step >= len(p.controls):
                if p.action is not None and not self.fault[c]:
                    kd, ag = p.action
                    lifted = np.array([kd != GET or self._lifted(c, int(self.chamber_glass[c, self.station[c]]))])
                    self._finish(np.array([c]), np.array([kd]), np.array([ag]), lifted)
                    if kd == GET and self.hand_glass[c, ag] >= 0:
                        g = int(self.hand_glass[c, ag])
                        self.carry_ref[c, g] = self._on_hand_xy(self.qpos[c][None], g, ag)[0]
                        self.carry_offset_m[c, g] = 0.0
                self._settle(c, terms)
                del plans[c]
        self._arrivals(active)

    def _run_marks(self, c: int, p: _Plan, terms: dict) -> None:
        """Carry out the marks at this substep of the plan, in order; a settle that must wait holds the pose there
        (rows inserted into the controls) and moves itself and every later mark by as much."""
        i = 0
        while i < len(p.marks):
            step, what, g, h = p.marks[i]
            if step == p.done_step and not self.fault[c]:
                held = 0
                if what == "engage":
                    self._engage(c, g, h)
                elif what == "release":
                    self._release(c, g)
                else:
                    held = self._ring_mark(c, p, what, g, h, terms)
                if held:
                    row = p.controls[p.done_step - 1].copy() if p.done_step > 0 else self.target[c].copy()
                    row[len(row) // 2 :] = 0.0  # hold the position, no feed-forward velocity
                    hold = np.repeat(row[None, :], held, axis=0)
                    p.controls = np.concatenate([p.controls[: p.done_step], hold, p.controls[p.done_step :]])
                    p.marks[i:] = [(s + held, *rest) for s, *rest in p.marks[i:]]
            i += 1

    def _in_position(self, c: int, qpos: np.ndarray, qvel: np.ndarray, plan: _Plan) -> bool:
        """Every joint within its window of the target and nearly at rest; else hold the target a little longer.

        A motion ends when the robot is where it was sent (the controller's in-position signal), not
        when its profile ends, so an action lasts what the physics took.
        """
        err = np.abs(qpos[self.joint_q] - self.target[c, self.joint_target])
        speed = np.abs(qvel[self.robot_dofs])
        if (err <= self.in_position_tol).all() and (speed * 0.1 <= self.in_position_tol).all():
            return True
        if plan.held_steps * self.dt >= IN_POSITION_MAX_S:
            self._log(c, "in_position_timeout", error=[round(float(e), 6) for e in err])
            return True
        n = max(1, int(round(IN_POSITION_HOLD_S / self.dt)))
        plan.controls = np.concatenate([plan.controls, np.repeat(self.target[c][None, :], n, axis=0)])
        plan.held_steps += n
        return False

    def _settle(self, c: int, terms: dict) -> None:
        """A glass put on a stage counts as placed once it rests there."""
        for k in np.flatnonzero(self.settling[c]):
            g = self.chamber_glass[c, k]
            if g >= 0 and float(np.linalg.norm(self.qvel[c, self.glass_vadr[g] : self.glass_vadr[g] + 3])) > SETTLE_SPEED_M_S:
                continue
            self._settled(c, int(k), terms)
