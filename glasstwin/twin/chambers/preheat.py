"""Pre-heat: a chamber left empty for more than ``preheat_after_idle_s`` heats for ``preheat_s`` before its next glass.

The "first-glass effect" that display fabs schedule around: a deposition or bake chamber that has
stood empty cools, and the first sheet after the pause waits in the chamber while it heats back up.
A glass put into such a chamber rests there (it is not processed, and cannot be taken) until the
pre-heat ends; then its processing starts. Every chamber counts as empty from the start of the run.

Its term of the ceiling is zero: a dispatcher that keeps each chamber's empty spells under
``preheat_after_idle_s`` never pays a pre-heat, and one that lets a spell run longer has spent more
than the pre-heat waiting already (docs/bound.md, "Pre-heat").
"""

from __future__ import annotations

import numpy as np

from glasstwin.recipe import Role
from glasstwin.twin.chambers.base import ChamberBehaviour
from glasstwin.twin.events import EventKind
from glasstwin.twin.state import READ, StateArray

EPS_S = 1e-6


class Preheat(ChamberBehaviour):
    name = "preheat"
    recipe_fields = ("preheat_after_idle_s", "preheat_s")
    state = (
        StateArray("idle_since", ("K",), np.float64, 0.0, READ),  # the chamber has been empty since then
        StateArray("preheat_end", ("K",), np.float64, np.inf, READ),  # a pre-heat runs until then
    )
    events = (
        EventKind("preheat_start", "{chamber} pre-heats for glass {glass}", ("duration_s",), opens="preheat", closes=("settle",)),
        EventKind("preheat_end", "{chamber} pre-heated", closes=("preheat",)),
    )
    timed_kpis = (("chamber_preheat", "preheat"),)
    counted_kpis = (("preheats", "preheat_start"),)
    timer_order = 5.0
    has_timers = True
    observed = (
        ("chamber_idle", "time empty / preheat_after_idle_s, at most 1 (0: holds a glass, or never pre-heats)"),
        ("chamber_preheat_left", "pre-heat time left / preheat_s (0: not pre-heating)"),
    )
    shown = {"preheat": ("pre-heating", "#e0c341")}
    display = "pre-heating"

    @classmethod
    def used_by(cls, recipe) -> bool:
        return any(c.role is Role.process and c.preheat_s is not None for c in recipe.chambers)

    def __init__(self, cell) -> None:
        super().__init__(cell)
        chambers = cell.recipe.chambers
        uses = [c.role is Role.process and c.preheat_s is not None for c in chambers]
        self.after_s = np.array([c.preheat_after_idle_s if u else np.inf for c, u in zip(chambers, uses, strict=True)])
        self.preheat_s = np.array([c.preheat_s if u else 0.0 for c, u in zip(chambers, uses, strict=True)])

    def defer_start(self, cells: np.ndarray, ks: np.ndarray) -> np.ndarray:
        m = self.cell
        t = m.time[cells]
        need = t - m.idle_since[cells, ks] > self.after_s[ks] + EPS_S
        for ci, ki in zip(cells[need], ks[need], strict=True):
            ci, ki = int(ci), int(ki)
            m.preheat_end[ci, ki] = m.time[ci] + self.preheat_s[ki]
            m._log(ci, "preheat_start", int(m.chamber_glass[ci, ki]), ki, duration_s=float(self.preheat_s[ki]))
        return need

    def next_timer_s(self, ids: np.ndarray) -> np.ndarray:
        return self.cell.preheat_end[ids]

    def on_timer(self, ids: np.ndarray, t: np.ndarray) -> None:
        m = self.cell
        i, k = np.nonzero(m.preheat_end[ids] <= t[:, None] + EPS_S)
        if len(i) == 0:
            return
        c = ids[i]
        at = m.preheat_end[c, k].copy()
        for ci, ki, ti in zip(c, k, at, strict=True):
            m._log(int(ci), "preheat_end", int(m.chamber_glass[ci, ki]), int(ki), t=float(ti))
        m.preheat_end[c, k] = np.inf
        m.start_processing(c, k, at)

    def on_emptied(self, c: int, k: int, t: float) -> None:
        m = self.cell
        m.idle_since[c, k] = t
        m.preheat_end[c, k] = np.inf

    def processing(self) -> np.ndarray:
        return np.isfinite(self.cell.preheat_end)

    def pending_s(self) -> np.ndarray:
        m = self.cell
        left = m.preheat_end - m.time[:, None] + m.process_time[None, :] * m.process_scale[:, None]
        return np.where(np.isfinite(m.preheat_end), left, np.inf)

    def wake_s(self, ids: np.ndarray) -> np.ndarray:
        return self.cell.preheat_end[ids]

    def observation(self) -> list[np.ndarray]:
        m = self.cell
        empty = m.chamber_glass < 0
        finite = np.isfinite(self.after_s)
        idle = np.where(empty & finite, (m.time[:, None] - m.idle_since) / np.where(finite, self.after_s, 1.0), 0.0)
        left = np.where(np.isfinite(m.preheat_end), (m.preheat_end - m.time[:, None]) / np.maximum(self.preheat_s, 1e-9), 0.0)
        return [np.clip(idle, 0.0, 1.0), np.clip(left, 0.0, 1.0)]

    def search_keys(self, ids: np.ndarray) -> list[np.ndarray]:
        return [np.isfinite(self.cell.preheat_end[ids]).astype(np.int64)]

    def search_clocks(self, ids: np.ndarray) -> list[np.ndarray]:
        """A pre-heat that ends sooner is better; an empty chamber that emptied later is better (it has been
        idle no longer, so whatever glass it gets next pays no more pre-heat)."""
        m = self.cell
        t = m.time[ids][:, None]
        heating = np.where(np.isfinite(m.preheat_end[ids]), np.maximum(m.preheat_end[ids], t), t)
        empty = (m.chamber_glass[ids] < 0) & np.isfinite(self.after_s)[None, :]
        return [heating, np.where(empty, -m.idle_since[ids], 0.0)]

    def search_clocks_from_now(self, ids: np.ndarray) -> list[np.ndarray]:
        """The pre-heat left, and how long each empty chamber that cools has been idle (-1 where none): the
        second clock of :meth:`search_clocks` is a negated time, which grows as the cell runs on."""
        m = self.cell
        t = m.time[ids][:, None]
        heating = np.where(np.isfinite(m.preheat_end[ids]), np.maximum(m.preheat_end[ids] - t, 0.0), 0.0)
        empty = (m.chamber_glass[ids] < 0) & np.isfinite(self.after_s)[None, :]
        return [heating, np.where(empty, t - m.idle_since[ids], -1.0)]
