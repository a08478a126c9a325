"""Residency limits: a processed glass left in its chamber more than ``max_wait_s`` is scrapped (``overdue``).

Display fabs limit the queue time of a coated sheet before its next step. The limit counts from the
end of processing; a get that has started takes the glass out in time.
"""

from __future__ import annotations

import numpy as np

from glasstwin.twin import rules
from glasstwin.twin.chambers.base import ChamberBehaviour
from glasstwin.twin.events import EventKind

NO_DEADLINE = -1e9  # a chamber with no residency deadline, seen from now (search_clocks_from_now)

EPS_S = 1e-6


class Residency(ChamberBehaviour):
    name = "residency"
    recipe_fields = ("max_wait_s",)
    events = (
        EventKind("overdue", "glass {glass} SCRAPPED in {chamber}: waited past its limit", ("waited_s",), closes=("waiting",)),
    )
    timer_order = 10.0
    has_timers = True
    always_observed = True
    observed = (("chamber_wait_left", "time its finished glass may still wait / max_wait_s (0: no limit or no glass)"),)

    @classmethod
    def used_by(cls, recipe) -> bool:
        return any(c.max_wait_s is not None for c in recipe.chambers)

    def deadline_s(self, ids: np.ndarray) -> np.ndarray:
        """(n, K) when each processed glass waiting in its chamber passes its limit (inf: never)."""
        m = self.cell
        waiting = rules.processed(m)[ids] & np.isfinite(m.ready_since[ids]) & ~m.picking[ids]
        return np.where(waiting, m.ready_since[ids] + m.var.max_wait_s[None, :], np.inf)

    def next_timer_s(self, ids: np.ndarray) -> np.ndarray:
        return self.deadline_s(ids)

    def on_timer(self, ids: np.ndarray, t: np.ndarray) -> None:
        m = self.cell
        at = self.deadline_s(ids)
        i, k = np.nonzero(at <= t[:, None] + EPS_S)
        for ci, ki, ti in zip(ids[i], k, at[i, k], strict=True):
            g = int(m.chamber_glass[ci, ki])
            m._exit(int(ci), g, "overdue", m._terms, t=float(ti), waited_s=round(float(ti - m.ready_since[ci, ki]), 6))

    def slack_s(self) -> np.ndarray:
        """(N, K) time a processed glass may still wait before it is overdue (inf: no limit)."""
        m = self.cell
        return self.deadline_s(np.arange(m.n)) - m.time[:, None]

    def observation(self) -> list[np.ndarray]:
        m = self.cell
        limit = np.where(np.isfinite(m.var.max_wait_s), m.var.max_wait_s, 1.0)
        slack = self.slack_s()
        return [np.where(np.isfinite(slack), np.clip(slack / limit, 0.0, 1.0), 0.0)]

    def search_clocks(self, ids: np.ndarray) -> list[np.ndarray]:
        """A residency deadline: the glass becomes ready (now or at its process end) and may wait max_wait_s;
        a later deadline is better, so its negative is the clock."""
        m = self.cell
        full = m.chamber_glass[ids] >= 0
        ends = m._processing.search_clocks(ids)[0]
        limit = m.var.max_wait_s
        ready = np.where(np.isfinite(m.ready_since[ids]), m.ready_since[ids], ends)
        return [np.where(full & np.isfinite(limit), -(ready + np.where(np.isfinite(limit), limit, 0.0)), 0.0)]

    def search_clocks_from_now(self, ids: np.ndarray) -> list[np.ndarray]:
        """The time past each deadline (negative while the glass may still wait; smaller is better, as for every
        clock), and :data:`NO_DEADLINE` where a chamber has none: the clock of :meth:`search_clocks` is a negated
        time, which grows, not shrinks, as the cell runs on."""
        m = self.cell
        (negated,) = self.search_clocks(ids)
        has = (m.chamber_glass[ids] >= 0) & np.isfinite(m.var.max_wait_s)
        return [np.where(has, negated + m.time[ids][:, None], NO_DEADLINE)]
