"""The sheet's bending in a physics run (``glass.model: bending``): sag, ringing, settling, bending stress.

:class:`Ringing` is a mixin of :class:`~glasstwin.engines.physics.PhysicsCell`. The rigid plate of the
contact physics carries each sheet; on top of it every sheet on a fork carries the modal coordinates of
:mod:`glasstwin.bending.modal` (its lowest bending modes about its rest on the fork), which

* the fork's vertical acceleration drives at every substep (the lift's motion and its servo's settling, read
  from the records of the chunk): turns, the track and the hand's extension move the sheet in its plane and
  excite no bending in this model;
* a hand-over starts: a get lifts the sheet off its pins onto the fork, a put sets it on the pins, each
  leaving the ringing the modal model computes for that station (what the two rests do not share);
* must have decayed below ``glass.settle_mm`` before a get retracts through the chamber's opening and before
  a put sets the sheet down: the motion holds its pose until then (a ``ringing`` interval in the log, so the
  timed engine's calibration measures it as part of the motion);
* breaks the sheet (``broken``, cause ``bending``) where the rest's stress and the modes' stress together pass
  ``glass.strength_mpa``, (cause ``support``) where the contact stress at a pad or pin it lies on does (its
  force there from the rest's and the modes' reactions, :mod:`glasstwin.bending.contact`), or (cause
  ``slot_valve``) where, carried through a station's valve, an edge meets a lip head-on or the lip it rides
  over pushes its stress past the strength (:mod:`glasstwin.bending.valve`; below it, a ``slot_touch``);
* presses on a neighbour in a cassette where its ringing passes the gap, and breaks (cause ``cassette``) where
  that passes its strength, else touches it (a ``cassette_touch``; :mod:`glasstwin.bending.cassette`).

A sheet on a stage carries no coordinates: nothing drives it there, so the ringing a put leaves is known at
the put (the stage's rest plus that ringing is the largest sag and stress it has there).
"""

from __future__ import annotations

import math

import numpy as np

from glasstwin.bending.cassette import station_gaps
from glasstwin.bending.modal import MODES, ModalOscillator, SupportModes, bending_model
from glasstwin.bending.valve import touch
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin.actions import GET, PUT

SETTLE_MAX_S = 30.0  # a sheet still ringing after this long: the motion goes on and the log says so
MOVING_M_S = 0.01  # a hand extending faster than this is passing through the station's opening (a servo's wobble is slower)


