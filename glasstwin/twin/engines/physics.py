"""The physics engine: N cells of one recipe on ``mujoco.batch``, contact physics and loss detection.

Each cell's macro action becomes acceleration-limited joint profiles (position-actuator controls
sampled per substep, :mod:`glasstwin.motion`) and the cells are stepped together in chunks, each
cell until its own action ends, so cells never idle inside each other's actions. Between chunks
the model's rules run (arrivals, process ends, settling) and the physics is read from every
substep's records:

* a glass held by its grip (``physics.grip: stick_slip``) slips at the substep the force it needs
  exceeds what friction gives (see :class:`PhysicsCell`'s grip methods),
* a contact force above ``glass.break_force_n`` breaks a glass,
* a glass that falls below every support is dropped,
* a glass sliding on a hand faster than ``SLIP_SPEED_M_S`` has slipped,
* divergence: MuJoCo's warning counters stop the cell; it reports a ``divergence`` and ends.

Waits advance to the next event; once everything rests the clocks advance without physics.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import mujoco.batch
import numpy as np

from glasstwin.motion import Segment, plan_controls, shortest_angle, si_limits
from glasstwin.recipe.model import MOTION_AXES
from glasstwin.scene.compiler import CompiledScene, grip_name, park_position
from glasstwin.twin.actions import GET, PUT, ROTATE, WAIT
from glasstwin.twin.flow import EPS_S
from glasstwin.twin.model import CellModel

SLIP_SPEED_M_S = 0.05  # relative glass-on-hand speed that counts as slipping (friction creep is ~5 mm/s)
DROP_DEPTH_M = 0.15  # a glass this far below the stage height has left every support
SETTLE_SPEED_M_S = 0.02
MAX_CHUNK_S = 0.5
REST_SPEED = 2e-3
WAIT_SETTLE_S = 0.5
IN_POSITION_HOLD_S = 0.02  # a motion not yet in position holds its target this long, then looks again
IN_POSITION_MAX_S = 2.0  # after this long a motion ends anyway and says so (an in_position_timeout event)

WARNING_NAMES = [w for w in mujoco.mjtWarning.__members__ if w != "mjNWARNING"]
# The components of a batch row (mjSTATE_INTEGRATION) in their order, and the MjData field of each.
_STATE_FIELDS = [
    ("mjSTATE_TIME", "time"),
    ("mjSTATE_QPOS", "qpos"),
    ("mjSTATE_QVEL", "qvel"),
    ("mjSTATE_ACT", "act"),
    ("mjSTATE_HISTORY", "history"),
    ("mjSTATE_WARMSTART", "qacc_warmstart"),
    ("mjSTATE_CTRL", "ctrl"),
    ("mjSTATE_QFRC_APPLIED", "qfrc_applied"),
    ("mjSTATE_XFRC_APPLIED", "xfrc_applied"),
    ("mjSTATE_EQ_ACTIVE", "eq_active"),
    ("mjSTATE_MOCAP_POS", "mocap_pos"),
    ("mjSTATE_MOCAP_QUAT", "mocap_quat"),
    ("mjSTATE_USERDATA", "userdata"),
    ("mjSTATE_PLUGIN", "plugin_state"),
    ("mjSTATE_PLASTIC", "plastic"),
]
STATE = int(mujoco.mjtState.mjSTATE_INTEGRATION)


@dataclass
class _Plan:
    controls: np.ndarray
    done_step: int = 0
    action: tuple[int, int] | None = None  # (kind, arg) to finish when the controls have run
    held_steps: int = 0  # substeps held after the profile, waiting to be in position
    marks: list[tuple[int, str, int, int]] = field(default_factory=list)  # (substep, "engage"/"release", glass, hand)


@dataclass
class Actuators:
    """Actuator indices of the robot's joints and the recipe's speed limits (SI units)."""

    theta: int
    travel: int | None
    lift: list[int]
    extend: list[int]
    limits: dict[str, tuple[float, float]] = field(default_factory=dict)  # joint kind -> (v_max, a_max)


def plan_segments(
    cell: CellModel, act: Actuators, target: np.ndarray, station: int, front: int, kind: int, arg: int
) -> list[Segment]:
    """The motion of one macro action, planned from the commanded ``target`` (updated in place).

    A rotate turns the turret (and moves the track) to put hand ``front`` (the rotate's approach hand,
    :func:`glasstwin.twin.rules.approach_hand`) before a station; a get
    lowers the lift(s), extends, lifts and retracts; a put the reverse. Each segment is planned from
    where the previous one ends, not from where the hand is now: a get that starts with the hand
    already high (its glass lost on the way) must still lift.
    """
    geo = cell.geo
    segs: list[Segment] = []

    def turn(k: int, hand: int) -> None:
        st = geo.stations[k]
        cur = target[act.theta]
        goal = cur + shortest_angle(st.heading_rad - geo.hand_yaw_rad[hand] - cur)
        seg = Segment()
        if abs(goal - cur) > 1e-9:
            seg.move(act.theta, goal, *act.limits["rotation"])
            target[act.theta] = goal
        if act.travel is not None and abs(target[act.travel] - st.track_m) > 1e-9:
            seg.move(act.travel, st.track_m, *act.limits["travel"])
            target[act.travel] = st.track_m
        if seg.moves:
            segs.append(seg)

    def lift(hand: int, level: str) -> None:
        value = geo.lift_target_m(hand, level)
        seg = Segment()
        for h in range(cell.H) if cell.stacked else [hand]:
            if abs(target[act.lift[h]] - value) > 1e-9:
                seg.move(act.lift[h], value, *act.limits["lift"])
                target[act.lift[h]] = value
        if seg.moves:
            segs.append(seg)

    def extend(hand: int, value: float) -> None:
        tag = "reach" if value > 0.0 else "retract"
        segs.append(Segment(tag).move(act.extend[hand], value, *act.limits["extension"]))
        target[act.extend[hand]] = value

    if kind == ROTATE:
        turn(arg, front)
    elif kind in (GET, PUT):
        h = arg
        if cell.opposed and front != h:
            turn(station, h)
        first, second = ("low", "high") if kind == GET else ("high", "low")
        lift(h, first)
        extend(h, geo.stations[station].stroke_m)
        lift(h, second)
        extend(h, 0.0)
    return segs


def home_target(cell: CellModel, act: Actuators, nu: int) -> np.ndarray:
    """The commanded pose at an episode start: facing the loader with hand 0, lifts low, hands retracted."""
    target = np.zeros(nu)
    st = cell.geo.stations[cell.loader]
    target[act.theta] = st.heading_rad - cell.geo.hand_yaw_rad[0]
    if act.travel is not None:
        target[act.travel] = st.track_m
    for h in range(cell.H):
        target[act.lift[h]] = cell.geo.lift_target_m(0 if cell.stacked else h, "low")
    return target


def act_index(m: mujoco.MjModel, name: str) -> int:
    return int(m.actuator(name).id)


def actuators_of(scene: CompiledScene) -> Actuators:
    m, rb, H = scene.model, scene.recipe.robot, scene.recipe.robot.arms
    act = {m.actuator(i).name: i for i in range(m.nu)}
    return Actuators(
        theta=act["theta"],
        travel=act.get("travel"),
        lift=[act[f"hand{h}_lift"] for h in range(H)],
        extend=[act[f"hand{h}_extend"] for h in range(H)],
        limits={axis: si_limits(rb, axis) for axis in MOTION_AXES},
    )


class PhysicsCell(CellModel):
    """N cells of one recipe in contact physics, stepped together in native threads."""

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
        self.target[c, self.act.theta] = float(self.station_heading_rad(np.array([station]), self.front[c : c + 1])[0])
        if self.act.travel is not None:
            self.target[c, self.act.travel] = self.geo.stations[station].track_m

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
            plans[c] = _Plan(controls, action=(kd, ag), marks=self._grip_marks(c, kd, ag, segs))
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
        if self.trace is not None:
            offsets = self.dt * np.arange(chunk - 1, -1, -1)
            for i, c in enumerate(active):
                self.trace(int(c), float(self.time[c]) - offsets, rec["qpos"][i])
        self._process_clock(active)
        for i, c in enumerate(active):
            c = int(c)
            p = plans[c]
            p.done_step += chunk
            for step, what, g, h in p.marks:
                if step == p.done_step and not self.fault[c]:
                    self._engage(c, g, h) if what == "engage" else self._release(c, g)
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

    # ------------------------------------------------------------------------------------------
    # The grip: a weld while friction can hold the glass, contact physics once it cannot
    # ------------------------------------------------------------------------------------------
    def _init_grip(self, scene: CompiledScene) -> None:
        """Ids and constants of the stick-slip grip (``physics.grip: stick_slip``).

        Why a weld: MuJoCo's friction is a soft velocity constraint with no position term, so a
        glass under a steady tangential demand creeps at a rate set by the contact's time constant,
        whatever the friction coefficient (16 mm per turn at the default 0.02 s; it needs a 0.5 ms
        substep to stay under 0.5 mm). Static friction does not creep: while the demand stays inside
        the friction limit the glass moves with the hand, which a weld gives exactly at today's substep.
        """
        m = self.model
        self.grip = self.recipe.physics.grip == "stick_slip"
        self.gripped = np.full((self.n, self.G), -1, dtype=np.int64)  # the hand whose weld holds glass g
        self.mu = self.recipe.glass.friction
        self.gravity = float(-m.opt.gravity[2])
        pad = m.geom("hand0_pad0").pos
        self.grip_radius_m = float(math.hypot(pad[0], pad[1]))  # the pads' distance from the glass centre
        self.glass_izz_per_kg = (self.geo.glass_l_m**2 + self.geo.glass_w_m**2) / 12.0
        self.grip_utilization = np.zeros((self.n, self.G))  # the largest demand / friction limit while held
        if not self.grip:
            return
        self.grip_eq = np.array([[m.equality(grip_name(g, h)).id for h in range(self.H)] for g in range(self.G)])
        self.fork_body = np.array([m.body(f"hand{h}_fork").id for h in range(self.H)])
        self.eq_active = self.batch.bind("eq_active")
        self.eq_data = self.batch.expand("eq_data")
        self.xpos = self.batch.bind("xpos")
        self.xquat = self.batch.bind("xquat")
        self.state_views = []
        for spec, name in _STATE_FIELDS:
            size = mujoco.mj_stateSize(m, int(getattr(mujoco.mjtState, spec)))
            self.state_views.append((size, self.batch.bind(name) if size else None))
        assert sum(size for size, _ in self.state_views) == self.batch.nstate

    def _grip_marks(self, c: int, kind: int, hand: int, segs: list) -> list[tuple[int, str, int, int]]:
        """Where a get switches its glass's grip on (lifted, before the hand retracts) and a put switches
        it off (the hand over the stage, before it lowers the glass onto the pins)."""
        if not self.grip or kind not in (GET, PUT):
            return []
        tags = [seg.tag for seg in segs]
        if kind == GET:
            g = int(self.chamber_glass[c, self.station[c]])
            at = tags.index("retract")
            return [(segs[at - 1].end_step, "engage", g, hand)] if g >= 0 and at > 0 else []
        g = int(self.hand_glass[c, hand])
        return [(segs[tags.index("reach")].end_step, "release", g, hand)] if g >= 0 else []

    def _engage(self, c: int, g: int, h: int) -> None:
        """Weld glass g to hand h where it rests now, if it rests on the hand's pads off its stage."""
        if g < 0 or self.glass_where[c, g] < 0 or self.gripped[c, g] >= 0:
            return
        if not (self._rests_on_hand(self.qpos[c][None], g, h)[0] and self._lifted(c, g)):
            return
        self.batch.forward(np.array([c], dtype=np.int64))
        f, b = self.fork_body[h], self.glass_body[g]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, self.xquat[c, f])
        relpos = rot.reshape(3, 3).T @ (self.xpos[c, b] - self.xpos[c, f])
        inv, relquat = np.zeros(4), np.zeros(4)
        mujoco.mju_negQuat(inv, self.xquat[c, f])
        mujoco.mju_mulQuat(relquat, inv, self.xquat[c, b])
        e = self.grip_eq[g, h]
        self.eq_data[c, e, :3] = 0.0  # anchor: the glass centre
        self.eq_data[c, e, 3:6] = relpos
        self.eq_data[c, e, 6:10] = relquat
        self.eq_data[c, e, 10] = 1.0  # torquescale
        self.eq_active[c, e] = 1.0
        self.gripped[c, g] = h

    def _release(self, c: int, g: int) -> None:
        if self.grip and self.gripped[c, g] >= 0:
            self.eq_active[c, self.grip_eq[g, self.gripped[c, g]]] = 0.0
            self.gripped[c, g] = -1

    def _grip_cut(self, c: int, qvel: np.ndarray, qvel_before: np.ndarray, qpos: np.ndarray) -> int | None:
        """The first substep of the chunk at which a held glass needs more than friction gives, or None.

        The force a held glass needs is its mass times the acceleration of the place on the hand where it
        rests (the rigid-body kinematics of the turret, track, extension and lift, from the joints'
        recorded velocities): a tangential force m |a_xy| and, since the glass turns with the turret, a
        torque I_zz |alpha| about its centre. Friction gives mu N, N = m (g + a_z); the two are combined
        as sqrt(F^2 + (T / r)^2) <= mu N with r the pads' distance from the glass centre. The glasses
        that exceed it at that substep are let go and logged as slipped there. (The glass's own
        acceleration is not used: while welded it rings with the pads at the substep's frequency, about
        1 m/s^2, a numerical effect no real glass has.)
        """
        held = np.flatnonzero(self.gripped[c] >= 0)
        if not len(held):
            return None
        vel = np.concatenate([qvel_before[None], qvel])
        acc = np.diff(vel, axis=0) / self.dt  # (steps, nv) joint accelerations
        w, alpha = qvel[:, self.v_theta], acc[:, self.v_theta]
        first, over_at = qvel.shape[0], {}
        for g in held:
            h = int(self.gripped[c, g])
            a = self.glass_qadr[g]
            p = qpos[:, a : a + 2].copy()  # the glass centre relative to the turret axis
            a_xy = np.zeros_like(p)
            if self.q_travel is not None:
                p[:, 0] -= qpos[:, self.q_travel]
                a_xy[:, 0] += acc[:, self.v_travel]
            heading = qpos[:, self.q_theta] + self.geo.hand_yaw_rad[h]
            u = np.stack([np.cos(heading), np.sin(heading)], axis=1)
            n = np.stack([-u[:, 1], u[:, 0]], axis=1)
            z_cross_p = np.stack([-p[:, 1], p[:, 0]], axis=1)
            e, e_dot = qvel[:, self.v_ext[h]], acc[:, self.v_ext[h]]
            a_xy += alpha[:, None] * z_cross_p - (w * w)[:, None] * p + (2 * e * w)[:, None] * n + e_dot[:, None] * u
            need = np.hypot(np.linalg.norm(a_xy, axis=1), self.glass_izz_per_kg * np.abs(alpha) / self.grip_radius_m)
            limit = self.mu * (self.gravity + acc[:, self.v_lift[h]])
            over = np.flatnonzero(need > limit)
            seen = need[: over[0]] / limit[: over[0]] if len(over) else need / limit
            if len(seen):
                self.grip_utilization[c, g] = max(self.grip_utilization[c, g], float(seen.max()))
            if len(over):
                over_at[int(g)] = int(over[0])
                first = min(first, int(over[0]))
        if not over_at:
            return None
        t = float(self.time[c]) - (qvel.shape[0] - 1 - first) * self.dt
        for g, k in over_at.items():
            if k == first:
                h = int(self.gripped[c, g])
                self._release(c, g)
                if not self.glass_slipped[c, g]:
                    self.glass_slipped[c, g] = True
                    self.counters.slipped[c] += 1
                    self._log(c, "slipped", g, hand=h, t=t, cause="friction limit")
        return first

    def _restore(self, c: int, row: np.ndarray) -> None:
        """Put cell c back to a recorded state (a row of the batch, mjSTATE_INTEGRATION), grips as they are now."""
        active = self.eq_active[c].copy() if self.grip else None
        offset = 0
        for size, view in self.state_views:
            if size:
                if view.ndim == 1:
                    view[c] = row[offset]
                else:
                    view[c] = row[offset : offset + size].reshape(view.shape[1:])
            offset += size
        if active is not None:
            self.eq_active[c] = active
        self.batch.forward(np.array([c], dtype=np.int64))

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

    def _lifted(self, c: int, g: int) -> bool:
        """Glass g is off its stage's pins (at least 10 mm above where it rests on them)."""
        return g < 0 or float(self.qpos[c, self.glass_qadr[g] + 2]) > self.rest_z + 0.010

    def _detect(self, active: np.ndarray, rec: dict[str, np.ndarray], terms: dict) -> None:
        """Breaks, drops, slips and divergence from the records of every substep of the chunk.

        Each is stamped with the substep at which it happened, not with the chunk's end.
        """
        sens, qpos, qvel = rec["sensordata"], rec["qpos"], rec["qvel"]
        steps = qpos.shape[1]
        normal = np.abs(sens[:, :, self.contact_adr + 1])  # (n, steps, G) normal force of the strongest contact
        warnings = self.batch.warning[active, :, 1]  # (n, mjNWARNING) counters since the last reset
        for i, c in enumerate(active):
            c = int(c)
            at = lambda step: float(self.time[c]) - (steps - 1 - step) * self.dt  # noqa: B023, E731
            err = self.batch.error(c)
            raised = [WARNING_NAMES[j] for j in np.flatnonzero(warnings[i])]
            if err or raised or not np.isfinite(qpos[i, -1]).all():
                self.fault[c] = True
                self._log(c, "divergence", message=err or ", ".join(raised) or "non-finite state")
                continue
            for g in np.flatnonzero(self.glass_where[c] >= 0):
                g = int(g)
                over = np.flatnonzero(normal[i, :, g] > self.break_force)
                if len(over):
                    force = float(normal[i, :, g].max())
                    self._exit(c, g, "broken", terms, t=at(int(over[0])), force_n=round(force, 2))
                    continue
                below = np.flatnonzero(qpos[i, :, self.glass_qadr[g] + 2] < self.drop_z)
                if len(below):
                    self._exit(c, g, "dropped", terms, t=at(int(below[0])))
                    continue
                where = self.glass_where[c, g]
                if where >= self.K:
                    h = int(where - self.K)
                    resting = self._rests_on_hand(qpos[i], g, h)
                    if resting.any():
                        moved = np.linalg.norm(self._on_hand_xy(qpos[i], g, h) - self.carry_ref[c, g], axis=1)[resting].max()
                        self.carry_offset_m[c, g] = max(self.carry_offset_m[c, g], float(moved))
                if where >= self.K and not self.glass_slipped[c, g]:
                    h = int(where - self.K)
                    speed = self._relative_speed(qpos[i], qvel[i], g, h)
                    fast = np.flatnonzero(speed > SLIP_SPEED_M_S)
                    if len(fast):
                        self.glass_slipped[c, g] = True
                        self.counters.slipped[c] += 1
                        self._log(c, "slipped", g, hand=h, t=at(int(fast[0])), speed_m_s=round(float(speed.max()), 4))

    def _carry_offset_mm(self, c: int, g: int) -> float | None:
        return round(1e3 * float(self.carry_offset_m[c, g]), 3)

    def _on_hand_xy(self, qpos: np.ndarray, g: int, h: int) -> np.ndarray:
        """(steps, 2) position of glass g in hand h's frame (along the stroke from the fork centre, across it)."""
        a = self.glass_qadr[g]
        heading = qpos[:, self.q_theta] + self.geo.hand_yaw_rad[h]
        rel = qpos[:, a : a + 2].copy()
        if self.q_travel is not None:
            rel[:, 0] -= qpos[:, self.q_travel]
        along = rel[:, 0] * np.cos(heading) + rel[:, 1] * np.sin(heading) - (self.geo.r_home_m + qpos[:, self.q_ext[h]])
        across = -rel[:, 0] * np.sin(heading) + rel[:, 1] * np.cos(heading)
        return np.stack([along, across], axis=1)

    def _relative_speed(self, qpos: np.ndarray, qvel: np.ndarray, g: int, h: int) -> np.ndarray:
        """Speed of glass g relative to the fork of hand h at each substep of a chunk (rigid-body kinematics);
        0 where the glass does not rest on the hand's pads."""
        a, v = self.glass_qadr[g], self.glass_vadr[g]
        p = qpos[:, a : a + 3]
        vg = qvel[:, v : v + 2]  # horizontal only: a glass set down on pins leaves the hand vertically
        w = qvel[:, self.v_theta]
        heading = qpos[:, self.q_theta] + self.geo.hand_yaw_rad[h]
        ext_dir = np.stack([np.cos(heading), np.sin(heading)], axis=1)
        base = np.zeros((len(p), 2))
        hand_v = np.zeros((len(p), 2))
        if self.q_travel is not None:
            base[:, 0] = qpos[:, self.q_travel]
            hand_v[:, 0] = qvel[:, self.v_travel]
        rel = p[:, :2] - base
        hand_v[:, 0] += -w * rel[:, 1] + qvel[:, self.v_ext[h]] * ext_dir[:, 0]
        hand_v[:, 1] += w * rel[:, 0] + qvel[:, self.v_ext[h]] * ext_dir[:, 1]
        # Only substeps where the glass rests on this hand's pads count (not while set down or picked up).
        return np.where(self._rests_on_hand(qpos, g, h), np.linalg.norm(vg - hand_v, axis=1), 0.0)

    def _rests_on_hand(self, qpos: np.ndarray, g: int, h: int) -> np.ndarray:
        """(steps,) the glass rests on hand h's pads (within 3 mm of their top), not set down or picked up."""
        pad_top = self.geo.hand_base_z_m[h] + qpos[:, self.q_lift[h]]
        return np.abs(qpos[:, self.glass_qadr[g] + 2] - self.geo.glass_t_m / 2 - pad_top) < 3e-3
