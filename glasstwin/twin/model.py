"""The cell model: state, glass flow, rewards and the event log of N cells, over an engine.

:class:`CellModel` holds every rule of the cell that does not depend on how motion is simulated:

* arrivals at the loader (every ``input_interval_s`` while it is empty, held while occupied; or a
  fixed ``arrivals_per_h`` schedule that queues upstream),
* processing (starts when a glass rests on a process stage, ends after its drawn process time),
* the chamber timers (:meth:`CellModel._clock`): process ends, residency limits (``overdue`` scrap),
  cleanings, faults and repairs, handled in time order at the exact instant each falls due,
* the unloader (a resting glass is counted, processed or not, and leaves the cell),
* what each finished action does to the glass (who holds which glass now),
* the waits (until the next arrival, process end or settling), the reward terms, the event log,
* the queries that masks, observations and scripted policies read (:mod:`glasstwin.twin.rules`).

An engine subclass carries out the motion of a decision's macro action and reports what the
physics did: :class:`~glasstwin.twin.engines.physics.PhysicsCell` runs contact physics on
``mujoco.batch`` (the truth), :class:`~glasstwin.twin.engines.timed.TimedCell` takes each action's
duration from a calibration measured on the physics engine. Both call the same transitions here,
so the masks, rewards and event logs of the two engines are made by one piece of code.

The event log (``events[cell]``) is the single record that KPIs, timetables and reviews read.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from glasstwin.recipe import HandLayout, Role
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin import rules, state
from glasstwin.twin.actions import GET, KIND_NAMES, PUT, ROTATE, WAIT, ActionSpace
from glasstwin.twin.chambers import BEHAVIOURS, EVENT_KINDS, ChamberBehaviour
from glasstwin.twin.chambers.base import ChamberBehaviour as _Base
from glasstwin.twin.chambers.processing import Processing
from glasstwin.twin.events import EXITS, REWARD_TERMS, Counters
from glasstwin.twin.variability import (
    FAULT_STREAM,
    PROCESS_STREAM,
    chamber_randomness,
    drawable,
    saved,
    stream,
    without_variation,
)

EPS_S = 1e-6  # time tolerance: far below a substep, above the float drift of an hour of substeps
SETTLING_RECHECK_S = 0.1  # a wait while a glass is settling lasts this long, then the cell looks again
LIFT_LEVELS = ("low", "high")


@dataclass
class StepResult:
    """What one decision step gave each cell."""

    duration_s: np.ndarray
    reward: np.ndarray
    terms: dict[str, np.ndarray]
    invalid: np.ndarray
    fault: np.ndarray


class CellModel:
    """N cells of one recipe: the rules and the log; an engine subclass supplies the motion."""

    engine = "model"

    def __init__(self, scene: CompiledScene, n_cells: int = 1, log_events: bool = True) -> None:
        self.scene = scene
        self.recipe = recipe = scene.recipe
        self.geo = geo = scene.geometry
        self.n = n_cells
        self.log_events = log_events
        self.dt = float(scene.model.opt.timestep)
        self.K = len(recipe.chambers)
        self.H = recipe.robot.arms
        self.G = len(scene.names.glass_bodies)
        self.actions = ActionSpace(self.K, self.H)
        self.chamber_names = [c.name for c in recipe.chambers]
        self.action_names = self.actions.names(self.chamber_names)
        self.n_steps = recipe.n_steps
        self.loader = recipe.loader_index
        self.unloader = recipe.unloader_index
        self.step_of = np.array([st.step for st in geo.stations], dtype=np.int64)
        self.process_time = np.array([st.process_time_s for st in geo.stations])
        self.track_m = np.array([st.track_m for st in geo.stations])  # each station's place on the track
        roles = [st.role for st in geo.stations]
        self.is_loader = np.array([r is Role.loader for r in roles])
        self.is_process = np.array([r is Role.process for r in roles])
        self.is_unloader = np.array([r is Role.unloader for r in roles])
        self.stacked = self.H == 2 and recipe.robot.hands is HandLayout.stacked
        self.opposed = self.H == 2 and geo.hand_layout is HandLayout.opposed
        self.rw = recipe.rewards
        # Lift positions as codes into one sorted list of the values the lifts are ever commanded to.
        values = sorted({round(geo.lift_target_m(h, lv), 9) for h in range(self.H) for lv in LIFT_LEVELS})
        self.lift_values_m = np.array(values)
        self.lift_level_code = np.array(
            [[values.index(round(geo.lift_target_m(h, lv), 9)) for lv in LIFT_LEVELS] for h in range(self.H)]
        )  # (H, 2): code of hand h's low / high level
        # Variation, cleaning, residency and faults (glasstwin.twin.variability): their parameters.
        self.var = chamber_randomness(recipe)
        # Every declared per-cell array (glasstwin.twin.state), the unused behaviours' too: a reader may ask.
        self.state_arrays = self._declared_state()
        state.allocate(self, self.state_arrays, n_cells, {"K": self.K, "H": self.H, "G": self.G})
        self._use_behaviours([B(self) for B in BEHAVIOURS if B.used_by(recipe)])
        # Every process time of a cell is multiplied by its scale: 1 unless training randomises the recipe
        # (BatchedCells' process_time_scale), so a brain learns a range of process times, not one.
        self.process_scale = np.ones(n_cells)
        self.seed = 0
        self.counters = Counters(n_cells)
        self.events: list[list[dict]] = [[] for _ in range(n_cells)]
        self._seed_streams(0)
        self._terms = self._new_terms()  # where the clock's exits book their rewards (each step sets its own)

    ENGINE_STATE: tuple[state.StateArray, ...] = ()  # the per-cell arrays an engine adds

    @classmethod
    def _declared_state(cls) -> tuple[state.StateArray, ...]:
        arrays = (*state.CORE, *(a for B in BEHAVIOURS for a in B.state), *cls.ENGINE_STATE)
        state.check_unique(arrays)
        return arrays

    @property
    def CELL_STATE(self) -> tuple[str, ...]:  # noqa: N802 (the names of state_arrays, as the search reads them)
        return tuple(a.name for a in self.state_arrays)

    def _use_behaviours(self, behaviours: list[ChamberBehaviour]) -> None:
        """Hold these behaviours and the hooks each overrides (a hook no behaviour overrides costs nothing)."""
        self.behaviours = behaviours
        self._processing = next(b for b in behaviours if isinstance(b, Processing))

        def overriding(name: str) -> list[ChamberBehaviour]:
            return [b for b in behaviours if getattr(type(b), name) is not getattr(_Base, name)]

        self._hooks = {name: overriding(name) for name in (
            "defer_start", "on_process_start", "on_emptied", "processing", "blocked", "blocks_gets", "until_up_s",
            "pending_s", "wake_s", "on_reset",
        )}  # fmt: skip
        self._timer_behaviours = [b for b in behaviours if b.has_timers or b is self._processing]
        self._timers = sorted((phase for b in behaviours for phase in b.timers()), key=lambda p: p[0])
        self.timers_on = any(b.has_timers for b in behaviours)

    def behaviour(self, name: str) -> ChamberBehaviour | None:
        """The behaviour of that name if the recipe uses it."""
        return next((b for b in self.behaviours if b.name == name), None)

    def _seed_streams(self, seed: int) -> None:
        """Arrival jitter keeps its (seed, cell) stream; process times and faults get one stream per chamber."""
        self.seed = seed
        # Each entry a Generator or, after copy_cells, a SavedStream: draw through variability.drawable.
        self.rngs: list = [np.random.default_rng((seed, c)) for c in range(self.n)]

        def streams(purpose: int) -> list[list]:
            return [[stream(seed, c, purpose, k) for k in range(self.K)] for c in range(self.n)]

        self.process_rngs = streams(PROCESS_STREAM) if self.var.varies else None
        self.fault_rngs = streams(FAULT_STREAM) if self.var.fails else None

    # ------------------------------------------------------------------------------------------
    # What an engine provides
    # ------------------------------------------------------------------------------------------
    time: np.ndarray  # (N,) simulated seconds

    def heading_rad(self) -> np.ndarray:
        """(N,) turret angle."""
        raise NotImplementedError

    def _reset_engine(self, ids: np.ndarray) -> None:
        raise NotImplementedError

    def _execute(self, ids: np.ndarray, kind: np.ndarray, arg: np.ndarray, wait_s: np.ndarray, terms: dict) -> None:
        """Carry out each cell's macro action (waits last ``wait_s``), calling the transitions below."""
        raise NotImplementedError

    def _place_glass(self, ids: np.ndarray, slots: np.ndarray, k: int) -> None:
        """A new glass appears on station k (the physics engine places its body)."""

    def _park_glass(self, ids: np.ndarray, slots: np.ndarray) -> None:
        """A glass left the cell (the physics engine parks its body)."""

    def _carry_offset_mm(self, c: int, g: int) -> float | None:
        """How far glass g moved on its hand between its get and its put (None: the engine has no bodies)."""
        return None

    # ------------------------------------------------------------------------------------------
    # Episode start
    # ------------------------------------------------------------------------------------------
    def reset(self, ids: np.ndarray | list[int] | None = None, seed: int | None = None) -> None:
        """Empty cells, robot at the loader with hand 0 in front, first glass arriving at t = 0.

        ``seed`` re-seeds every cell's arrival stream (one stream per cell, so a cell's arrivals do
        not depend on how many cells run beside it).
        """
        ids = np.arange(self.n) if ids is None else np.asarray(ids, dtype=np.int64)
        if seed is not None:
            self._seed_streams(seed)
        if len(ids) == 0:
            return
        state.reset(self, self.state_arrays, ids)
        self.station[ids] = self.loader
        low = self.lift_level_code[:, 0]
        self.lift_code[ids] = low[0] if self.stacked else low
        self.counters.clear(ids)
        for c in ids:
            self.events[c] = []
        self._reset_engine(ids)
        for b in self._hooks["on_reset"]:
            b.on_reset(ids)
        self._arrivals(ids)

    def freeze_variation(self) -> None:
        """Run these cells at the mean process times with no cleaning, residency limit or fault.

        For timing motion (the bound's measurements), where a scrapped or held glass would only get
        in the way; call it before the first reset.
        """
        self.var = without_variation(self.var)
        self._use_behaviours([self._processing])
        self._seed_streams(self.seed)
        self.reset()

    # ------------------------------------------------------------------------------------------
    # The event log
    # ------------------------------------------------------------------------------------------
    def _log(
        self, c: int, event: str, slot: int = -1, chamber: int = -1, hand: int = -1, t: float | None = None, **extra
    ) -> None:
        if not self.log_events:
            return
        if event not in EVENT_KINDS:
            raise ValueError(f"event {event!r} is not declared (glasstwin.twin.events, or a chamber behaviour's events)")
        item = {
            "t": round(float(self.time[c] if t is None else t), 6),
            "event": event,
            "glass": int(self.glass_id[c, slot]) if slot >= 0 else -1,
            "chamber": self.chamber_names[chamber] if chamber >= 0 else None,
            "hand": hand if hand >= 0 else None,
        }
        item.update(extra)
        self.events[c].append(item)

    # ------------------------------------------------------------------------------------------
    # Glass flow transitions (vectorized over cells; both engines call them)
    # ------------------------------------------------------------------------------------------
    def _arrivals(self, ids: np.ndarray) -> None:
        """A new glass appears on an empty loader once its arrival time has come."""
        ids = np.asarray(ids, dtype=np.int64)
        empty = self.chamber_glass[ids, self.loader] < 0
        due = ids[~self.fault[ids] & empty & (self.time[ids] + EPS_S >= self.next_arrival[ids])]
        if len(due) == 0:
            return
        self.enter(due, self.loader)
        self.next_arrival[due] = self._next_arrival_s(due)

    def enter(self, ids: np.ndarray, k: int) -> np.ndarray:
        """A new glass enters cells ``ids`` on (empty) station k; returns the pool slots it took.

        Arrivals enter at the loader; tests and what-if starts may place glass on any stage.
        """
        ids = np.asarray(ids, dtype=np.int64)
        slots = np.argmax(self.glass_where[ids] < 0, axis=1)
        self.glass_where[ids, slots] = k
        self.glass_steps[ids, slots] = 0
        self.glass_slipped[ids, slots] = False
        self.glass_id[ids, slots] = self.counters.entered[ids]
        self.counters.entered[ids] += 1
        self.chamber_glass[ids, k] = slots
        self.ready_since[ids, k] = self.time[ids]
        if self.log_events:
            for c, g in zip(ids, slots, strict=True):
                self._log(int(c), "arrive", int(g), k)
        self._place_glass(ids, slots, k)
        return slots

    def _next_arrival_s(self, ids: np.ndarray) -> np.ndarray:
        """When the next glass is due at each cell's loader; with jitter, drawn from each cell's own stream.

        Interval mode: one input interval after this glass entered. Schedule mode (``arrivals_per_h``):
        the next slot of the fixed schedule, whether or not the cell kept up with it.
        """
        line = self.recipe.line
        j = line.input_jitter_s
        jitter = np.array([drawable(self.rngs, c).uniform(-j, j) for c in ids]) if j > 0 else np.zeros(len(ids))
        if line.scheduled:
            self.arrival_index[ids] += 1
            return self.arrival_index[ids] * line.period_s + jitter
        return self.time[ids] + line.input_interval_s + jitter

    def _process_clock(self, ids: np.ndarray) -> None:
        """Every chamber timer due by now, in time order, each stamped at the instant it fell due."""
        ids = np.asarray(ids, dtype=np.int64)
        if not self.timers_on:
            self._processing.on_timer(ids, self.time[ids])
            return
        while len(ids):
            nxt = np.min(np.stack([b.next_timer_s(ids) for b in self._timer_behaviours]), axis=(0, 2))
            due = nxt <= self.time[ids] + EPS_S
            if not due.any():
                return
            ids, t = ids[due], nxt[due]
            for _, handle in self._timers:
                handle(ids, t)

    def processed(self) -> np.ndarray:
        return rules.processed(self)

    def start_processing(self, cs: np.ndarray, ks: np.ndarray, t: np.ndarray) -> None:
        """Glass in chambers ``ks`` of cells ``cs`` starts processing at ``t`` (a pre-heat ending, or at rest)."""
        self._processing.start(cs, ks, t)

    def on_process_start(self, cs: np.ndarray, ks: np.ndarray, t: np.ndarray) -> None:
        for b in self._hooks["on_process_start"]:
            b.on_process_start(cs, ks, t)

    def _emptied(self, c: int, k: int, t: float) -> None:
        """Station k of cell c was emptied at ``t``: every behaviour hears of it (a cleaning starts, say)."""
        for b in self._hooks["on_emptied"]:
            b.on_emptied(c, k, t)

    def _settled(self, cells: np.ndarray | int, ks: np.ndarray | int, terms: dict[str, np.ndarray]) -> None:
        """Glass put on stations ``ks`` of ``cells`` has come to rest: start processing, or count it at the unloader."""
        cells, ks = np.atleast_1d(cells).astype(np.int64), np.atleast_1d(ks).astype(np.int64)
        self.settling[cells, ks] = False
        g = self.chamber_glass[cells, ks]
        has = g >= 0
        unl = has & self.is_unloader[ks]
        if unl.any():
            cu, gu = cells[unl], g[unl]
            done = rules.route_done(self, cu, gu)
            self._exit(cu[done], gu[done], "delivered", terms)
            self._exit(cu[~done], gu[~done], "unprocessed", terms)
        start = has & self.is_process[ks] & (self.glass_steps[cells, np.maximum(g, 0)] == self.step_of[ks] - 1)
        cs, kst = cells[start], ks[start]
        for b in self._hooks["defer_start"]:
            wait = b.defer_start(cs, kst)
            cs, kst = cs[~wait], kst[~wait]
        if len(cs):
            self.start_processing(cs, kst, self.time[cs])

    def _exit(
        self,
        cells: np.ndarray | int,
        slots: np.ndarray | int,
        event: str,
        terms: dict[str, np.ndarray],
        t: float | None = None,
        **extra,
    ) -> None:
        """Glass ``slots`` leave ``cells`` by ``event`` (an entry of :data:`~glasstwin.twin.events.EXITS`)."""
        cells, slots = np.atleast_1d(cells).astype(np.int64), np.atleast_1d(slots).astype(np.int64)
        if len(cells) == 0:
            return
        where = self.glass_where[cells, slots]
        on_stage = (where >= 0) & (where < self.K)
        cs, ws = cells[on_stage], where[on_stage]
        self.chamber_glass[cs, ws] = -1
        self.ready_since[cs, ws] = np.inf
        self.proc_end[cs, ws] = np.inf
        self.settling[cs, ws] = False
        self.picking[cs, ws] = False
        on_hand = where >= self.K
        self.hand_glass[cells[on_hand], where[on_hand] - self.K] = -1
        if self.log_events:
            for c, g, w in zip(cells, slots, where, strict=True):
                chamber, hand = (int(w), -1) if 0 <= w < self.K else (-1, int(w - self.K) if w >= self.K else -1)
                self._log(int(c), event, int(g), chamber, hand, t=t, **extra)
        ex = EXITS[event]
        np.add.at(getattr(self.counters, ex.counter), cells, 1)
        np.add.at(terms[ex.reward], cells, getattr(self.rw, ex.reward))
        self.glass_where[cells, slots] = -1
        self._park_glass(cells, slots)
        if self._hooks["on_emptied"]:
            for c, w in zip(cs, ws, strict=True):
                self._emptied(int(c), int(w), float(self.time[c] if t is None else t))

    def _finish(self, ids: np.ndarray, kind: np.ndarray, arg: np.ndarray, lifted: np.ndarray | None = None) -> np.ndarray:
        """Bookkeeping when each cell's action has run: who holds which glass now, where the robot is.

        ``lifted`` (per cell) says whether a get's glass actually left its stage; a get that comes
        back empty is logged as ``get_missed`` rather than booked as a transfer. Returns the cells
        whose put has placed a glass (it settles next).
        """
        ids = np.asarray(ids, dtype=np.int64)
        rot = kind == ROTATE
        if rot.any():
            c, k = ids[rot], arg[rot]
            self.station[c] = k
            self.front[c] = self.turn_to_front[c]
            if self.log_events:
                for ci, ki in zip(c, k, strict=True):
                    self._log(int(ci), "rotate_end", chamber=int(ki), hand=int(self.front[ci]))
        hp = (kind == GET) | (kind == PUT)
        if not hp.any():
            return np.zeros(0, dtype=np.int64)
        c, h, is_get = ids[hp], arg[hp], kind[hp] == GET
        if self.opposed:
            self.front[c] = h
        level = self.lift_level_code[h, is_get.astype(np.int64)]
        if self.stacked:
            self.lift_code[c] = level[:, None]
        else:
            self.lift_code[c, h] = level
        k = self.station[c]
        self.picking[c[is_get], k[is_get]] = False
        took = np.ones(len(c), dtype=bool) if lifted is None else np.asarray(lifted)[hp]
        # Gets: the glass on the stage goes to the hand (unless the hand came back without it).
        cg, hg, kg, ok_g = c[is_get], h[is_get], k[is_get], took[is_get]
        g = self.chamber_glass[cg, kg]
        missed = (g >= 0) & ~ok_g
        got = (g >= 0) & ok_g
        cg, hg, kg, g = cg[got], hg[got], kg[got], g[got]
        self.chamber_glass[cg, kg] = -1
        self.ready_since[cg, kg] = np.inf
        self.hand_glass[cg, hg] = g
        if self._hooks["on_emptied"]:
            for ci, ki in zip(cg, kg, strict=True):
                self._emptied(int(ci), int(ki), float(self.time[ci]))
        self.glass_where[cg, g] = self.K + hg
        at_loader = cg[kg == self.loader]
        self.next_arrival[at_loader] = np.maximum(self.next_arrival[at_loader], self.time[at_loader])
        # Puts: the glass on the hand goes to the stage, where it settles.
        cp, hp_, kp = c[~is_get], h[~is_get], k[~is_get]
        gp = self.hand_glass[cp, hp_]
        placed = gp >= 0
        cp, hp_, kp, gp = cp[placed], hp_[placed], kp[placed], gp[placed]
        self.hand_glass[cp, hp_] = -1
        self.chamber_glass[cp, kp] = gp
        self.glass_where[cp, gp] = kp
        self.settling[cp, kp] = True
        if self.log_events:
            mc, mh, mk = c[is_get][missed], h[is_get][missed], k[is_get][missed]
            for ci, hi, ki in zip(mc, mh, mk, strict=True):
                self._log(int(ci), "get_missed", int(self.chamber_glass[ci, ki]), int(ki), int(hi))
            for ci, hi, ki, gi in zip(cg, hg, kg, g, strict=True):
                self._log(int(ci), "get_end", int(gi), int(ki), int(hi))
            for ci, hi, ki, gi in zip(cp, hp_, kp, gp, strict=True):
                self._log(int(ci), "carried", int(gi), hand=int(hi), max_offset_mm=self._carry_offset_mm(int(ci), int(gi)))
                self._log(int(ci), "put_end", int(gi), int(ki), int(hi))
        return cp

    def wait_s(self, ids: np.ndarray) -> np.ndarray:
        """How long a wait lasts: until the next arrival or process end, in whole substeps.

        While a glass is settling the cell looks again after ``SETTLING_RECHECK_S``; with nothing
        pending a wait lasts one input interval.
        """
        ids = np.asarray(ids, dtype=np.int64)
        t = self.time[ids]
        arrival = np.where(self.chamber_glass[ids, self.loader] < 0, np.maximum(self.next_arrival[ids], t), np.inf)
        settle = np.where(self.settling[ids].any(axis=1), t + SETTLING_RECHECK_S, np.inf)
        nxt = np.minimum(arrival, settle)
        for b in self._hooks["wake_s"]:  # a process end, the end of a cleaning or a repair: look again then
            wake = b.wake_s(ids)
            nxt = np.minimum(nxt, np.where(wake > t[:, None] + EPS_S, wake, np.inf).min(axis=1, initial=np.inf))
        nxt = np.where(np.isfinite(nxt), nxt, t + self.recipe.line.period_s)
        dur = np.maximum(nxt - t, self.dt)
        return np.maximum(1, np.ceil(dur / self.dt - EPS_S)) * self.dt

    # ------------------------------------------------------------------------------------------
    # One decision step
    # ------------------------------------------------------------------------------------------
    def _new_terms(self) -> dict[str, np.ndarray]:
        return {k: np.zeros(self.n) for k in REWARD_TERMS}

    def step(self, actions: np.ndarray | list[int], ids: np.ndarray | None = None) -> StepResult:
        """Carry out one action per cell (``ids``: the cells that act; the others stay frozen).

        An action the mask forbids is a no-op of one substep with the ``invalid_action`` reward.
        """
        ids = np.arange(self.n) if ids is None else np.asarray(ids, dtype=np.int64)
        actions = np.asarray(actions, dtype=np.int64).reshape(-1)
        if actions.shape[0] != len(ids):
            raise ValueError(f"expected {len(ids)} actions, got {actions.shape[0]}")
        bad = (actions < 0) | (actions >= self.actions.n)
        if bad.any():
            self.actions.decode(int(actions[bad][0]))  # raises the clear out-of-range error
        terms = self._new_terms()
        start = self.time.copy()
        mask = self.valid_mask()
        live = ~self.fault[ids]
        ids, actions = ids[live], actions[live]
        kind, arg = self.actions.decode_many(actions)
        valid = mask[ids, actions]
        self._terms = terms  # the clock's exits (overdue, fault scrap) add their rewards to this step
        gets = valid & (kind == GET)
        self.picking[ids[gets], self.station[ids[gets]]] = True
        wait_s = np.zeros(len(ids))
        waits = (kind == WAIT) & valid
        if waits.any():
            wait_s[waits] = self.wait_s(ids[waits])
        if not valid.all():
            terms["invalid"][ids[~valid]] += self.rw.invalid_action
            kind = np.where(valid, kind, WAIT)
            arg = np.where(valid, arg, -1)
            wait_s[~valid] = self.dt
        turns = kind == ROTATE
        if turns.any():
            self.turn_to_front[ids[turns]] = rules.approach_hand(self, ids[turns], arg[turns])
        if self.log_events:
            for i, c in enumerate(ids):
                c, kd = int(c), int(kind[i])
                if not valid[i]:
                    self._log(c, "invalid_action", action=self.action_names[int(actions[i])])
                elif kd == WAIT:
                    self._log(c, "wait_start", duration_s=round(float(wait_s[i]), 6))
                elif kd == ROTATE:
                    self._log(c, "rotate_start", chamber=int(arg[i]), hand=int(self.turn_to_front[c]))
                else:
                    self._log(c, f"{KIND_NAMES[kd]}_start", chamber=int(self.station[c]), hand=int(arg[i]))
        if len(ids):
            self._execute(ids, kind, arg, wait_s, terms)
            self._process_clock(ids)
            self._arrivals(ids)
        duration = self.time - start
        terms["time"] += self.rw.time_penalty_per_s * duration
        reward = sum(terms.values())
        invalid = np.zeros(self.n, dtype=bool)
        invalid[ids[~valid]] = True
        return StepResult(duration, reward, terms, invalid, self.fault.copy())

    # ------------------------------------------------------------------------------------------
    # Queries (masks, observations and scripted policies read these)
    # ------------------------------------------------------------------------------------------
    def valid_mask(self) -> np.ndarray:
        return rules.valid_mask(self)

    def chamber_state(self) -> np.ndarray:
        return rules.chamber_state(self)

    def remaining_process_s(self) -> np.ndarray:
        """(N, K) processing time left; a glass a fault holds counts the repair time too, a pre-heat its heating."""
        rem = self.proc_end - self.time[:, None]
        for b in self._hooks["pending_s"]:
            rem = np.where(np.isfinite(rem), rem, b.pending_s())
        return np.where(np.isfinite(rem), np.maximum(rem, 0.0), 0.0)

    def unavailable_s(self) -> np.ndarray:
        """(N, K) time until each station is up again (the latest end of its blocks: cleaning, repair; 0 if up)."""
        until = np.zeros((self.n, self.K))
        for b in self._hooks["until_up_s"]:
            u = b.until_up_s()
            until = np.maximum(until, np.where(np.isfinite(u), u, 0.0))
        return np.maximum(until - self.time[:, None], 0.0)

    def slack_s(self) -> np.ndarray:
        """(N, K) time a processed glass may still wait in its chamber before it is overdue (inf: no limit)."""
        residency = self.behaviour("residency")
        return residency.slack_s() if residency is not None else np.full((self.n, self.K), np.inf)

    def busy(self) -> np.ndarray:
        """(N, K) a behaviour keeps the chamber busy with its glass though no process timer runs (held, pre-heat)."""
        out = np.zeros((self.n, self.K), dtype=bool)
        for b in self._hooks["processing"]:
            out |= b.processing()
        return out

    def blocked(self) -> np.ndarray:
        """(N, K) the chamber takes no glass now (failed, cleaning)."""
        out = np.zeros((self.n, self.K), dtype=bool)
        for b in self._hooks["blocked"]:
            out |= b.blocked()
        return out

    def gets_blocked(self) -> np.ndarray:
        """(N, K) the chamber's glass cannot be taken out now (failed)."""
        out = np.zeros((self.n, self.K), dtype=bool)
        for b in self._hooks["blocks_gets"]:
            out |= b.blocks_gets()
        return out

    def display_state(self) -> list[list[str]]:
        """Per cell and chamber, the display state of the first behaviour that blocks or holds it ("" if none)."""
        out = [[""] * self.K for _ in range(self.n)]
        for b in reversed(self.behaviours):
            if not b.display:
                continue
            on = np.zeros((self.n, self.K), dtype=bool)
            for part in (b.blocked(), b.processing()):
                if part is not None:
                    on |= part
            for c, k in zip(*np.nonzero(on), strict=True):
                out[c][k] = b.display
        return out

    def time_to_arrival_s(self) -> np.ndarray:
        occupied = self.chamber_glass[:, self.loader] >= 0
        return np.where(occupied, 0.0, np.maximum(self.next_arrival - self.time, 0.0))

    def destination_step(self, c: int, g: int) -> int:
        """The route step a glass goes to next (n + 1 means the unloader)."""
        return int(self.glass_steps[c, g]) + 1

    def place_robot(self, c: int, station: int) -> None:
        """Put cell c's robot before ``station`` as if it had just turned there (to time moves from it)."""
        self.station[c] = station

    def station_heading_rad(self, station: np.ndarray, front: np.ndarray) -> np.ndarray:
        """Turret angle that puts hand ``front`` in front of ``station`` (mod 2 pi)."""
        headings = np.array([st.heading_rad for st in self.geo.stations])
        return headings[station] - np.asarray(self.geo.hand_yaw_rad)[front]

    def copy_cells(self, src: np.ndarray, dst: np.ndarray) -> None:
        """Make cells ``dst`` exact copies of cells ``src`` (state, counters, log, random streams).

        For searches over schedules. Every declared state array is copied (:mod:`glasstwin.twin.state`);
        an engine whose cells hold more than that (the physics engine's bodies) refuses.
        """
        src, dst = np.asarray(src, dtype=np.int64), np.asarray(dst, dtype=np.int64)
        state.copy(self, self.state_arrays, src, dst)
        for name in vars(self.counters):
            getattr(self.counters, name)[dst] = getattr(self.counters, name)[src]
        for s, d in zip(src, dst, strict=True):
            self.events[d] = list(self.events[s])
            # Both rows share one snapshot of each stream; each makes its own generator when it draws.
            self.rngs[s] = self.rngs[d] = saved(self.rngs[s])
            for streams in (self.process_rngs, self.fault_rngs):
                if streams is not None:
                    streams[s] = [saved(r) for r in streams[s]]
                    streams[d] = list(streams[s])

    # ------------------------------------------------------------------------------------------
    # Accounting
    # ------------------------------------------------------------------------------------------
    def lost(self) -> np.ndarray:
        return self.counters.lost()

    def inside_count(self) -> np.ndarray:
        """Glass tracked inside each cell (on stages and hands)."""
        return (self.glass_where >= 0).sum(axis=1)

    def check_conservation(self) -> None:
        """Every glass that entered is delivered, unprocessed-at-unloader, broken, dropped or inside."""
        diff = self.counters.inside() - self.inside_count()
        if np.any(diff != 0):
            raise AssertionError(f"glass unaccounted for in cells {np.flatnonzero(diff).tolist()}: {diff.tolist()}")
