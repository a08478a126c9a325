"""Loss detection: breaks, drops, slips and divergence from the records of every substep of a chunk.

:class:`Detection` is a mixin of :class:`~glasstwin.engines.physics.PhysicsCell`; it also holds
the hand-frame kinematics the detection reads (a glass's place on a hand, its speed relative to the
fork, whether it rests on the pads).
"""

from __future__ import annotations

import mujoco
import numpy as np

SLIP_SPEED_M_S = 0.05  # relative glass-on-hand speed that counts as slipping (friction creep is ~5 mm/s)
DROP_DEPTH_M = 0.15  # a glass this far below the stage height has left every support

WARNING_NAMES = [w for w in mujoco.mjtWarning.__members__ if w != "mjNWARNING"]


class Detection:
    """The loss detection of :class:`~glasstwin.engines.physics.PhysicsCell` (state lives on the cell)."""

    def _lifted(self, c: int, g: int) -> bool:
        """Glass g is off its stage's pins (at least 10 mm above where it rests on them)."""
        return g < 0 or float(self.qpos[c, self.glass_qadr[g] + 2]) > self.rest_z + 0.010

    def _detect(self, active: np.ndarray, rec: dict[str, np.ndarray], terms: dict) -> None:
        """Breaks, drops, slips and divergence from the records of every substep of the chunk.

        Each is stamped with the substep at which it happened, not with the chunk's end.
        """
        sens, qpos, qvel = rec["sensordata"], rec["qpos"], rec["qvel"]
        steps = qpos.shape[1]
        normal = np.abs(sens[:, :, self.contact_adr + 1])  # (n, steps, G) normal force of the strongest contact
        warnings = self.batch.warning[active, :, 1]  # (n, mjNWARNING) counters since the last reset
        for i, c in enumerate(active):
            c = int(c)
            at = lambda step: float(self.time[c]) - (steps - 1 - step) * self.dt  # noqa: B023, E731
            err = self.batch.error(c)
            raised = [WARNING_NAMES[j] for j in np.flatnonzero(warnings[i])]
            if err or raised or not np.isfinite(qpos[i, -1]).all():
                self.fault[c] = True
                self._log(c, "divergence", message=err or ", ".join(raised) or "non-finite state")
                continue
            for g in np.flatnonzero(self.glass_where[c] >= 0):
                g = int(g)
                over = np.flatnonzero(normal[i, :, g] > self.break_force)
                if len(over):
                    force = float(normal[i, :, g].max())
                    self._exit(c, g, "broken", terms, t=at(int(over[0])), cause="contact", force_n=round(force, 2))
                    continue
                below = np.flatnonzero(qpos[i, :, self.glass_qadr[g] + 2] < self.drop_z)
                if len(below):
                    self._exit(c, g, "dropped", terms, t=at(int(below[0])))
                    continue
                where = self.glass_where[c, g]
                if where >= self.K:
                    h = int(where - self.K)
                    resting = self._rests_on_hand(qpos[i], g, h)
                    if resting.any():
                        moved = np.linalg.norm(self._on_hand_xy(qpos[i], g, h) - self.carry_ref[c, g], axis=1)[resting].max()
                        self.carry_offset_m[c, g] = max(self.carry_offset_m[c, g], float(moved))
                if where >= self.K and not self.glass_slipped[c, g]:
                    h = int(where - self.K)
                    speed = self._relative_speed(qpos[i], qvel[i], g, h)
                    fast = np.flatnonzero(speed > SLIP_SPEED_M_S)
                    if len(fast):
                        self.glass_slipped[c, g] = True
                        self.counters.slipped[c] += 1
                        self._log(c, "slipped", g, hand=h, t=at(int(fast[0])), speed_m_s=round(float(speed.max()), 4))

    def _carry_figures(self, c: int, g: int) -> dict:
        return {"max_offset_mm": round(1e3 * float(self.carry_offset_m[c, g]), 3), **self._bending_figures(c, g)}

    def _on_hand_xy(self, qpos: np.ndarray, g: int, h: int) -> np.ndarray:
        """(steps, 2) position of glass g in hand h's frame (along the stroke from the fork centre, across it)."""
        a = self.glass_qadr[g]
        heading = qpos[:, self.q_theta] + self.geo.hand_yaw_rad[h]
        rel = qpos[:, a : a + 2].copy()
        if self.q_travel is not None:
            rel[:, 0] -= qpos[:, self.q_travel]
        along = rel[:, 0] * np.cos(heading) + rel[:, 1] * np.sin(heading) - (self.geo.r_home_m + qpos[:, self.q_ext[h]])
        across = -rel[:, 0] * np.sin(heading) + rel[:, 1] * np.cos(heading)
        return np.stack([along, across], axis=1)

    def _relative_speed(self, qpos: np.ndarray, qvel: np.ndarray, g: int, h: int) -> np.ndarray:
        """Speed of glass g relative to the fork of hand h at each substep of a chunk (rigid-body kinematics);
        0 where the glass does not rest on the hand's pads."""
        a, v = self.glass_qadr[g], self.glass_vadr[g]
        p = qpos[:, a : a + 3]
        vg = qvel[:, v : v + 2]  # horizontal only: a glass set down on pins leaves the hand vertically
        w = qvel[:, self.v_theta]
        heading = qpos[:, self.q_theta] + self.geo.hand_yaw_rad[h]
        ext_dir = np.stack([np.cos(heading), np.sin(heading)], axis=1)
        base = np.zeros((len(p), 2))
        hand_v = np.zeros((len(p), 2))
        if self.q_travel is not None:
            base[:, 0] = qpos[:, self.q_travel]
            hand_v[:, 0] = qvel[:, self.v_travel]
        rel = p[:, :2] - base
        hand_v[:, 0] += -w * rel[:, 1] + qvel[:, self.v_ext[h]] * ext_dir[:, 0]
        hand_v[:, 1] += w * rel[:, 0] + qvel[:, self.v_ext[h]] * ext_dir[:, 1]
        # Only substeps where the glass rests on this hand's pads count (not while set down or picked up).
        return np.where(self._rests_on_hand(qpos, g, h), np.linalg.norm(vg - hand_v, axis=1), 0.0)

    def _rests_on_hand(self, qpos: np.ndarray, g: int, h: int) -> np.ndarray:
        """(steps,) the glass rests on hand h's pads (within 3 mm of their top), not set down or picked up."""
        pad_top = self.geo.hand_base_z_m[h] + qpos[:, self.q_lift[h]]
        return np.abs(qpos[:, self.glass_qadr[g] + 2] - self.geo.glass_t_m / 2 - pad_top) < 3e-3
