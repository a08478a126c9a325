"""The cell rules, in one place: glass flow, macro actions, physics events, rewards and the event log.

:class:`CellBatch` advances N cells of one compiled recipe on ``mujoco.batch``. The dm_control task
is the case N = 1, the training environment uses N > 1, and the Gymnasium adapter wraps the
dm_control environment: none of them holds a rule of its own.

One decision step: every cell is given an action; each cell's action becomes motion (actuator
controls sampled per substep) and the cells are stepped together in chunks, each cell until its own
action ends, so cells never idle inside each other's actions. Between chunks the rules run:

* arrivals at the loader (every ``input_interval_s`` while it is empty; held while occupied),
* processing (starts when a glass rests on a process stage, ends after ``process_time_s``),
* the unloader (a resting glass is counted, processed or not, and returns to the pool),
* physics events from every substep's records: a contact force above ``glass.break_force_n``
  breaks a glass, a glass that falls below every support is dropped, a glass sliding on a hand
  faster than ``SLIP_SPEED_M_S`` has slipped,
* divergence: MuJoCo's warning counters stop the simulation; the cell reports a fault and ends.

The event log (``CellBatch.events[cell]``) is the single record that KPIs, timetables and review
files are computed from.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import mujoco.batch
import numpy as np

from glasstwin.compiler import CompiledScene, park_position
from glasstwin.motion import Segment, plan_controls, shortest_angle
from glasstwin.recipe import HandLayout, Role

SLIP_SPEED_M_S = 0.05  # relative glass-on-hand speed that counts as slipping (friction creep is ~5 mm/s)
DROP_DEPTH_M = 0.15  # a glass this far below the stage height has left every support
SETTLE_SPEED_M_S = 0.02
MAX_CHUNK_S = 0.5
REST_SPEED = 2e-3
WAIT_SETTLE_S = 0.5

WARNING_NAMES = [w for w in mujoco.mjtWarning.__members__ if w != "mjNWARNING"]

# Glass process states, as seen by observations and the log.
EMPTY, UNPROCESSED, PROCESSING, PROCESSED = 0, 1, 2, 3


@dataclass
class ActionSpace:
    """The paper's discrete action set: rotate to chamber k, get/put with hand h, wait."""

    n_chambers: int
    n_hands: int

    @property
    def n(self) -> int:
        return self.n_chambers + 2 * self.n_hands + 1

    def rotate(self, k: int) -> int:
        return k

    def get(self, h: int) -> int:
        return self.n_chambers + 2 * h

    def put(self, h: int) -> int:
        return self.n_chambers + 2 * h + 1

    @property
    def wait(self) -> int:
        return self.n - 1

    def decode(self, a: int) -> tuple[str, int]:
        if not 0 <= a < self.n:
            raise ValueError(f"action {a} is out of range: this cell has {self.n} actions (0..{self.n - 1})")
        if a < self.n_chambers:
            return "rotate", a
        if a == self.n - 1:
            return "wait", -1
        h, kind = divmod(a - self.n_chambers, 2)
        return ("get", h) if kind == 0 else ("put", h)

    def names(self, chamber_names: list[str]) -> list[str]:
        out = [f"rotate_to_{c}" for c in chamber_names]
        for h in range(self.n_hands):
            out += [f"get_hand{h}", f"put_hand{h}"]
        return out + ["wait"]


@dataclass
class StepResult:
    """What one decision step gave each cell."""

    duration_s: np.ndarray
    reward: np.ndarray
    terms: dict[str, np.ndarray]
    invalid: np.ndarray
    fault: np.ndarray


@dataclass
class Counters:
    entered: np.ndarray
    delivered: np.ndarray
    unprocessed: np.ndarray
    broken: np.ndarray
    dropped: np.ndarray
    slipped: np.ndarray

    @classmethod
    def zeros(cls, n: int) -> Counters:
        return cls(*(np.zeros(n, dtype=np.int64) for _ in range(6)))

    def inside(self) -> np.ndarray:
        return self.entered - self.delivered - self.unprocessed - self.broken - self.dropped


@dataclass
class _Plan:
    controls: np.ndarray
    done_step: int = 0
    on_done: list = field(default_factory=list)


