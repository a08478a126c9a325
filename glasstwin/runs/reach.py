"""How many glasses any schedule can still deliver by a horizon from a state of a timed cell: an upper bound.

The best-schedule search (:mod:`glasstwin.runs.optimum`) drops a state whose bound is no more than the
deliveries a schedule already found makes by the horizon: nothing after it can do better, so the search
stays exact for the count while it expands far fewer states. The bound is the least of three counts. Each
holds for every schedule from the state, because every time in it is a floor of the cell's own action
durations (:func:`glasstwin.metrics.floors.motion_floor` on the timed cell's table, settling included) and the
process times are the recipe's (a deterministic cell: the bound is never used on one with random draws):

* **the glass**: each glass inside counts if its shortest way to the unloader ends by the horizon (each get,
  put and process left to it at its floor, no move counted), and each glass still to come if it arrives one
  input period after the one before at the earliest (on a fixed schedule, at its slot) and has that way too;
* **each route step**: the glasses past it, and what its chambers can still finish in time for the rest of
  the route: a chamber's next process starts no sooner than its current glass is out and the next is in (the
  ceiling's turn, :func:`glasstwin.metrics.floors.chamber_turn_s`), and each later one a process and a turn
  after the one before;
* **the robot**: every get and put a counted glass still needs, at the shortest get and put anywhere, and the
  visits to stations they need, fit between now and the horizon (the cheapest glasses first;
  :func:`glasstwin.metrics.floors.visit_cost_s`).

Behaviours that hold glass longer (cleaning, pre-heat, residency limits) are left out, which only loosens it.
It is the ceiling's terms (docs/bound.md) over a finite window from any state rather than per glass in
steady state.
"""

from __future__ import annotations

import numpy as np

from glasstwin.engines.timed import TimedCell
from glasstwin.metrics.floors import chamber_turn_s, motion_floor, stations_by_step, visit_cost_s
from glasstwin.scene.compiler import CompiledScene

SLACK_S = 1e-6  # durations are sums of floats: a glass exactly on the horizon still counts


