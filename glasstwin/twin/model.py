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
from glasstwin.twin import rules
from glasstwin.twin.actions import GET, KIND_NAMES, PUT, ROTATE, WAIT, ActionSpace
from glasstwin.twin.events import EXITS, REWARD_TERMS, Counters
from glasstwin.twin.variability import (
    FAULT_STREAM,
    PROCESS_STREAM,
    chamber_randomness,
    draw_process_time_s,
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
        n, K, H, G = n_cells, self.K, self.H, self.G
        self.station = np.zeros(n, dtype=np.int64)
        self.front = np.zeros(n, dtype=np.int64)
        # The front a rotate under way ends with (rules.approach_hand), set as it starts: the engines plan
        # and time the turn to it, and _finish makes it the front.
        self.turn_to_front = np.zeros(n, dtype=np.int64)
        self.lift_code = np.zeros((n, H), dtype=np.int64)
        self.hand_glass = -np.ones((n, H), dtype=np.int64)
        self.chamber_glass = -np.ones((n, K), dtype=np.int64)
        self.glass_steps = np.zeros((n, G), dtype=np.int64)
        self.glass_where = -np.ones((n, G), dtype=np.int64)  # -1 pool, k station, K+h hand
        self.glass_slipped = np.zeros((n, G), dtype=bool)
        self.glass_id = -np.ones((n, G), dtype=np.int64)  # serial number of the glass in the slot
        self.proc_end = np.full((n, K), np.inf)
        self.settling = np.zeros((n, K), dtype=bool)
        self.next_arrival = np.zeros(n)
        self.ready_since = np.full((n, K), np.inf)  # when each station's glass became ready to take
        # Variation, cleaning, residency and faults (glasstwin.twin.variability): parameters and timers.
        self.var = chamber_randomness(recipe)
        self.timers_on = self.var.any
        self.proc_left = np.full((n, K), np.inf)  # processing time left while a fault holds it
        self.clean_count = np.zeros((n, K), dtype=np.int64)  # glasses processed since the last cleaning
        self.clean_end = np.full((n, K), np.inf)  # a cleaning runs until then
        self.down_until = np.full((n, K), np.inf)  # failed until then (repair)
        self.next_fault = np.full((n, K), np.inf)
        self.picking = np.zeros((n, K), dtype=bool)  # a get of this station's glass has started
        # Every process time of a cell is multiplied by its scale: 1 unless training randomises the recipe
        # (BatchedCells' process_time_scale), so a brain learns a range of process times, not one.
        self.process_scale = np.ones(n)
        self.arrival_index = np.zeros(n, dtype=np.int64)  # scheduled arrivals so far (line.arrivals_per_h)
        self.seed = 0
        self.counters = Counters(n)
        self.fault = np.zeros(n, dtype=bool)
        self.events: list[list[dict]] = [[] for _ in range(n)]
        self._seed_streams(0)
        self._terms = self._new_terms()  # where the clock's exits book their rewards (each step sets its own)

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
        self.station[ids] = self.loader
        self.front[ids] = 0
        low = self.lift_level_code[:, 0]
        self.lift_code[ids] = low[0] if self.stacked else low
        self.hand_glass[ids] = -1
        self.chamber_glass[ids] = -1
        self.glass_steps[ids] = 0
        self.glass_where[ids] = -1
        self.glass_slipped[ids] = False
        self.glass_id[ids] = -1
        self.proc_end[ids] = np.inf
        self.settling[ids] = False
        self.next_arrival[ids] = 0.0
        self.ready_since[ids] = np.inf
        self.proc_left[ids] = np.inf
        self.clean_count[ids] = 0
        self.clean_end[ids] = np.inf
        self.down_until[ids] = np.inf
        self.next_fault[ids] = np.inf
        self.picking[ids] = False
        self.arrival_index[ids] = 0
        self.fault[ids] = False
        self.counters.clear(ids)
        for c in ids:
            self.events[c] = []
        self._reset_engine(ids)
        if self.var.fails:
            for c in ids:
                self.next_fault[c] = [self._draw_exp(int(c), k, self.var.mtbf_s[k]) for k in range(self.K)]
        self._arrivals(ids)

    def freeze_variation(self) -> None:
        """Run these cells at the mean process times with no cleaning, residency limit or fault.

        For timing motion (the bound's measurements), where a scrapped or held glass would only get
        in the way; call it before the first reset.
        """
        self.var = without_variation(self.var)
        self.timers_on = False
        self._seed_streams(self.seed)
        self.reset()

    def _draw_exp(self, c: int, k: int, mean_s: float) -> float:
        """An exponential draw from chamber k's fault stream (inf for a chamber that never fails)."""
        if not np.isfinite(self.var.mtbf_s[k]):
            return np.inf
        return float(drawable(self.fault_rngs[c], k).exponential(mean_s))

    # ------------------------------------------------------------------------------------------
    # The event log
    # ------------------------------------------------------------------------------------------
    def _log(
        self, c: int, event: str, slot: int = -1, chamber: int = -1, hand: int = -1, t: float | None = None, **extra
    ) -> None:
        if not self.log_events:
            return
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
            self._process_ends(ids, self.time[ids])
            return
        while len(ids):
            nxt = self._next_timer_s(ids)
            due = nxt <= self.time[ids] + EPS_S
            if not due.any():
                return
            ids, t = ids[due], nxt[due]
            self._process_ends(ids, t)
            self._overdue(ids, t)
            self._repairs(ids, t)
            self._clean_ends(ids, t)
            self._faults(ids, t)

    def _overdue_at(self, ids: np.ndarray) -> np.ndarray:
        """(n, K) when each processed glass waiting in its chamber passes the residency limit (inf: never)."""
        waiting = rules.processed(self)[ids] & np.isfinite(self.ready_since[ids]) & ~self.picking[ids]
        return np.where(waiting, self.ready_since[ids] + self.var.max_wait_s[None, :], np.inf)

    def _next_timer_s(self, ids: np.ndarray) -> np.ndarray:
        """(n,) the earliest pending chamber timer of each cell (inf: none)."""
        timers = [self.proc_end[ids], self.clean_end[ids], self.down_until[ids], self.next_fault[ids]]
        if self.var.limits_wait:
            timers.append(self._overdue_at(ids))
        return np.min(np.stack(timers), axis=(0, 2))

    def _process_ends(self, ids: np.ndarray, t: np.ndarray) -> None:
        """Flip processing that ended by ``t`` (per cell) to processed, stamped at the exact time it ended."""
        done = self.proc_end[ids] <= t[:, None] + EPS_S
        if not done.any():
            return
        i, k = np.nonzero(done)
        c = ids[i]
        g = self.chamber_glass[c, k]
        flip = (g >= 0) & (self.glass_steps[c, np.maximum(g, 0)] < self.step_of[k])
        cf, kf, gf = c[flip], k[flip], g[flip]
        self.glass_steps[cf, gf] = self.step_of[kf]
        self.ready_since[cf, kf] = self.proc_end[cf, kf]
        if self.log_events:
            for ci, ki, gi in zip(cf, kf, gf, strict=True):
                self._log(int(ci), "process_end", int(gi), int(ki), t=float(self.proc_end[ci, ki]))
        self.proc_end[c, k] = np.inf

    def _overdue(self, ids: np.ndarray, t: np.ndarray) -> None:
        """Scrap each processed glass that waited in its chamber past ``max_wait_s``."""
        if not self.var.limits_wait:
            return
        at = self._overdue_at(ids)
        i, k = np.nonzero(at <= t[:, None] + EPS_S)
        for ci, ki, ti in zip(ids[i], k, at[i, k], strict=True):
            g = int(self.chamber_glass[ci, ki])
            self._exit(int(ci), g, "overdue", self._terms, t=float(ti), waited_s=round(float(ti - self.ready_since[ci, ki]), 6))
            self._emptied(int(ci), int(ki), float(ti))

    def _repairs(self, ids: np.ndarray, t: np.ndarray) -> None:
        i, k = np.nonzero(self.down_until[ids] <= t[:, None] + EPS_S)
        for ci, ki in zip(ids[i], k, strict=True):
            ci, ki = int(ci), int(ki)
            tr = float(self.down_until[ci, ki])
            self.down_until[ci, ki] = np.inf
            self._log(ci, "repair", chamber=ki, t=tr)
            if np.isfinite(self.proc_left[ci, ki]):
                self.proc_end[ci, ki] = tr + self.proc_left[ci, ki]
                self.proc_left[ci, ki] = np.inf
                self._log(ci, "process_resume", int(self.chamber_glass[ci, ki]), ki, t=tr)
            self.next_fault[ci, ki] = tr + self._draw_exp(ci, ki, self.var.mtbf_s[ki])

    def _clean_ends(self, ids: np.ndarray, t: np.ndarray) -> None:
        i, k = np.nonzero(self.clean_end[ids] <= t[:, None] + EPS_S)
        for ci, ki in zip(ids[i], k, strict=True):
            self._log(int(ci), "clean_end", chamber=int(ki), t=float(self.clean_end[ci, ki]))
            self.clean_end[ci, ki] = np.inf

    def _faults(self, ids: np.ndarray, t: np.ndarray) -> None:
        """A chamber fails: down until its repair; the glass inside is held (processing paused) or scrapped."""
        i, k = np.nonzero(self.next_fault[ids] <= t[:, None] + EPS_S)
        for ci, ki in zip(ids[i], k, strict=True):
            ci, ki = int(ci), int(ki)
            tf = float(self.next_fault[ci, ki])
            self.next_fault[ci, ki] = np.inf
            self.down_until[ci, ki] = tf + self._draw_exp(ci, ki, self.var.mttr_s[ki])
            self._log(ci, "fault", chamber=ki, t=tf, repair_s=round(float(self.down_until[ci, ki] - tf), 6))
            g = int(self.chamber_glass[ci, ki])
            if g < 0 or self.picking[ci, ki]:
                continue  # empty, or its glass is already on its way out
            if self.var.scrap_on_fault[ki]:
                self._exit(ci, g, "fault_scrapped", self._terms, t=tf)
                self._emptied(ci, ki, tf)
            elif np.isfinite(self.proc_end[ci, ki]):
                self._hold_processing(ci, ki, tf)

    def _hold_processing(self, c: int, k: int, t: float) -> None:
        """Chamber k is down at ``t``: its glass's processing pauses with the time it had left."""
        self.proc_left[c, k] = self.proc_end[c, k] - t
        self.proc_end[c, k] = np.inf
        self._log(c, "process_hold", int(self.chamber_glass[c, k]), k, t=t)

    def _emptied(self, c: int, k: int, t: float) -> None:
        """Station k of cell c was emptied at ``t``: a chamber due for cleaning starts it now."""
        every = self.var.clean_every[k]
        if every > 0 and self.clean_count[c, k] >= every:
            self.clean_count[c, k] = 0
            self.clean_end[c, k] = t + self.var.clean_time_s[k]
            self._log(c, "clean_start", chamber=k, t=t, duration_s=float(self.var.clean_time_s[k]))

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
        p = self.process_time[kst]
        if self.var.varies:
            v = self.var
            p = np.array(
                [
                    draw_process_time_s(drawable(self.process_rngs[c], k), v.mean_s[k], v.cv[k], v.min_s[k], v.max_s[k])
                    for c, k in zip(cs, kst, strict=True)
                ]
            )
        p = p * self.process_scale[cs]
        self.proc_end[cs, kst] = self.time[cs] + p
        self.clean_count[cs, kst] += 1
        if self.log_events:
            for ci, ki, pi in zip(cs, kst, p, strict=True):
                self._log(int(ci), "process_start", int(self.chamber_glass[ci, ki]), int(ki), process_s=round(float(pi), 6))
        held = np.isfinite(self.down_until[cs, kst])  # put into a chamber that failed meanwhile: wait for the repair
        for ci, ki in zip(cs[held], kst[held], strict=True):
            self._hold_processing(int(ci), int(ki), float(self.time[ci]))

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
        self.proc_left[cs, ws] = np.inf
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
        if self.var.cleans:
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
        pe = self.proc_end[ids]
        pe = np.where(np.isfinite(pe) & (pe > t[:, None] + EPS_S), pe, np.inf).min(axis=1, initial=np.inf)
        arrival = np.where(self.chamber_glass[ids, self.loader] < 0, np.maximum(self.next_arrival[ids], t), np.inf)
        settle = np.where(self.settling[ids].any(axis=1), t + SETTLING_RECHECK_S, np.inf)
        nxt = np.minimum(np.minimum(pe, arrival), settle)
        if self.timers_on:  # the end of a cleaning or a repair opens a chamber: look again then
            up = np.minimum(self.clean_end[ids], self.down_until[ids]).min(axis=1, initial=np.inf)
            nxt = np.minimum(nxt, np.where(up > t + EPS_S, up, np.inf))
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
        """(N, K) processing time left; a glass a fault holds counts the repair time too."""
        rem = self.proc_end - self.time[:, None]
        held = self.proc_left + np.maximum(self.down_until - self.time[:, None], 0.0)
        rem = np.where(np.isfinite(rem), rem, np.where(np.isfinite(held), held, np.inf))
        return np.where(np.isfinite(rem), np.maximum(rem, 0.0), 0.0)

    def unavailable_s(self) -> np.ndarray:
        """(N, K) time until each station is up again (the later of its cleaning end and its repair; 0 if up)."""
        until = np.maximum(np.where(np.isfinite(self.clean_end), self.clean_end, 0.0), 0.0)
        until = np.maximum(until, np.where(np.isfinite(self.down_until), self.down_until, 0.0))
        return np.maximum(until - self.time[:, None], 0.0)

    def slack_s(self) -> np.ndarray:
        """(N, K) time a processed glass may still wait in its chamber before it is overdue (inf: no limit)."""
        return self._overdue_at(np.arange(self.n)) - self.time[:, None]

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
        """Make cells ``dst`` exact copies of cells ``src`` (state, counters, log, arrival streams).

        For searches over schedules; an engine with state of its own extends it.
        """
        src, dst = np.asarray(src, dtype=np.int64), np.asarray(dst, dtype=np.int64)
        for name in self.CELL_STATE:
            value = getattr(self, name)
            value[dst] = value[src]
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

    # The per-cell state arrays (first dimension: the cell), as copy_cells copies them.
    CELL_STATE: tuple[str, ...] = (
        "time", "station", "front", "lift_code", "hand_glass", "chamber_glass", "glass_steps", "glass_where",
        "glass_slipped", "glass_id", "proc_end", "settling", "next_arrival", "ready_since", "fault",
        "proc_left", "clean_count", "clean_end", "down_until", "next_fault", "picking", "arrival_index",
    )  # fmt: skip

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
