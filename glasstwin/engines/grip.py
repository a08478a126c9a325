"""The stick-slip grip (``physics.grip: stick_slip``): a weld while friction can hold the glass.

:class:`Grip` is a mixin of :class:`~glasstwin.engines.physics.PhysicsCell`: it switches a
glass's weld on where a get lifts it and off where a put sets it down, finds the substep at which
the force a held glass needs exceeds what friction gives (the glass then slips and the cell goes
back to that substep), and puts a cell back to a recorded batch state.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from glasstwin.scene.compiler import CompiledScene, grip_name
from glasstwin.scene.geometry import fork_pads_xy_m
from glasstwin.twin.actions import GET, PUT

# The components of a batch row (mjSTATE_INTEGRATION) in their order, and the MjData field of each.
_STATE_FIELDS = [
    ("mjSTATE_TIME", "time"),
    ("mjSTATE_QPOS", "qpos"),
    ("mjSTATE_QVEL", "qvel"),
    ("mjSTATE_ACT", "act"),
    ("mjSTATE_HISTORY", "history"),
    ("mjSTATE_WARMSTART", "qacc_warmstart"),
    ("mjSTATE_CTRL", "ctrl"),
    ("mjSTATE_QFRC_APPLIED", "qfrc_applied"),
    ("mjSTATE_XFRC_APPLIED", "xfrc_applied"),
    ("mjSTATE_EQ_ACTIVE", "eq_active"),
    ("mjSTATE_MOCAP_POS", "mocap_pos"),
    ("mjSTATE_MOCAP_QUAT", "mocap_quat"),
    ("mjSTATE_USERDATA", "userdata"),
    ("mjSTATE_PLUGIN", "plugin_state"),
    ("mjSTATE_PLASTIC", "plastic"),
]
STATE = int(mujoco.mjtState.mjSTATE_INTEGRATION)


class Grip:
    """The grip methods of :class:`~glasstwin.engines.physics.PhysicsCell` (state lives on the cell)."""

    def _init_grip(self, scene: CompiledScene) -> None:
        """Ids and constants of the stick-slip grip (``physics.grip: stick_slip``).

        Why a weld: MuJoCo's friction is a soft velocity constraint with no position term, so a
        glass under a steady tangential demand creeps at a rate set by the contact's time constant,
        whatever the friction coefficient (16 mm per turn at the default 0.02 s; it needs a 0.5 ms
        substep to stay under 0.5 mm). Static friction does not creep: while the demand stays inside
        the friction limit the glass moves with the hand, which a weld gives exactly at today's substep.
        """
        m = self.model
        self.grip = self.recipe.physics.grip == "stick_slip"
        self.gripped = np.full((self.n, self.G), -1, dtype=np.int64)  # the hand whose weld holds glass g
        self.mu = self.recipe.glass.friction
        self.gravity = float(-m.opt.gravity[2])
        # The pads' mean distance from the glass centre: the lever of the friction that resists a turn.
        self.grip_radius_m = float(np.mean([math.hypot(x, y) for x, y in fork_pads_xy_m(self.recipe)]))
        self.glass_izz_per_kg = (self.geo.glass_l_m**2 + self.geo.glass_w_m**2) / 12.0
        self.grip_utilization = np.zeros((self.n, self.G))  # the largest demand / friction limit while held
        if not self.grip:
            return
        self.grip_eq = np.array([[m.equality(grip_name(g, h)).id for h in range(self.H)] for g in range(self.G)])
        self.fork_body = np.array([m.body(f"hand{h}_fork").id for h in range(self.H)])
        self.eq_active = self.batch.bind("eq_active")
        self.eq_data = self.batch.expand("eq_data")
        self.xpos = self.batch.bind("xpos")
        self.xquat = self.batch.bind("xquat")
        self.state_views = []
        for spec, name in _STATE_FIELDS:
            size = mujoco.mj_stateSize(m, int(getattr(mujoco.mjtState, spec)))
            self.state_views.append((size, self.batch.bind(name) if size else None))
        assert sum(size for size, _ in self.state_views) == self.batch.nstate

    def _grip_marks(self, c: int, kind: int, hand: int, segs: list) -> list[tuple[int, str, int, int]]:
        """Where a get switches its glass's grip on (lifted, before the hand retracts) and a put switches
        it off (the hand over the stage, before it lowers the glass onto the pins)."""
        if not self.grip or kind not in (GET, PUT):
            return []
        tags = [seg.tag for seg in segs]
        if kind == GET:
            g = int(self.chamber_glass[c, self.station[c]])
            at = tags.index("retract")
            return [(segs[at - 1].end_step, "engage", g, hand)] if g >= 0 and at > 0 else []
        g = int(self.hand_glass[c, hand])
        return [(segs[tags.index("reach")].end_step, "release", g, hand)] if g >= 0 else []

    def _engage(self, c: int, g: int, h: int) -> None:
        """Weld glass g to hand h where it rests now, if it rests on the hand's pads off its stage."""
        if g < 0 or self.glass_where[c, g] < 0 or self.gripped[c, g] >= 0:
            return
        if not (self._rests_on_hand(self.qpos[c][None], g, h)[0] and self._lifted(c, g)):
            return
        self.batch.forward(np.array([c], dtype=np.int64))
        f, b = self.fork_body[h], self.glass_body[g]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, self.xquat[c, f])
        relpos = rot.reshape(3, 3).T @ (self.xpos[c, b] - self.xpos[c, f])
        inv, relquat = np.zeros(4), np.zeros(4)
        mujoco.mju_negQuat(inv, self.xquat[c, f])
        mujoco.mju_mulQuat(relquat, inv, self.xquat[c, b])
        e = self.grip_eq[g, h]
        self.eq_data[c, e, :3] = 0.0  # anchor: the glass centre
        self.eq_data[c, e, 3:6] = relpos
        self.eq_data[c, e, 6:10] = relquat
        self.eq_data[c, e, 10] = 1.0  # torquescale
        self.eq_active[c, e] = 1.0
        self.gripped[c, g] = h

    def _release(self, c: int, g: int) -> None:
        if self.grip and self.gripped[c, g] >= 0:
            self.eq_active[c, self.grip_eq[g, self.gripped[c, g]]] = 0.0
            self.gripped[c, g] = -1

    def _grip_cut(self, c: int, qvel: np.ndarray, qvel_before: np.ndarray, qpos: np.ndarray) -> int | None:
        """The first substep of the chunk at which a held glass needs more than friction gives, or None.

        The force a held glass needs is its mass times the acceleration of the place on the hand where it
        rests (the rigid-body kinematics of the turret, track, extension and lift, from the joints'
        recorded velocities): a tangential force m |a_xy| and, since the glass turns with the turret, a
        torque I_zz |alpha| about its centre. Friction gives mu N, N = m (g + a_z); the two are combined
        as sqrt(F^2 + (T / r)^2) <= mu N with r the pads' distance from the glass centre. The glasses
        that exceed it at that substep are let go and logged as slipped there. (The glass's own
        acceleration is not used: while welded it rings with the pads at the substep's frequency, about
        1 m/s^2, a numerical effect no real glass has.)
        """
        held = np.flatnonzero(self.gripped[c] >= 0)
        if not len(held):
            return None
        vel = np.concatenate([qvel_before[None], qvel])
        acc = np.diff(vel, axis=0) / self.dt  # (steps, nv) joint accelerations
        w, alpha = qvel[:, self.v_theta], acc[:, self.v_theta]
        first, over_at = qvel.shape[0], {}
        for g in held:
            h = int(self.gripped[c, g])
            a = self.glass_qadr[g]
            p = qpos[:, a : a + 2].copy()  # the glass centre relative to the turret axis
            a_xy = np.zeros_like(p)
            if self.q_travel is not None:
                p[:, 0] -= qpos[:, self.q_travel]
                a_xy[:, 0] += acc[:, self.v_travel]
            heading = qpos[:, self.q_theta] + self.geo.hand_yaw_rad[h]
            u = np.stack([np.cos(heading), np.sin(heading)], axis=1)
            n = np.stack([-u[:, 1], u[:, 0]], axis=1)
            z_cross_p = np.stack([-p[:, 1], p[:, 0]], axis=1)
            e, e_dot = qvel[:, self.v_ext[h]], acc[:, self.v_ext[h]]
            a_xy += alpha[:, None] * z_cross_p - (w * w)[:, None] * p + (2 * e * w)[:, None] * n + e_dot[:, None] * u
            need = np.hypot(np.linalg.norm(a_xy, axis=1), self.glass_izz_per_kg * np.abs(alpha) / self.grip_radius_m)
            limit = self.mu * (self.gravity + acc[:, self.v_lift[h]])
            over = np.flatnonzero(need > limit)
            seen = need[: over[0]] / limit[: over[0]] if len(over) else need / limit
            if len(seen):
                self.grip_utilization[c, g] = max(self.grip_utilization[c, g], float(seen.max()))
            if len(over):
                over_at[int(g)] = int(over[0])
                first = min(first, int(over[0]))
        if not over_at:
            return None
        t = float(self.time[c]) - (qvel.shape[0] - 1 - first) * self.dt
        for g, k in over_at.items():
            if k == first:
                h = int(self.gripped[c, g])
                self._release(c, g)
                if not self.glass_slipped[c, g]:
                    self.glass_slipped[c, g] = True
                    self.counters.slipped[c] += 1
                    self._log(c, "slipped", g, hand=h, t=t, cause="friction limit")
        return first

    def _restore(self, c: int, row: np.ndarray) -> None:
        """Put cell c back to a recorded state (a row of the batch, mjSTATE_INTEGRATION), grips as they are now."""
        active = self.eq_active[c].copy() if self.grip else None
        offset = 0
        for size, view in self.state_views:
            if size:
                if view.ndim == 1:
                    view[c] = row[offset]
                else:
                    view[c] = row[offset : offset + size].reshape(view.shape[1:])
            offset += size
        if active is not None:
            self.eq_active[c] = active
        self.batch.forward(np.array([c], dtype=np.int64))
