"""The timed engine: the same cell model with no contact physics, every action timed by calibration.

Each macro action takes the duration the physics engine measured for it on the same recipe
(:mod:`glasstwin.engines.calibration`), so N cells advance together with numpy operations over the
cells: Python loops over cells run only to write the event log (off for training) and to draw
input jitter from each cell's own stream. It never breaks, drops or slips glass, and
every report made with it says ``engine: timed`` so that no figure from it is taken for physics.

What happens inside an action is what the physics engine does at the same instants: a glass due
at the loader appears at its arrival time (rounded up to the substep, as the physics engine ends
its chunks there), processing ends at its exact time, and the action's own effects come at its
end, followed by the settling of a put glass and any arrival due then.
"""

from __future__ import annotations

import numpy as np

from glasstwin.engines.calibration import Calibration, load_or_measure, motion_key_space, motion_keys
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin.actions import PUT, WAIT
from glasstwin.twin.flow import EPS_S
from glasstwin.twin.model import CellModel
from glasstwin.twin.state import IGNORED, StateArray


class TimedCell(CellModel):
    """N cells of one recipe whose actions take their calibrated durations."""

    engine = "timed"
    ENGINE_STATE = (StateArray("uncalibrated", (), np.int64, 0, IGNORED, "a count of actions the planner timed: bookkeeping"),)

    def __init__(
        self, scene: CompiledScene, n_cells: int = 1, calibration: Calibration | None = None, log_events: bool = True
    ) -> None:
        super().__init__(scene, n_cells, log_events)
        self.calibration = calibration if calibration is not None else load_or_measure(scene)
        table = self.calibration.durations(motion_key_space(self))
        self._measured = ~np.isnan(self.calibration.measured_s)
        self._settle_s = self.calibration.settle_delay_s
        self._duration_s = table
        self.time = np.zeros(n_cells)
        self.reset()

    def heading_rad(self) -> np.ndarray:
        return self.station_heading_rad(self.station, self.front)

    def _reset_engine(self, ids: np.ndarray) -> None:
        self.time[ids] = 0.0

    def _execute(self, ids: np.ndarray, kind: np.ndarray, arg: np.ndarray, wait_s: np.ndarray, terms: dict) -> None:
        keys = motion_keys(self, ids, kind, arg, self.turn_to_front[ids])  # the step chose the rotates' fronts
        motion = kind != WAIT
        dur = wait_s.copy()
        dur[motion] = self._duration_s[keys[motion]]
        puts = kind == PUT
        if puts.any():
            dur[puts] += self._settle_s[self.station[ids[puts]]]
        self.uncalibrated[ids[motion]] += ~self._measured[keys[motion]]
        t0 = self.time[ids].copy()
        t1 = t0 + dur
        # A glass due at an empty loader during the action appears at its arrival time.
        na = self.next_arrival[ids]
        ta = t0 + np.ceil((na - t0) / self.dt - EPS_S / self.dt) * self.dt
        mid = (self.chamber_glass[ids, self.loader] < 0) & (na > t0 + EPS_S) & (ta < t1 - EPS_S) & motion
        if mid.any():
            c = ids[mid]
            self.time[c] = ta[mid]
            self._process_clock(c)
            self._arrivals(c)
        self.time[ids] = t1
        self._process_clock(ids)
        put_cells = self._finish(ids, kind, arg)
        self._settled(put_cells, self.station[put_cells], terms)
