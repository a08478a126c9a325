"""Processing: a glass at rest in its next process chamber starts, and finishes after its process time.

The process time is the chamber's ``process_time_s``, or with ``process_time_cv`` a draw from the
chamber's own stream (:mod:`glasstwin.twin.variability`), times the cell's ``process_scale`` (training
randomises it). When the time has passed the glass has done its route step and waits to be taken.
"""

from __future__ import annotations

import numpy as np

from glasstwin.twin.chambers.base import NEVER_S, ChamberBehaviour
from glasstwin.twin.state import READ, StateArray
from glasstwin.twin.variability import draw_process_time_s, drawable

EPS_S = 1e-6


class Processing(ChamberBehaviour):
    name = "processing"
    recipe_fields = ("process_time_s", "process_time_cv", "process_time_min_s", "process_time_max_s")
    state = (StateArray("proc_end", ("K",), np.float64, np.inf, READ),)
    timer_order = 0.0
    has_timers = False  # its ends alone need no ordering: the cell flips them after each action

    @classmethod
    def used_by(cls, recipe) -> bool:
        return True

    def timers(self):
        return [(self.timer_order, self.on_timer)]

    def next_timer_s(self, ids: np.ndarray) -> np.ndarray:
        return self.cell.proc_end[ids]

    def on_timer(self, ids: np.ndarray, t: np.ndarray) -> None:
        """Flip processing that ended by ``t`` (per cell) to processed, stamped at the exact time it ended."""
        m = self.cell
        done = m.proc_end[ids] <= t[:, None] + EPS_S
        if not done.any():
            return
        i, k = np.nonzero(done)
        c = ids[i]
        g = m.chamber_glass[c, k]
        flip = (g >= 0) & (m.glass_steps[c, np.maximum(g, 0)] < m.step_of[k])
        cf, kf, gf = c[flip], k[flip], g[flip]
        m.glass_steps[cf, gf] = m.step_of[kf]
        m.ready_since[cf, kf] = m.proc_end[cf, kf]
        if m.log_events:
            for ci, ki, gi in zip(cf, kf, gf, strict=True):
                m._log(int(ci), "process_end", int(gi), int(ki), t=float(m.proc_end[ci, ki]))
        m.proc_end[c, k] = np.inf

    def start(self, cs: np.ndarray, ks: np.ndarray, t: np.ndarray) -> None:
        """Glass in chambers ``ks`` of cells ``cs`` starts processing at ``t`` (per cell)."""
        m = self.cell
        p = m.process_time[ks]
        if m.var.varies:
            v = m.var
            p = np.array(
                [
                    draw_process_time_s(drawable(m.process_rngs[c], k), v.mean_s[k], v.cv[k], v.min_s[k], v.max_s[k])
                    for c, k in zip(cs, ks, strict=True)
                ]
            )
        p = p * m.process_scale[cs]
        m.proc_end[cs, ks] = t + p
        if m.log_events:
            for ci, ki, pi, ti in zip(cs, ks, p, t, strict=True):
                g = int(m.chamber_glass[ci, ki])
                m._log(int(ci), "process_start", g, int(ki), t=float(ti), process_s=round(float(pi), 6))
        m.on_process_start(cs, ks, t)

    def wake_s(self, ids: np.ndarray) -> np.ndarray:
        return self.cell.proc_end[ids]

    def search_clocks(self, ids: np.ndarray) -> list[np.ndarray]:
        """Each chamber's process end, taken no earlier than now (a process that has ended is as good as one
        ending now); a chamber with no process running has one that never comes, equal in states of one
        configuration."""
        m = self.cell
        t = m.time[ids][:, None]
        running = (m.chamber_glass[ids] >= 0) & np.isfinite(m.proc_end[ids])
        return [np.where(running, np.maximum(m.proc_end[ids], t), NEVER_S)]
