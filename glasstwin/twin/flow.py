"""The glass flow's transitions, vectorised over cells: what arrivals, gets, puts, settling and exits do.

A mixin of :class:`~glasstwin.twin.model.CellModel`: both engines call these as their actions run, so the
masks, rewards and event logs of the two are made by one piece of code. The chamber behaviours
(:mod:`glasstwin.twin.chambers`) hear of every process start and every emptied chamber through the hooks
here; the clock (:meth:`GlassFlow._process_clock`) runs their timers in order.
"""

from __future__ import annotations

import numpy as np

from glasstwin.twin import rules
from glasstwin.twin.actions import GET, PUT, ROTATE
from glasstwin.twin.events import EXITS
from glasstwin.twin.variability import drawable

EPS_S = 1e-6  # time tolerance: far below a substep, above the float drift of an hour of substeps
SETTLING_RECHECK_S = 0.1  # a wait while a glass is settling lasts this long, then the cell looks again


class GlassFlow:
    """The transitions of :class:`~glasstwin.twin.model.CellModel` (its state, declared in glasstwin.twin.state)."""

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
        self.front[c] = self.kin.front_after_use(h, self.front[c])
        level = self.lift_level_code[h, is_get.astype(np.int64)]
        self.lift_code[c] = np.where(self.kin.lift_moves[h], level[:, None], self.lift_code[c])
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
                self._log(int(ci), "carried", int(gi), hand=int(hi), **self._carry_figures(int(ci), int(gi)))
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