class Ringing:
    """The bending of :class:`~glasstwin.engines.physics.PhysicsCell`'s sheets (state lives on the cell)."""

    def _init_ringing(self, scene: CompiledScene) -> None:
        self.bending = bending_model(scene.recipe)
        if self.bending is None:
            return
        self.fork_modes = ModalOscillator(self.bending.fork, self.bending.damping_ratio, self.dt)
        self.ring = np.zeros((self.n, self.G, MODES, 2))  # each sheet's modal state on its fork (q, q')
        self.ring_hand = np.full((self.n, self.G), -1)  # the hand a sheet rings on (-1: none)
        self.ring_peak_m = np.zeros((self.n, self.G))  # largest deflection beyond the fork's rest since the get
        self.ring_stress_pa = np.zeros((self.n, self.G))  # largest stress since the get (the put's stage included)
        self.ring_contact_pa = np.zeros((self.n, self.G))  # largest contact stress at a pad or pin, likewise
        self.ring_touching = np.zeros((self.n, self.G), dtype=bool)  # scraping a valve's lip now
        self.ring_in_cassette = np.zeros((self.n, self.G), dtype=bool)  # touching a cassette's neighbour now
        self.cassette = station_gaps(scene.recipe, self.bending)  # by station: the gaps to a cassette's neighbours
        self.ring_stage_sag_m = np.zeros((self.n, self.G))  # the sag on the stage the put left it on
        self.lift_v = np.zeros((self.n, self.H))  # each lift's velocity at the last substep read
        self.slot_half_m = np.array([(c.slot_mm or math.inf) * 5e-4 for c in scene.recipe.chambers])

    def _reset_ringing(self, ids: np.ndarray) -> None:
        if self.bending is None:
            return
        self.ring[ids] = 0.0
        self.ring_hand[ids] = -1
        self.ring_peak_m[ids] = self.ring_stress_pa[ids] = self.ring_contact_pa[ids] = self.ring_stage_sag_m[ids] = 0.0
        self.ring_touching[ids] = self.ring_in_cassette[ids] = False
        self.lift_v[ids] = 0.0

    # -- marks of a get and a put ---------------------------------------------------------------------
    def _ring_marks(self, c: int, kind: int, hand: int, segs: list, controls: np.ndarray) -> list[tuple[int, str, int, int]]:
        """Where a get's lift meets the sheet (its pads reach the sheet's underside: the hand-over starts its
        ringing) and where the get settles it, before the hand retracts; where a put settles its sheet, before
        it reaches in and before it lowers the sheet onto the pins, and hands it over."""
        if self.bending is None or kind not in (GET, PUT):
            return []
        tags = [seg.tag for seg in segs]
        if kind == GET:
            g, at = int(self.chamber_glass[c, self.station[c]]), tags.index("retract")
            if g < 0:
                return []
            lifted = segs[at - 1].end_step if at > 0 else segs[at].end_step
            start = segs[at - 2].end_step if at > 1 else 0
            underside = self.rest_z - self.geo.glass_t_m / 2 - self.geo.hand_base_z_m[hand]
            meets = np.flatnonzero(controls[start:lifted, self.act.lift[hand]] >= underside)
            meet = start + int(meets[0]) if len(meets) else lifted
            return [(meet, "ring_get", g, hand), (lifted, "settle", g, hand)]
        g = int(self.hand_glass[c, hand])
        if g < 0:
            return []
        reach = tags.index("reach")
        before = [(segs[reach - 1].end_step, "settle", g, hand)] if reach > 0 else []
        step = segs[reach].end_step
        return [*before, (step, "settle", g, hand), (step, "ring_put", g, hand)]

    def _ring_mark(self, c: int, plan, what: str, g: int, h: int, terms: dict) -> int:
        """Carry out a mark; the substeps a settle holds the pose for (0: go on)."""
        if what == "ring_get":
            k = int(self.station[c])
            if self.glass_where[c, g] != k:
                return 0  # lost on the way
            q = np.asarray(self.bending.get[k].q)
            self.ring[c, g, :, 0], self.ring[c, g, :, 1] = q, 0.0
            self.ring_hand[c, g] = h
            self.ring_peak_m[c, g] = self.bending.fork.deflection_m(q)
            self.ring_stress_pa[c, g] = self.ring_contact_pa[c, g] = 0.0
            self._check_stress(c, g, self.bending.fork, np.abs(q), terms)
            return 0
        if what == "ring_put":
            if self.ring_hand[c, g] < 0:
                return 0
            k = int(self.station[c])
            stage, q = self.bending.stage(k), np.asarray(self.bending.put[k].q)
            self.ring_stage_sag_m[c, g] = stage.sag_m + stage.deflection_m(q)
            self.ring_hand[c, g] = -1
            self._check_stress(c, g, stage, np.abs(q), terms)
            return 0
        # settle
        if self.ring_hand[c, g] != h:
            return 0
        if plan.action[0] == GET and not self._lifted(c, g):
            self.ring_hand[c, g] = -1  # the get missed it: the sheet is still on its pins
            return 0
        x = self.ring[c, g]
        wait_s = self.fork_modes.settle_time_s(x, self.bending.settle_m)
        if wait_s <= 0.0:
            if plan.ringing_since is not None:
                self._log(c, "ring_settled", g, hand=h)
                plan.ringing_since = None
            return 0
        if plan.ringing_since is None:
            plan.ringing_since = float(self.time[c])
            motion = "get" if plan.action[0] == GET else "put"
            amplitude_mm = round(1e3 * self.fork_modes.envelope_m(x), 3)
            self._log(c, "ringing", g, hand=h, motion=motion, amplitude_mm=amplitude_mm)
        if float(self.time[c]) - plan.ringing_since + wait_s > SETTLE_MAX_S:
            self._log(c, "ring_settled", g, hand=h, timeout=True)
            plan.ringing_since = None
            return 0
        return max(1, math.ceil(wait_s / self.dt))

    # -- every chunk ----------------------------------------------------------------------------------
    def _ring_chunk(self, active: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, terms: dict) -> None:
        """Drive each ringing sheet by its fork's vertical acceleration over the chunk's substeps."""
        if self.bending is None:
            return
        for i, c in enumerate(active):
            c = int(c)
            v = qvel[i][:, self.v_lift]  # (steps, H)
            ringing = np.flatnonzero(self.ring_hand[c] >= 0)
            if len(ringing):
                accel = np.diff(np.concatenate([self.lift_v[c][None], v]), axis=0) / self.dt
            self.lift_v[c] = v[-1]
            for g in ringing:
                g, h = int(g), int(self.ring_hand[c, g])
                if self.glass_where[c, g] < 0:
                    self.ring_hand[c, g] = -1
                    continue
                _, qmax = self.fork_modes.run(self.ring[c, g], accel[:, h])
                peak = self.bending.fork.deflection_m(qmax)
                self.ring_peak_m[c, g] = max(self.ring_peak_m[c, g], peak)
                if self._check_stress(c, g, self.bending.fork, qmax, terms):
                    continue
                k, speed = int(self.station[c]), np.abs(qvel[i][:, self.v_ext[h]])
                if self._through_valve(c, g, h, k, qmax, speed, terms):
                    continue
                if k in self.cassette:
                    self._through_cassette(c, g, h, k, qmax, speed, terms)

    def _through_valve(self, c: int, g: int, h: int, k: int, qmax: np.ndarray, speed: np.ndarray, terms: dict) -> bool:
        """Glass g carried by hand h at ``speed`` (m/s per substep of the chunk) through station k's slot valve:
        head-on at an edge it chips, riding over the lip it breaks above its strength and scrapes below
        (:mod:`glasstwin.bending.valve`; one ``slot_touch`` event per scrape). True: broken."""
        through = speed > MOVING_M_S
        hit = None
        if through.any() and math.isfinite(self.slot_half_m[k]):
            hit = touch(self.bending.fork, self.bending.lip, qmax, float(self.slot_half_m[k]), float(speed.max()))
        if hit is None:
            self.ring_touching[c, g] = False
            return False
        t = self._entered_s(c, through)
        sag_mm, where = round(1e3 * hit.sag_m, 2), [round(1e3 * hit.where_m[0]), round(1e3 * hit.where_m[1])]
        valve = self.chamber_names[k]
        if hit.edge:
            self._exit(c, g, "broken", terms, t=t, cause="slot_valve", valve=valve, sag_mm=sag_mm, edge=True)
            self.ring_hand[c, g] = -1
            return True
        self.ring_stress_pa[c, g] = max(self.ring_stress_pa[c, g], hit.stress_pa)
        figures = {"force_n": round(hit.force_n, 2), "stress_mpa": round(1e-6 * hit.stress_pa, 2), "sag_mm": sag_mm}
        if hit.stress_pa > self.bending.strength_pa:
            self._exit(c, g, "broken", terms, t=t, cause="slot_valve", valve=valve, where_mm=where, **figures)
            self.ring_hand[c, g] = -1
            return True
        if not self.ring_touching[c, g]:
            self._log(c, "slot_touch", g, chamber=k, hand=h, t=t, **figures)
            self.ring_touching[c, g] = True
        return False

    def _through_cassette(self, c: int, g: int, h: int, k: int, qmax: np.ndarray, speed: np.ndarray, terms: dict) -> None:
        """Glass g carried by hand h through station k's cassette: where its ringing's bound passes the gap to a
        neighbour, the two sheets press on each other by the overlap over their gives in series; above its strength
        the carried sheet breaks (cause ``cassette``), below it touches (one ``cassette_touch`` per touch). The
        neighbour is the cassette's, not a glass of the cell: its stress is reported, not booked
        (:mod:`glasstwin.bending.cassette`)."""
        through = speed > MOVING_M_S
        gaps, ringing_m = self.cassette[k], self.bending.fork.deflection_m(qmax)
        side = next((s for s, gap in (("above", gaps.above_m), ("below", gaps.below_m)) if ringing_m >= gap), None)
        if not through.any() or side is None:
            self.ring_in_cassette[c, g] = False
            return
        gap_m = gaps.above_m if side == "above" else gaps.below_m
        carried, neighbour = self.bending.neighbours[self.bending.station_stage[k]].pair(side)
        force_n = (ringing_m - gap_m) / (carried.compliance_m_per_n + neighbour.compliance_m_per_n)
        stress_pa, (i, j) = carried.stress(self.bending.fork.stress_field_pa(qmax), force_n)
        theirs_pa, _ = neighbour.stress(self.bending.stage(k).stress_field_pa(np.zeros(MODES)), force_n)
        self.ring_stress_pa[c, g] = max(self.ring_stress_pa[c, g], stress_pa)
        t = self._entered_s(c, through)
        figures = {
            "side": side,
            "gap_mm": round(1e3 * gap_m, 2),
            "force_n": round(force_n, 2),
            "stress_mpa": round(1e-6 * stress_pa, 2),
            "neighbour_stress_mpa": round(1e-6 * theirs_pa, 2),
        }
        if stress_pa > self.bending.strength_pa:
            fork = self.bending.fork
            where = [round(1e3 * fork.x_m[i]), round(1e3 * fork.y_m[j])]
            self._exit(c, g, "broken", terms, t=t, cause="cassette", cassette=self.chamber_names[k], where_mm=where, **figures)
            self.ring_hand[c, g] = -1
        elif not self.ring_in_cassette[c, g]:
            self._log(c, "cassette_touch", g, chamber=k, hand=h, t=t, ringing_mm=round(1e3 * ringing_m, 2), **figures)
            self.ring_in_cassette[c, g] = True

    def _entered_s(self, c: int, through: np.ndarray) -> float:
        """The time of the chunk's first substep that moved the hand through an opening (``through``: per substep)."""
        return float(self.time[c]) - (len(through) - 1 - int(np.flatnonzero(through)[0])) * self.dt

    def _check_stress(self, c: int, g: int, modes, qmax: np.ndarray, terms: dict) -> bool:
        """Break glass g where its bending stress, or the contact stress at a pad or pin it lies on, passes its
        strength (the larger names the cause); keep the largest of each. True: broken."""
        field = modes.stress_field_pa(qmax)
        bending, (x, y) = modes.stress(qmax, field)
        contact, (cx, cy), force = modes.contact_stress(qmax, field)
        self.ring_stress_pa[c, g] = max(self.ring_stress_pa[c, g], bending)
        self.ring_contact_pa[c, g] = max(self.ring_contact_pa[c, g], contact)
        if max(bending, contact) <= self.bending.strength_pa:
            return False
        if contact > bending:
            where, extra = (cx, cy), {"cause": "support", "stress_mpa": round(1e-6 * contact, 2), "force_n": round(force, 2)}
        else:
            where, extra = (x, y), {"cause": "bending", "stress_mpa": round(1e-6 * bending, 2)}
        self._exit(c, g, "broken", terms, **extra, where_mm=[round(1e3 * where[0]), round(1e3 * where[1])])
        self.ring_hand[c, g] = -1
        return True

    def _ring_idle(self, c: int, steps: int) -> None:
        """Time skipped without physics: the sheets on the forks ring down freely."""
        if self.bending is None:
            return
        for g in np.flatnonzero(self.ring_hand[c] >= 0):
            self.fork_modes.run(self.ring[c, int(g)], np.zeros(steps))

    def _bending_figures(self, c: int, g: int) -> dict:
        """The carried event's bending figures of glass g (its put): largest sag on the fork and on the stage, stress."""
        if self.bending is None:
            return {}
        return {
            "max_sag_mm": round(1e3 * float(self.bending.fork.sag_m + self.ring_peak_m[c, g]), 3),
            "stage_sag_mm": round(1e3 * float(self.ring_stage_sag_m[c, g]), 3),
            "max_stress_mpa": round(1e-6 * float(self.ring_stress_pa[c, g]), 3),
            "contact_stress_mpa": round(1e-6 * float(self.ring_contact_pa[c, g]), 3),
        }

    def sheet_shape(self, c: int, g: int) -> tuple[np.ndarray, np.ndarray, SupportModes] | None:
        """Glass g's deflection and stress fields (nx, ny) now and the support they are on (None: no bending model,
        or the glass is not on a fork or a stage): for the recording."""
        if self.bending is None:
            return None
        where = int(self.glass_where[c, g])
        if self.ring_hand[c, g] >= 0:
            modes, q = self.bending.fork, self.ring[c, g, :, 0]
        elif 0 <= where < self.K:
            modes, q = self.bending.stage(where), np.zeros(MODES)
        else:
            return None
        return modes.shape_m(q), modes.stress_field_pa(q), modes