class DeliveryBound:
    """``bound(cell, ids)``: for each state, the most glasses any schedule from it can have delivered by ``horizon_s``."""

    def __init__(self, scene: CompiledScene, cell: TimedCell, horizon_s: float):
        floor = motion_floor(scene, cell._duration_s, cell._settle_s)
        get_s, put_s = np.array(floor["get_s"]), np.array(floor["put_s"])
        r = scene.recipe
        by_step = stations_by_step(scene)
        n = r.n_steps
        self.horizon_s = horizon_s
        self.n_steps = n
        self.loader, self.unloader = cell.loader, cell.unloader
        self.period_s = r.line.period_s
        self.scheduled = r.line.scheduled
        self.process_s = cell.process_time.astype(float).copy()
        self.get_s, self.put_s = get_s, put_s
        self.step_of = cell.step_of.copy()
        # tail_s[i]: the least time from a glass on a hand, done with step i, to its delivery.
        tail = np.zeros(n + 1)
        tail[n] = put_s[by_step[n + 1]].min()
        for i in range(n - 1, -1, -1):
            nxt = by_step[i + 1]
            tail[i] = tail[i + 1] + min(put_s[k] + self.process_s[k] + get_s[k] for k in nxt)
        self.tail_s = tail
        self.new_glass_s = get_s[self.loader] + tail[0]  # from its arrival at the loader to its delivery
        self.steps = [np.array(by_step[i]) for i in range(1, n + 1)]
        self.turn_s = np.array([chamber_turn_s(scene, floor, k) if cell.is_process[k] else np.inf for k in range(cell.K)])
        self.op_s = (get_s.min(), put_s.min())
        self.visit_s = visit_cost_s(scene, floor, cell.process_time)

    def __call__(self, cell: TimedCell, ids: np.ndarray) -> np.ndarray:
        ids = np.asarray(ids, dtype=np.int64)
        n, H = self.n_steps, self.horizon_s
        t = cell.time[ids]
        left = H - t + SLACK_S
        where = cell.glass_where[ids]  # (N, G): station, K + hand, or -1
        steps = cell.glass_steps[ids]
        K = cell.K
        on_hand = where >= K
        at = np.where((where >= 0) & ~on_hand, where, 0)
        in_chamber = (where >= 0) & ~on_hand & (where != self.loader)
        done_here = in_chamber & (steps >= self.step_of[at])
        proc_end = cell.proc_end[ids]
        end = np.take_along_axis(proc_end, at, axis=1)
        end = np.where(np.isfinite(end), np.maximum(end, t[:, None]), t[:, None] + self.process_s[at])
        # The least time to delivery of each glass inside (inf: nothing there).
        rem = np.full(where.shape, np.inf)
        rem[on_hand] = self.tail_s[np.minimum(steps[on_hand], n)]
        at_loader = (where == self.loader) & ~on_hand
        rem[at_loader] = self.new_glass_s
        after_chamber = self.get_s[at] + self.tail_s[np.minimum(self.step_of[at], n)]
        rem = np.where(done_here, after_chamber, rem)
        processing = in_chamber & ~done_here
        rem = np.where(processing, end - t[:, None] + after_chamber, rem)
        counts = rem <= left[:, None]
        # Glass still to come, one period apart. On a fixed schedule each glass has its slot, however late the cell runs,
        # and a late cell may take several in a row; with an input interval the next glass comes an interval after the
        # last entered, once the loader is empty.
        first = cell.next_arrival[ids].copy()
        if not self.scheduled:
            loaded = cell.chamber_glass[ids, self.loader] >= 0
            first = np.maximum(first, t + np.where(loaded, self.get_s[self.loader], 0.0))
        room = H + SLACK_S - self.new_glass_s - first
        arrivals = np.where(room >= 0, np.floor(room / self.period_s) + 1, 0).astype(np.int64)
        delivered = cell.counters.delivered[ids].astype(np.int64)
        best = delivered + counts.sum(axis=1) + arrivals
        # Each route step: the glasses past it, and what its chambers finish in time.
        rows = np.arange(len(ids))
        for i, ks in enumerate(self.steps, start=1):
            past = (counts & (steps >= i)).sum(axis=1)
            finish = np.zeros(len(ids), dtype=np.int64)
            for k in ks:
                g = cell.chamber_glass[ids, k]
                held = g >= 0
                ready = held & (np.take_along_axis(steps, np.maximum(g, 0)[:, None], axis=1)[:, 0] >= i)
                cycle = self.process_s[k] + self.turn_s[k]
                c0 = np.where(
                    held & ~ready,
                    end[rows, np.maximum(g, 0)],
                    np.where(ready, t + self.turn_s[k], t + self.put_s[k]) + self.process_s[k],
                )
                room = H + SLACK_S - self.get_s[k] - self.tail_s[i] - c0
                finish += np.where(room >= 0, np.floor(room / cycle) + 1, 0).astype(np.int64)
            best = np.minimum(best, delivered + past + finish)
        # The robot: the gets and puts the counted glasses still need, and the visits to the stations they need.
        get_op, put_op = self.op_s
        at_process, at_end, first_visit = self.visit_s
        s = np.minimum(steps, n)
        step_here = self.step_of[at]
        ops = np.zeros(where.shape)  # each glass's gets plus puts left; all but the loader's and unloader's are at chambers
        ops[on_hand] = (2 * (n - s) + 1)[on_hand]
        ops[at_loader] = 2 * n + 2
        ops = np.where(in_chamber, 2 * (n - step_here) + 2, ops)
        ends = np.where(at_loader, 2, 1)  # of those, at the loader and the unloader
        gets = np.where(on_hand, n - s, np.where(at_loader, n + 1, n - step_here + 1))
        handling = gets * get_op + (ops - gets) * put_op + (ops - ends) * at_process + ends * at_end
        work = np.where(counts, handling, np.inf)
        work.sort(axis=1)
        spent = np.concatenate([np.zeros((len(ids), 1)), np.cumsum(work, axis=1)], axis=1)  # the m cheapest
        per_new = (n + 1) * (get_op + put_op) + 2 * n * at_process + 2 * at_end
        budget = left + first_visit  # the first visit may need no move: the robot may be there already
        robot = np.zeros(len(ids), dtype=np.int64)
        for m in range(spent.shape[1]):
            spare = budget - spent[:, m]
            fits = spare >= 0
            extra = np.minimum(arrivals, np.floor(np.where(fits, spare, 0) / per_new).astype(np.int64))
            robot = np.where(fits, np.maximum(robot, m + extra), robot)
        return np.minimum(best, delivered + robot)