class CellBatch:
    """N cells of one recipe, stepped together in native threads."""

    def __init__(
        self, scene: CompiledScene, n_cells: int = 1, nthread: int = 0, skip_idle: bool = True, log_events: bool = True
    ) -> None:
        self.scene = scene
        self.recipe = recipe = scene.recipe
        self.geo = geo = scene.geometry
        self.model = m = scene.model
        self.n = n_cells
        self.dt = float(m.opt.timestep)
        self.skip_idle = skip_idle
        self.log_events = log_events
        self.batch = mujoco.batch.Batch(m, n_cells, nthread=nthread, persistent=True)
        self.K = len(recipe.chambers)
        self.H = recipe.robot.arms
        self.G = len(scene.names.glass_bodies)
        self.actions = ActionSpace(self.K, self.H)
        self.n_steps = recipe.n_steps
        self.loader = recipe.loader_index
        self.unloader = recipe.unloader_index
        self.step_of = np.array([st.step for st in geo.stations])
        self.process_time = np.array([st.process_time_s for st in geo.stations])
        self.stacked = self.H == 2 and recipe.robot.hands is HandLayout.stacked
        # --- ids, looked up once ----------------------------------------------------------------
        act = {m.actuator(i).name: i for i in range(m.nu)}
        self.a_theta = act["theta"]
        self.a_travel = act.get("travel")
        self.a_lift = [act[f"hand{h}_lift"] for h in range(self.H)]
        self.a_ext = [act[f"hand{h}_extend"] for h in range(self.H)]
        jq = lambda name: int(m.jnt_qposadr[m.joint(name).id])  # noqa: E731
        jv = lambda name: int(m.jnt_dofadr[m.joint(name).id])  # noqa: E731
        self.q_theta, self.v_theta = jq("theta"), jv("theta")
        self.q_travel = jq("travel") if self.a_travel is not None else None
        self.v_travel = jv("travel") if self.a_travel is not None else None
        self.q_ext = [jq(f"hand{h}_extend") for h in range(self.H)]
        self.v_ext = [jv(f"hand{h}_extend") for h in range(self.H)]
        self.v_lift = [jv(f"hand{h}_lift") for h in range(self.H)]
        self.q_lift = [jq(f"hand{h}_lift") for h in range(self.H)]
        self.glass_body = np.array([m.body(b).id for b in scene.names.glass_bodies])
        self.glass_qadr = np.array([jq(f"glass{g}_joint") for g in range(self.G)])
        self.glass_vadr = np.array([jv(f"glass{g}_joint") for g in range(self.G)])
        self.robot_dofs = np.array([jv(j) for j in scene.names.joints])
        self.fork_body = [m.body(f"hand{h}_fork").id for h in range(self.H)]
        cs = [m.sensor(s) for s in scene.names.contact_sensors]
        self.contact_adr = np.array([int(s.adr[0]) for s in cs])  # found, fx (normal), fy, fz
        self.chamber_sensor_adr = np.array([int(m.sensor(s).adr[0]) for s in scene.names.chamber_sensors])
        self.hand_sensor_adr = np.array([int(m.sensor(s).adr[0]) for s in scene.names.hand_sensors])
        self.park = np.array([park_position(geo, g) for g in range(self.G)])
        # --- speeds -----------------------------------------------------------------------------
        rb = recipe.robot
        self.rot_v, self.rot_a = math.radians(rb.rotation_speed_dps), math.radians(rb.rotation_accel_effective_dps2)
        self.ext_v, self.ext_a = rb.extension_speed_mm_s * 1e-3, rb.extension_accel_mm_s2 * 1e-3
        self.lift_v, self.lift_a = rb.lift_speed_mm_s * 1e-3, rb.lift_accel_mm_s2 * 1e-3
        self.trv_v, self.trv_a = rb.travel_speed_mm_s * 1e-3, rb.travel_accel_mm_s2 * 1e-3
        self.break_force = recipe.glass.break_force_n
        lowest_hand = min(geo.hand_base_z_m) + geo.lift_range_m[0]
        self.drop_z = min(geo.stage_z_m, lowest_hand) - DROP_DEPTH_M
        self.rw = recipe.rewards
        # --- live views ---------------------------------------------------------------------------
        self.qpos = self.batch.bind("qpos")
        self.qvel = self.batch.bind("qvel")
        self.ctrl = self.batch.bind("ctrl")
        self.time = self.batch.bind("time")
        self.gravcomp = self.batch.expand("body_gravcomp")
        # Optional observer of every substep: trace(cell_index, times_s, qpos) (the Rerun recorder).
        self.trace: Callable[[int, np.ndarray, np.ndarray], None] | None = None
        self.reset()

    # ------------------------------------------------------------------------------------------
    # Episode start
    # ------------------------------------------------------------------------------------------
    def reset(self, ids: np.ndarray | list[int] | None = None, seed: int | None = None) -> None:
        """Empty cells, robot at the loader with hand 0 in front, first glass arriving at t = 0."""
        ids = np.arange(self.n) if ids is None else np.asarray(ids, dtype=np.int64)
        if len(ids) == 0:
            return
        if not hasattr(self, "hand_glass"):
            n = self.n
            self.station = np.zeros(n, dtype=np.int64)
            self.front = np.zeros(n, dtype=np.int64)
            self.level_high = np.zeros((n, self.H), dtype=bool)
            self.hand_glass = -np.ones((n, self.H), dtype=np.int64)
            self.chamber_glass = -np.ones((n, self.K), dtype=np.int64)
            self.glass_steps = np.zeros((n, self.G), dtype=np.int64)
            self.glass_where = -np.ones((n, self.G), dtype=np.int64)  # -1 pool, k chamber, K+h hand
            self.glass_slipped = np.zeros((n, self.G), dtype=bool)
            self.glass_id = -np.ones((n, self.G), dtype=np.int64)  # serial number of the glass in the slot
            self.proc_start = np.full((n, self.K), np.inf)
            self.proc_end = np.full((n, self.K), np.inf)
            self.settling = np.zeros((n, self.K), dtype=bool)
            self.next_arrival = np.zeros(n)
            self.ready_since = np.full((n, self.K), np.inf)  # when each chamber's glass became ready to take
            self.counters = Counters.zeros(n)
            self.fault = np.zeros(n, dtype=bool)
            self.events: list[list[dict]] = [[] for _ in range(n)]
            self.target = np.zeros((n, self.model.nu))
        if seed is not None or not hasattr(self, "rngs"):
            # One stream per cell, so a cell's arrivals do not depend on how many cells run beside it.
            self.rngs = [np.random.default_rng((seed or 0, c)) for c in range(self.n)]
        self.batch.reset(ids)
        for c in ids:
            self.station[c] = self.loader
            self.front[c] = 0
            self.level_high[c] = False
            self.hand_glass[c] = -1
            self.chamber_glass[c] = -1
            self.glass_steps[c] = 0
            self.glass_where[c] = -1
            self.glass_slipped[c] = False
            self.glass_id[c] = -1
            self.proc_start[c] = np.inf
            self.proc_end[c] = np.inf
            self.settling[c] = False
            self.next_arrival[c] = 0.0
            self.ready_since[c] = np.inf
            self.fault[c] = False
            for f in ("entered", "delivered", "unprocessed", "broken", "dropped", "slipped"):
                getattr(self.counters, f)[c] = 0
            self.events[c] = []
            target = np.zeros(self.model.nu)
            st = self.geo.stations[self.loader]
            target[self.a_theta] = st.heading_rad - self.geo.hand_yaw_rad[0]
            if self.a_travel is not None:
                target[self.a_travel] = st.track_m
            for h in range(self.H):
                target[self.a_lift[h]] = self._lift_value(0, "low") if self.stacked else self._lift_value(h, "low")
            self.target[c] = target
            q = self.qpos[c]
            q[self.q_theta] = target[self.a_theta]
            if self.q_travel is not None:
                q[self.q_travel] = target[self.a_travel]
            for h in range(self.H):
                q[int(self.model.jnt_qposadr[self.model.joint(f"hand{h}_lift").id])] = target[self.a_lift[h]]
            for g in range(self.G):
                self._park(c, g)
            self.ctrl[c] = target
        self.batch.forward(ids)
        self._arrivals(ids)

    def _lift_value(self, hand: int, level: str) -> float:
        return self.geo.lift_target_m(hand, level)

    # ------------------------------------------------------------------------------------------
    # Glass bookkeeping
    # ------------------------------------------------------------------------------------------
    def _log(self, c: int, event: str, glass: int = -1, chamber: int = -1, hand: int = -1, **extra) -> None:
        if self.log_events:
            item = {
                "t": round(float(self.time[c]), 6),
                "event": event,
                "glass": int(self.glass_id[c, glass]) if glass >= 0 else -1,
                "chamber": self.recipe.chambers[chamber].name if chamber >= 0 else None,
                "hand": hand if hand >= 0 else None,
            }
            item.update(extra)
            self.events[c].append(item)

    def _park(self, c: int, g: int) -> None:
        a = self.glass_qadr[g]
        self.qpos[c, a : a + 3] = self.park[g]
        self.qpos[c, a + 3 : a + 7] = (1.0, 0.0, 0.0, 0.0)
        v = self.glass_vadr[g]
        self.qvel[c, v : v + 6] = 0.0
        self.gravcomp[c, self.glass_body[g]] = 1.0
        self.glass_where[c, g] = -1

    def _free_slot(self, c: int) -> int:
        free = np.flatnonzero(self.glass_where[c] < 0)
        return int(free[0])

    def _spawn(self, c: int, k: int) -> None:
        st = self.geo.stations[k]
        g = self._free_slot(c)
        a = self.glass_qadr[g]
        z = self.geo.stage_z_m + self.geo.glass_t_m / 2 + 2e-4
        self.qpos[c, a : a + 3] = (st.x_m, st.y_m, z)
        yaw = st.heading_rad
        self.qpos[c, a + 3 : a + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        self.qvel[c, self.glass_vadr[g] : self.glass_vadr[g] + 6] = 0.0
        self.gravcomp[c, self.glass_body[g]] = 0.0
        self.glass_where[c, g] = k
        self.glass_steps[c, g] = 0
        self.glass_slipped[c, g] = False
        self.glass_id[c, g] = int(self.counters.entered[c])
        self.counters.entered[c] += 1
        self.chamber_glass[c, k] = g
        self.ready_since[c, k] = float(self.time[c])
        self._log(c, "arrive", g, k)

    def _remove(self, c: int, g: int, event: str, terms: dict[str, np.ndarray], **extra) -> None:
        where = self.glass_where[c, g]
        chamber = hand = -1
        if 0 <= where < self.K:
            chamber = int(where)
            self.chamber_glass[c, where] = -1
            self.ready_since[c, where] = np.inf
            self.proc_start[c, where] = np.inf
            self.proc_end[c, where] = np.inf
            self.settling[c, where] = False
        elif where >= self.K:
            hand = int(where - self.K)
            self.hand_glass[c, hand] = -1
        self._log(c, event, g, chamber, hand, **extra)
        if event == "delivered":
            self.counters.delivered[c] += 1
            terms["delivered"][c] += self.rw.delivered
        elif event == "unprocessed":
            self.counters.unprocessed[c] += 1
            terms["unprocessed"][c] += self.rw.unprocessed
        elif event == "broken":
            self.counters.broken[c] += 1
            terms["broken"][c] += self.rw.broken
        elif event == "dropped":
            self.counters.dropped[c] += 1
            terms["dropped"][c] += self.rw.dropped
        self._park(c, g)

    def _arrivals(self, ids: np.ndarray) -> None:
        spawned = []
        for c in ids:
            c = int(c)
            if self.fault[c] or self.chamber_glass[c, self.loader] >= 0:
                continue
            if self.time[c] + 1e-9 >= self.next_arrival[c]:
                self._spawn(c, self.loader)
                self.next_arrival[c] = float(self.time[c]) + self._interval_s(c)
                spawned.append(c)
        if spawned:
            self.batch.forward(spawned)

    def _interval_s(self, c: int) -> float:
        line = self.recipe.line
        if line.input_jitter_s <= 0:
            return line.input_interval_s
        return line.input_interval_s + float(self.rngs[c].uniform(-line.input_jitter_s, line.input_jitter_s))

    def _process_clock(self, c: int) -> None:
        """Flip finished processing to processed, at the exact time it ended."""
        for k in np.flatnonzero(self.proc_end[c] <= self.time[c] + 1e-9):
            g = self.chamber_glass[c, k]
            if g >= 0 and self.glass_steps[c, g] < self.step_of[k]:
                self.glass_steps[c, g] = self.step_of[k]
                self.ready_since[c, k] = float(self.proc_end[c, k])
                if self.log_events:
                    self.events[c].append(
                        {
                            "t": float(self.proc_end[c, k]),
                            "event": "process_end",
                            "glass": int(self.glass_id[c, g]),
                            "chamber": self.recipe.chambers[k].name,
                            "hand": None,
                        }
                    )
            self.proc_end[c, k] = np.inf

    def _settle(self, c: int, terms: dict[str, np.ndarray]) -> None:
        """Start processing or count at the unloader once a glass rests on its stage."""
        for k in np.flatnonzero(self.settling[c]):
            g = self.chamber_glass[c, k]
            if g < 0:
                self.settling[c, k] = False
                continue
            v = self.qvel[c, self.glass_vadr[g] : self.glass_vadr[g] + 3]
            if float(np.linalg.norm(v)) > SETTLE_SPEED_M_S:
                continue
            self.settling[c, k] = False
            role = self.geo.stations[k].role
            if role is Role.unloader:
                done = self.glass_steps[c, g] >= self.n_steps
                self._remove(c, g, "delivered" if done else "unprocessed", terms)
            elif role is Role.process and self.glass_steps[c, g] == self.step_of[k] - 1:
                self.proc_start[c, k] = float(self.time[c])
                self.proc_end[c, k] = float(self.time[c]) + self.process_time[k]
                self._log(c, "process_start", g, k)

    # ------------------------------------------------------------------------------------------
    # State queries (masks and observations read these)
    # ------------------------------------------------------------------------------------------
    def chamber_state(self) -> np.ndarray:
        """(N, K) glass state per chamber: EMPTY, UNPROCESSED, PROCESSING or PROCESSED."""
        out = np.zeros((self.n, self.K), dtype=np.int64)
        for c in range(self.n):
            for k in range(self.K):
                g = self.chamber_glass[c, k]
                if g < 0:
                    continue
                if np.isfinite(self.proc_end[c, k]):
                    out[c, k] = PROCESSING
                elif self.step_of[k] > 0 and self.glass_steps[c, g] >= self.step_of[k]:
                    out[c, k] = PROCESSED
                else:
                    out[c, k] = UNPROCESSED
        return out

    def remaining_process_s(self) -> np.ndarray:
        rem = self.proc_end - self.time[:, None]
        return np.where(np.isfinite(rem), np.maximum(rem, 0.0), 0.0)

    def time_to_arrival_s(self) -> np.ndarray:
        occupied = self.chamber_glass[:, self.loader] >= 0
        return np.where(occupied, 0.0, np.maximum(self.next_arrival - self.time, 0.0))

    def destination_step(self, c: int, g: int) -> int:
        """The route step a glass goes to next (n + 1 means the unloader)."""
        return int(self.glass_steps[c, g]) + 1

    def valid_mask(self) -> np.ndarray:
        """(N, A) bool: actions that can be carried out now (the observation's action mask)."""
        A = self.actions
        mask = np.zeros((self.n, A.n), dtype=bool)
        for c in range(self.n):
            if self.fault[c]:
                mask[c, A.wait] = True
                continue
            k = int(self.station[c])
            for j in range(self.K):
                mask[c, A.rotate(j)] = j != k
            g_here = self.chamber_glass[c, k]
            role = self.geo.stations[k].role
            gettable = (
                g_here >= 0
                and not self.settling[c, k]
                and (
                    role is Role.loader
                    or (
                        role is Role.process
                        and not np.isfinite(self.proc_end[c, k])
                        and self.glass_steps[c, g_here] >= self.step_of[k]
                    )
                )
            )
            for h in range(self.H):
                g_hand = self.hand_glass[c, h]
                mask[c, A.get(h)] = gettable and g_hand < 0
                if g_hand >= 0:
                    dest = self.destination_step(c, g_hand)
                    free = g_here < 0 and not self.settling[c, k]
                    ok_stage = role is Role.unloader or (role is Role.process and self.step_of[k] == dest)
                    # A swap puts into the chamber the other hand is emptying: allowed once it is free.
                    mask[c, A.put(h)] = free and ok_stage
            mask[c, A.wait] = True
        return mask

    # ------------------------------------------------------------------------------------------
    # Macro actions -> motion
    # ------------------------------------------------------------------------------------------
    def _turn_segment(self, c: int, k: int, hand: int) -> Segment | None:
        st = self.geo.stations[k]
        cur = self.target[c, self.a_theta]
        goal = cur + shortest_angle(st.heading_rad - self.geo.hand_yaw_rad[hand] - cur)
        seg = Segment()
        if abs(goal - cur) > 1e-9:
            seg.move(self.a_theta, goal, self.rot_v, self.rot_a)
        if self.a_travel is not None and abs(self.target[c, self.a_travel] - st.track_m) > 1e-9:
            seg.move(self.a_travel, st.track_m, self.trv_v, self.trv_a)
        return seg if seg.moves else None

    def _lift_segment(self, hand: int, level: str, target: np.ndarray) -> Segment | None:
        """Move the lift(s) to ``level`` from ``target``, the plan's running target (updated in place)."""
        value = self._lift_value(hand, level)
        seg = Segment()
        lifts = range(self.H) if self.stacked else [hand]
        for h in lifts:
            if abs(target[self.a_lift[h]] - value) > 1e-9:
                seg.move(self.a_lift[h], value, self.lift_v, self.lift_a)
                target[self.a_lift[h]] = value
        return seg if seg.moves else None

    def _plan(self, c: int, kind: str, arg: int) -> list[Segment]:
        k = int(self.station[c])
        segs: list[Segment | None] = []
        if kind == "rotate":
            segs.append(self._turn_segment(c, arg, int(self.front[c])))
        elif kind in ("get", "put"):
            h = arg
            if self.geo.hand_layout is HandLayout.opposed and self.H == 2 and self.front[c] != h:
                segs.append(self._turn_segment(c, k, h))
            stroke = self.geo.stations[k].stroke_m
            first, second = ("low", "high") if kind == "get" else ("high", "low")
            # Plan each segment from where the previous one ends, not from where the hand is now:
            # a get that starts with the hand already high (its glass lost on the way) must still lift.
            running = self.target[c].copy()
            segs.append(self._lift_segment(h, first, running))
            segs.append(Segment().move(self.a_ext[h], stroke, self.ext_v, self.ext_a))
            segs.append(self._lift_segment(h, second, running))
            segs.append(Segment().move(self.a_ext[h], 0.0, self.ext_v, self.ext_a))
        return [s for s in segs if s is not None]

    def _finish(self, c: int, kind: str, arg: int) -> None:
        """Bookkeeping when a cell's action has run: who holds which glass now."""
        k = int(self.station[c])
        if kind == "rotate":
            self.station[c] = arg
            self._log(c, "rotate_end", chamber=arg, hand=int(self.front[c]))
            return
        h = arg
        self.front[c] = h if self.geo.hand_layout is HandLayout.opposed else self.front[c]
        self.level_high[c] = (kind == "get") if not self.stacked else self.level_high[c]
        if kind == "get":
            g = self.chamber_glass[c, k]
            if g >= 0 and self.glass_where[c, g] == k and not self._lifted(c, g):
                # The hand came back without the glass: say so rather than book a transfer that did not happen.
                self._log(c, "get_missed", g, k, h)
                return
            if g >= 0 and self.glass_where[c, g] == k:
                self.chamber_glass[c, k] = -1
                self.ready_since[c, k] = np.inf
                self.proc_start[c, k] = np.inf
                self.hand_glass[c, h] = g
                self.glass_where[c, g] = self.K + h
                self._log(c, "get_end", g, k, h)
                if k == self.loader:
                    self.next_arrival[c] = max(self.next_arrival[c], float(self.time[c]))
        else:
            g = self.hand_glass[c, h]
            if g >= 0 and self.glass_where[c, g] == self.K + h:
                self.hand_glass[c, h] = -1
                self.chamber_glass[c, k] = g
                self.glass_where[c, g] = k
                self.settling[c, k] = True
                self._log(c, "put_end", g, k, h)

    def _lifted(self, c: int, g: int) -> bool:
        """Glass g is off its stage's pins (at least 10 mm above where it rests on them)."""
        z = float(self.qpos[c, self.glass_qadr[g] + 2])
        return z > self.geo.stage_z_m + self.geo.glass_t_m / 2 + 0.010

    # ------------------------------------------------------------------------------------------
    # One decision step
    # ------------------------------------------------------------------------------------------
    def _new_terms(self) -> dict[str, np.ndarray]:
        return {k: np.zeros(self.n) for k in ("delivered", "time", "dropped", "broken", "unprocessed", "invalid")}

    def step(self, actions: np.ndarray | list[int], ids: np.ndarray | None = None) -> StepResult:
        """Carry out one action per cell (``ids``: the cells that act; others stay frozen)."""
        ids = np.arange(self.n) if ids is None else np.asarray(ids, dtype=np.int64)
        actions = np.asarray(actions, dtype=np.int64).reshape(-1)
        if actions.shape[0] != len(ids):
            raise ValueError(f"expected {len(ids)} actions, got {actions.shape[0]}")
        terms = self._new_terms()
        start_time = self.time.copy()
        mask = self.valid_mask()
        invalid = np.zeros(self.n, dtype=bool)
        plans: dict[int, _Plan] = {}
        waits: dict[int, float] = {}
        for c, a in zip(ids, actions, strict=True):
            c, a = int(c), int(a)
            kind, arg = self.actions.decode(a)
            if self.fault[c]:
                continue
            if not mask[c, a]:
                invalid[c] = True
                terms["invalid"][c] += self.rw.invalid_action
                self._log(c, "invalid_action", action=self.actions.names([x.name for x in self.recipe.chambers])[a])
                waits[c] = self.dt  # a no-op: one substep passes, nothing moves
                continue
            if kind == "wait":
                waits[c] = self._wait_duration(c)
                self._log(c, "wait_start", duration_s=round(float(waits[c]), 6))
                continue
            self._log(
                c,
                f"{kind}_start",
                chamber=arg if kind == "rotate" else int(self.station[c]),
                hand=arg if kind != "rotate" else int(self.front[c]),
            )
            segs = self._plan(c, kind, arg)
            controls = plan_controls(self.target[c], segs, self.dt)
            if len(controls):
                self.target[c] = controls[-1]
            plans[c] = _Plan(controls, on_done=[(kind, arg)])
        if waits:
            self._run_waits(waits, terms)
        if plans:
            self._run_plans(plans, terms)
        for c in ids:
            self._process_clock(int(c))
        self._arrivals(ids)
        duration = self.time - start_time
        terms["time"][ids] += self.rw.time_penalty_per_s * duration[ids]
        reward = sum(terms.values())
        return StepResult(duration, reward, terms, invalid, self.fault.copy())

    def _wait_duration(self, c: int) -> float:
        """Until the next arrival or process end; one input interval if nothing is pending."""
        t = float(self.time[c])
        pending = [e for e in self.proc_end[c] if np.isfinite(e) and e > t + 1e-9]
        if self.chamber_glass[c, self.loader] < 0:
            pending.append(max(self.next_arrival[c], t))
        pending += [t + 0.1] * bool(self.settling[c].any())
        nxt = min(pending) if pending else t + self.recipe.line.input_interval_s
        return max(nxt - t, self.dt)

    def _at_rest(self, c: int) -> bool:
        if self.settling[c].any():
            return False
        v = self.qvel[c]
        if np.abs(v[self.robot_dofs]).max(initial=0.0) > REST_SPEED:
            return False
        active = np.flatnonzero(self.glass_where[c] >= 0)
        for g in active:
            if np.abs(v[self.glass_vadr[g] : self.glass_vadr[g] + 6]).max() > REST_SPEED:
                return False
        return True

    def _run_waits(self, waits: dict[int, float], terms: dict[str, np.ndarray]) -> None:
        """Hold position until the wait ends; once everything rests, advance the clocks without physics.

        A short stepped settle comes first (the servos and the glass come to rest after a move);
        skipping is only taken when every robot joint and glass is still, so the result is the one
        stepping through would give.
        """
        total = {c: max(1, int(math.ceil(dur / self.dt - 1e-9))) for c, dur in waits.items()}
        settle = max(1, int(WAIT_SETTLE_S / self.dt))
        first = {c: (n if not self.skip_idle else min(n, settle)) for c, n in total.items()}
        first = {c: n for c, n in first.items() if not (self.skip_idle and self._at_rest(c))} | {
            c: 0 for c in total if self.skip_idle and self._at_rest(c)
        }
        stepped = {c: n for c, n in first.items() if n > 0}
        if stepped:
            self._run_plans({c: _Plan(np.repeat(self.target[c][None, :], n, axis=0)) for c, n in stepped.items()}, terms)
        rest: dict[int, int] = {}
        for c, n in total.items():
            left = n - first[c]
            if left <= 0 or self.fault[c]:
                continue
            if self._at_rest(c):
                self.time[c] += left * self.dt  # nothing moves: advance the clocks, skip the physics
            else:
                rest[c] = left
        if rest:
            self._run_plans({c: _Plan(np.repeat(self.target[c][None, :], n, axis=0)) for c, n in rest.items()}, terms)

    def _run_plans(self, plans: dict[int, _Plan], terms: dict[str, np.ndarray]) -> None:
        """Step the planned cells together, each until its own plan ends, checking every substep."""
        max_chunk = max(1, int(MAX_CHUNK_S / self.dt))
        while plans:
            active = np.array(sorted(plans), dtype=np.int64)
            remaining = np.array([len(plans[c].controls) - plans[c].done_step for c in active])
            chunk = int(min(max_chunk, remaining.min()))
            # End chunks exactly at arrivals so that a glass appears at its scheduled time.
            to_arrival = [
                (self.next_arrival[c] - self.time[c]) / self.dt
                for c in active
                if self.chamber_glass[c, self.loader] < 0 and self.next_arrival[c] > self.time[c] + 1e-9
            ]
            if to_arrival:
                chunk = max(1, min(chunk, int(math.ceil(min(to_arrival) - 1e-9))))
            control = np.stack([plans[c].controls[plans[c].done_step : plans[c].done_step + chunk] for c in active])
            rec = self.batch.rollout(
                chunk,
                control=control,
                control_spec=int(mujoco.mjtState.mjSTATE_CTRL),
                record=("sensordata", "qpos", "qvel"),
                ids=active,
            )
            self._detect(active, rec, terms)
            if self.trace is not None:
                offsets = self.dt * np.arange(chunk - 1, -1, -1)
                for i, c in enumerate(active):
                    self.trace(int(c), float(self.time[c]) - offsets, rec["qpos"][i])
            for c in active:
                c = int(c)
                p = plans[c]
                p.done_step += chunk
                self._process_clock(c)
                self._settle(c, terms)
                if self.fault[c] or p.done_step >= len(p.controls):
                    for kind, arg in p.on_done:
                        if not self.fault[c]:
                            self._finish(c, kind, arg)
                    self._settle(c, terms)
                    del plans[c]
            self._arrivals(active)

    def _detect(self, active: np.ndarray, rec: dict[str, np.ndarray], terms: dict[str, np.ndarray]) -> None:
        """Breaks, drops, slips and divergence from the records of every substep of the chunk."""
        sens, qpos, qvel = rec["sensordata"], rec["qpos"], rec["qvel"]
        normal = np.abs(sens[:, :, self.contact_adr + 1])  # (n, steps, G) normal force of the strongest contact
        peak = normal.max(axis=1)
        warnings = self.batch.warning[active, :, 1]  # (n, mjNWARNING) counters since the last reset
        for i, c in enumerate(active):
            c = int(c)
            err = self.batch.error(c)
            raised = [WARNING_NAMES[j] for j in np.flatnonzero(warnings[i])]
            if err or raised or not np.isfinite(qpos[i, -1]).all():
                self.fault[c] = True
                self._log(c, "divergence", message=err or ", ".join(raised) or "non-finite state")
                continue
            for g in np.flatnonzero(self.glass_where[c] >= 0):
                if peak[i, g] > self.break_force:
                    self._remove(c, int(g), "broken", terms, force_n=round(float(peak[i, g]), 2))
                    continue
                a = self.glass_qadr[g]
                if qpos[i, -1, a + 2] < self.drop_z:
                    self._remove(c, int(g), "dropped", terms)
                    continue
                where = self.glass_where[c, g]
                if where >= self.K and not self.glass_slipped[c, g]:
                    h = int(where - self.K)
                    speed = self._relative_speed(qpos[i], qvel[i], int(g), h)
                    if speed > SLIP_SPEED_M_S:
                        self.glass_slipped[c, g] = True
                        self.counters.slipped[c] += 1
                        self._log(c, "slipped", int(g), hand=h, speed_m_s=round(speed, 4))

    def _relative_speed(self, qpos: np.ndarray, qvel: np.ndarray, g: int, h: int) -> float:
        """Peak speed of glass g relative to the fork of hand h over a chunk's substeps (rigid-body kinematics)."""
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
        pad_top = self.geo.hand_base_z_m[h] + qpos[:, self.q_lift[h]]
        on_hand = np.abs(p[:, 2] - self.geo.glass_t_m / 2 - pad_top) < 3e-3
        if not on_hand.any():
            return 0.0
        return float(np.linalg.norm(vg - hand_v, axis=1)[on_hand].max())

    # ------------------------------------------------------------------------------------------
    # Accounting
    # ------------------------------------------------------------------------------------------
    def inside_count(self) -> np.ndarray:
        """Glass physically tracked inside each cell (on stages and hands)."""
        return (self.glass_where >= 0).sum(axis=1)

    def check_conservation(self) -> None:
        """Every glass that entered is delivered, unprocessed-at-unloader, broken, dropped or inside."""
        diff = self.counters.inside() - self.inside_count()
        if np.any(diff != 0):
            raise AssertionError(f"glass unaccounted for in cells {np.flatnonzero(diff).tolist()}: {diff.tolist()}")
