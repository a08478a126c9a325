"""Faults: a chamber fails at exponential times (mean ``mtbf_h``) and is down until its repair (mean ``mttr_min``).

The glass inside is held (its processing pauses with the time it had left and resumes at the repair)
or, with ``on_fault: scrap``, scrapped. A failed chamber takes no glass and gives none. The times come
from the chamber's own fault stream (:mod:`glasstwin.twin.variability`), so both engines draw the same.
"""

from __future__ import annotations

import numpy as np

from glasstwin.twin.chambers.base import NEVER_S, ChamberBehaviour
from glasstwin.twin.events import EventKind
from glasstwin.twin.state import IGNORED, READ, StateArray
from glasstwin.twin.variability import drawable

EPS_S = 1e-6


class Faults(ChamberBehaviour):
    name = "faults"
    recipe_fields = ("mtbf_h", "mttr_min", "on_fault")
    state = (
        StateArray("proc_left", ("K",), np.float64, np.inf, READ),  # processing left while a fault holds it
        StateArray("down_until", ("K",), np.float64, np.inf, READ),  # failed until then (repair)
        StateArray("next_fault", ("K",), np.float64, np.inf, READ),
        # The hindsight search's extra wait (glasstwin.runs.optimum): until the next fault, which it knows.
        StateArray("wake_at_fault", (), bool, False, IGNORED, "set by the hindsight search for one wait, then cleared"),
    )
    events = (
        EventKind("fault", "{chamber} FAILED", ("repair_s",), opens="failed"),
        EventKind("repair", "{chamber} repaired", closes=("failed",)),
        EventKind("process_hold", "{chamber} holds glass {glass} (fault)", opens="held", closes=("process",)),
        EventKind("process_resume", "{chamber} resumes glass {glass}", opens="process", closes=("held",)),
        EventKind("fault_scrapped", "glass {glass} SCRAPPED in {chamber}: chamber failed", closes=("process", "waiting")),
    )
    counted_kpis = (("faults", "fault"),)
    has_timers = True
    search_refuses = "chambers fail (mtbf_h)"
    shown = {"failed": ("failed", "#2b2b2b"), "held": ("held (fault)", "#f5c98a")}
    display = "failed"

    @classmethod
    def used_by(cls, recipe) -> bool:
        return any(c.mtbf_h is not None for c in recipe.chambers)

    def timers(self):
        return [(20.0, self.repairs), (40.0, self.failures)]

    def next_timer_s(self, ids: np.ndarray) -> np.ndarray:
        m = self.cell
        return np.minimum(m.down_until[ids], m.next_fault[ids])

    def on_reset(self, ids: np.ndarray) -> None:
        m = self.cell
        for c in ids:
            m.next_fault[c] = [self._draw_exp(int(c), k, m.var.mtbf_s[k]) for k in range(m.K)]

    def _draw_exp(self, c: int, k: int, mean_s: float) -> float:
        """An exponential draw from chamber k's fault stream (inf for a chamber that never fails)."""
        m = self.cell
        if not np.isfinite(m.var.mtbf_s[k]):
            return np.inf
        return float(drawable(m.fault_rngs[c], k).exponential(mean_s))

    def redraw_hidden(self, ids: np.ndarray) -> None:
        """When an up chamber fails next is hidden (no rule reads it): drawn again from now, which the exponential's
        lack of memory makes a draw of the same law. A repair's end is shown (``unavailable_s``), so it stays."""
        m = self.cell
        for c in ids:
            c = int(c)
            for k in range(m.K):
                if np.isfinite(m.next_fault[c, k]):
                    m.next_fault[c, k] = float(m.time[c]) + self._draw_exp(c, k, m.var.mtbf_s[k])

    def repairs(self, ids: np.ndarray, t: np.ndarray) -> None:
        m = self.cell
        i, k = np.nonzero(m.down_until[ids] <= t[:, None] + EPS_S)
        for ci, ki in zip(ids[i], k, strict=True):
            ci, ki = int(ci), int(ki)
            tr = float(m.down_until[ci, ki])
            m.down_until[ci, ki] = np.inf
            m._log(ci, "repair", chamber=ki, t=tr)
            if np.isfinite(m.proc_left[ci, ki]):
                m.proc_end[ci, ki] = tr + m.proc_left[ci, ki]
                m.proc_left[ci, ki] = np.inf
                m._log(ci, "process_resume", int(m.chamber_glass[ci, ki]), ki, t=tr)
            m.next_fault[ci, ki] = tr + self._draw_exp(ci, ki, m.var.mtbf_s[ki])

    def failures(self, ids: np.ndarray, t: np.ndarray) -> None:
        """A chamber fails: down until its repair; the glass inside is held (processing paused) or scrapped."""
        m = self.cell
        i, k = np.nonzero(m.next_fault[ids] <= t[:, None] + EPS_S)
        for ci, ki in zip(ids[i], k, strict=True):
            ci, ki = int(ci), int(ki)
            tf = float(m.next_fault[ci, ki])
            m.next_fault[ci, ki] = np.inf
            m.down_until[ci, ki] = tf + self._draw_exp(ci, ki, m.var.mttr_s[ki])
            m._log(ci, "fault", chamber=ki, t=tf, repair_s=round(float(m.down_until[ci, ki] - tf), 6))
            g = int(m.chamber_glass[ci, ki])
            if g < 0 or m.picking[ci, ki]:
                continue  # empty, or its glass is already on its way out
            if m.var.scrap_on_fault[ki]:
                m._exit(ci, g, "fault_scrapped", m._terms, t=tf)
            elif np.isfinite(m.proc_end[ci, ki]):
                self._hold(ci, ki, tf)

    def _hold(self, c: int, k: int, t: float) -> None:
        """Chamber k is down at ``t``: its glass's processing pauses with the time it had left."""
        m = self.cell
        m.proc_left[c, k] = m.proc_end[c, k] - t
        m.proc_end[c, k] = np.inf
        m._log(c, "process_hold", int(m.chamber_glass[c, k]), k, t=t)

    def on_process_start(self, cells: np.ndarray, ks: np.ndarray, t: np.ndarray) -> None:
        m = self.cell
        held = np.isfinite(m.down_until[cells, ks])  # put into a chamber that failed meanwhile: wait for the repair
        for ci, ki, ti in zip(cells[held], ks[held], t[held], strict=True):
            self._hold(int(ci), int(ki), float(ti))

    def on_emptied(self, c: int, k: int, t: float) -> None:
        self.cell.proc_left[c, k] = np.inf

    def processing(self) -> np.ndarray:
        return np.isfinite(self.cell.proc_left)

    def blocked(self) -> np.ndarray:
        return np.isfinite(self.cell.down_until)

    def blocks_gets(self) -> np.ndarray:
        return np.isfinite(self.cell.down_until)

    def until_up_s(self) -> np.ndarray:
        return self.cell.down_until

    def pending_s(self) -> np.ndarray:
        m = self.cell
        return np.where(np.isfinite(m.proc_left), m.proc_left + np.maximum(m.down_until - m.time[:, None], 0.0), np.inf)

    def wake_s(self, ids: np.ndarray) -> np.ndarray:
        """A repair; and, in the one wait the hindsight search marks, the next fault (no dispatcher knows it)."""
        m = self.cell
        return np.where(m.wake_at_fault[ids, None], np.minimum(m.down_until[ids], m.next_fault[ids]), m.down_until[ids])

    def search_keys(self, ids: np.ndarray) -> list[np.ndarray]:
        """Which chambers are down and which hold a glass's processing: the hindsight search's configuration (a
        random cell is searched only with its draws known, so the fault calendar is the same in states compared)."""
        m = self.cell
        return [np.isfinite(m.down_until[ids]).astype(np.int64), np.isfinite(m.proc_left[ids]).astype(np.int64)]

    def search_clocks(self, ids: np.ndarray) -> list[np.ndarray]:
        """The processing a fault holds (it resumes at the repair): smaller is better. The repair and the next fault
        need no clock: states compared are at the same place in the fault stream (their ``draw_positions``), so
        both fall at the same calendar time."""
        m = self.cell
        return [np.where(np.isfinite(m.proc_left[ids]), m.proc_left[ids], NEVER_S)]

    def search_clocks_from_now(self, ids: np.ndarray) -> list[np.ndarray]:
        """The processing a fault holds is a duration already, the same whenever it is read (-1 where none)."""
        m = self.cell
        return [np.where(np.isfinite(m.proc_left[ids]), m.proc_left[ids], -1.0)]
