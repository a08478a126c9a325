"""Cleaning: a chamber is cleaned for ``clean_time_s`` after every ``clean_every`` glasses.

The cleaning starts when the last of those glasses is taken out (or leaves the chamber otherwise) and
the chamber takes no glass until it ends; the robot cannot start a cleaning early.
"""

from __future__ import annotations

import numpy as np

from glasstwin.twin.chambers.base import ChamberBehaviour
from glasstwin.twin.events import EventKind
from glasstwin.twin.state import READ, StateArray

EPS_S = 1e-6


class Cleaning(ChamberBehaviour):
    name = "cleaning"
    recipe_fields = ("clean_every", "clean_time_s")
    state = (
        StateArray("clean_count", ("K",), np.int64, 0, READ),  # glasses processed since the last cleaning
        StateArray("clean_end", ("K",), np.float64, np.inf, READ),  # a cleaning runs until then
    )
    events = (
        EventKind("clean_start", "{chamber} cleaning", ("duration_s",), opens="cleaning"),
        EventKind("clean_end", "{chamber} clean", closes=("cleaning",)),
    )
    timed_kpis = (("chamber_cleaning", "cleaning"),)
    counted_kpis = (("cleanings", "clean_start"),)
    timer_order = 30.0
    has_timers = True
    always_observed = True
    observed = (("chamber_until_cleaning", "glasses left until its next cleaning / clean_every (0: never cleaned)"),)
    shown = {"cleaning": ("cleaning", "#8e6fc1")}
    display = "cleaning"

    @classmethod
    def used_by(cls, recipe) -> bool:
        return any(c.clean_every is not None for c in recipe.chambers)

    def next_timer_s(self, ids: np.ndarray) -> np.ndarray:
        return self.cell.clean_end[ids]

    def on_timer(self, ids: np.ndarray, t: np.ndarray) -> None:
        m = self.cell
        i, k = np.nonzero(m.clean_end[ids] <= t[:, None] + EPS_S)
        for ci, ki in zip(ids[i], k, strict=True):
            m._log(int(ci), "clean_end", chamber=int(ki), t=float(m.clean_end[ci, ki]))
            m.clean_end[ci, ki] = np.inf

    def on_process_start(self, cells: np.ndarray, ks: np.ndarray, t: np.ndarray) -> None:
        self.cell.clean_count[cells, ks] += 1

    def on_emptied(self, c: int, k: int, t: float) -> None:
        m = self.cell
        every = m.var.clean_every[k]
        if every > 0 and m.clean_count[c, k] >= every:
            m.clean_count[c, k] = 0
            m.clean_end[c, k] = t + m.var.clean_time_s[k]
            m._log(c, "clean_start", chamber=k, t=t, duration_s=float(m.var.clean_time_s[k]))

    def blocked(self) -> np.ndarray:
        return np.isfinite(self.cell.clean_end)

    def until_up_s(self) -> np.ndarray:
        return self.cell.clean_end

    def wake_s(self, ids: np.ndarray) -> np.ndarray:
        return self.cell.clean_end[ids]

    def observation(self) -> list[np.ndarray]:
        m = self.cell
        every = np.maximum(m.var.clean_every, 1)
        return [np.where(m.var.clean_every > 0, (m.var.clean_every - m.clean_count) / every, 0.0)]

    def search_keys(self, ids: np.ndarray) -> list[np.ndarray]:
        # Whether each chamber is cleaning: a wait that ends a cleaning must change the configuration, or
        # the state before the wait would dominate the state after it and the search would stop there.
        m = self.cell
        return [m.clean_count[ids], np.isfinite(m.clean_end[ids]).astype(np.int64)]

    def search_clocks(self, ids: np.ndarray) -> list[np.ndarray]:
        # A chamber not cleaning (its clean_end is inf) is as free as one whose cleaning ends now.
        m = self.cell
        t = m.time[ids][:, None]
        return [np.where(np.isfinite(m.clean_end[ids]), np.maximum(m.clean_end[ids], t), t)]
