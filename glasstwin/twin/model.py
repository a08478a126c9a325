"""The cell model: state, glass flow, rewards and the event log of N cells, over an engine.

:class:`CellModel` holds every rule of the cell that does not depend on how motion is simulated:

* arrivals at the loader (every ``input_interval_s`` while it is empty, held while occupied; or a
  fixed ``arrivals_per_h`` schedule that queues upstream),
* processing (starts when a glass rests on a process stage, ends after its drawn process time),
* the chamber timers (:meth:`CellModel._clock`): process ends, residency limits (``overdue`` scrap),
  cleanings, faults and repairs, handled in time order at the exact instant each falls due,
* the unloader (a resting glass is counted, processed or not, and leaves the cell),
* what each finished action does to the glass (who holds which glass now),
* the waits (until the next arrival, process end or settling), the reward terms, the event log,
* the queries that masks, observations and scripted policies read (:mod:`glasstwin.twin.rules`).

An engine subclass carries out the motion of a decision's macro action and reports what the
physics did: :class:`~glasstwin.engines.physics.PhysicsCell` runs contact physics on
``mujoco.batch`` (the truth), :class:`~glasstwin.engines.timed.TimedCell` takes each action's
duration from a calibration measured on the physics engine. Both call the same transitions here,
so the masks, rewards and event logs of the two engines are made by one piece of code.

The event log (``events[cell]``) is the single record that KPIs, timetables and reviews read.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from glasstwin.recipe import Role
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin import rules, state
from glasstwin.twin.actions import GET, KIND_NAMES, ROTATE, WAIT, ActionSpace
from glasstwin.twin.chambers import BEHAVIOURS, EVENT_KINDS, ChamberBehaviour
from glasstwin.twin.chambers.base import ChamberBehaviour as _Base
from glasstwin.twin.chambers.processing import Processing
from glasstwin.twin.events import REWARD_TERMS, Counters
from glasstwin.twin.flow import GlassFlow
from glasstwin.twin.variability import (
    FAULT_STREAM,
    PROCESS_STREAM,
    UnseededStream,
    chamber_randomness,
    saved,
    stream_key,
    without_variation,
)

LIFT_LEVELS = ("low", "high")


@dataclass
class StepResult:
    """What one decision step gave each cell."""

    duration_s: np.ndarray
    reward: np.ndarray
    terms: dict[str, np.ndarray]
    invalid: np.ndarray
    fault: np.ndarray


class CellModel(GlassFlow):
    """N cells of one recipe: the rules and the log; an engine subclass supplies the motion."""

    engine = "model"
    memo: dict | None = None  # answers kept while the state is frozen (glasstwin.twin.rules.memoised)
    bending = None  # the sheets' bending model (glasstwin.bending.modal): the physics engine's, with glass.model: bending

    def __init__(self, scene: CompiledScene, n_cells: int = 1, log_events: bool = True) -> None:
        self.scene = scene
        self.recipe = recipe = scene.recipe
        self.geo = geo = scene.geometry
        self.n = n_cells
        self.log_events = log_events
        self.dt = float(scene.model.opt.timestep)
        self.K = len(recipe.chambers)
        self.H = recipe.robot.arms
        self.G = len(scene.names.glass_bodies)
        self.actions = ActionSpace(self.K, self.H)
        self.chamber_names = [c.name for c in recipe.chambers]
        self.action_names = self.actions.names(self.chamber_names)
        self.n_steps = recipe.n_steps
        self.loader = recipe.loader_index
        self.unloader = recipe.unloader_index
        self.step_of = np.array([st.step for st in geo.stations], dtype=np.int64)
        self.process_time = np.array([st.process_time_s for st in geo.stations])
        self.track_m = np.array([st.track_m for st in geo.stations])  # each station's place on the track
        roles = [st.role for st in geo.stations]
        self.is_loader = np.array([r is Role.loader for r in roles])
        self.is_process = np.array([r is Role.process for r in roles])
        self.is_unloader = np.array([r is Role.unloader for r in roles])
        self.kin = geo.kinematics  # how the robot type works its hands (glasstwin.scene.kinematics)
        self.rw = recipe.rewards
        # Lift positions as codes into one sorted list of the values the lifts are ever commanded to.
        values = sorted({round(geo.lift_target_m(h, lv), 9) for h in range(self.H) for lv in LIFT_LEVELS})
        self.lift_values_m = np.array(values)
        self.lift_level_code = np.array(
            [[values.index(round(geo.lift_target_m(h, lv), 9)) for lv in LIFT_LEVELS] for h in range(self.H)]
        )  # (H, 2): code of hand h's low / high level
        # Variation, cleaning, residency and faults (glasstwin.twin.variability): their parameters.
        self.var = chamber_randomness(recipe)
        # Every declared per-cell array (glasstwin.twin.state), the unused behaviours' too: a reader may ask.
        self.state_arrays = self._declared_state()
        state.allocate(self, self.state_arrays, n_cells, {"K": self.K, "H": self.H, "G": self.G})
        self._use_behaviours([B(self) for B in BEHAVIOURS if B.used_by(recipe)])
        self.seed = 0
        self.counters = Counters(n_cells)
        self.events: list[list[dict]] = [[] for _ in range(n_cells)]
        self._seed_streams(0)
        self._terms = self._new_terms()  # where the clock's exits book their rewards (each step sets its own)

    ENGINE_STATE: tuple[state.StateArray, ...] = ()  # the per-cell arrays an engine adds

    @classmethod
    def _declared_state(cls) -> tuple[state.StateArray, ...]:
        arrays = (*state.CORE, *(a for B in BEHAVIOURS for a in B.state), *cls.ENGINE_STATE)
        state.check_unique(arrays)
        return arrays

    @property
    def CELL_STATE(self) -> tuple[str, ...]:  # noqa: N802 (the names of state_arrays, as the search reads them)
        return tuple(a.name for a in self.state_arrays)

    def _use_behaviours(self, behaviours: list[ChamberBehaviour]) -> None:
        """Hold these behaviours and the hooks each overrides (a hook no behaviour overrides costs nothing)."""
        self.behaviours = behaviours
        self._processing = next(b for b in behaviours if isinstance(b, Processing))

        def overriding(name: str) -> list[ChamberBehaviour]:
            return [b for b in behaviours if getattr(type(b), name) is not getattr(_Base, name)]

        self._hooks = {name: overriding(name) for name in (
            "defer_start", "on_process_start", "on_emptied", "processing", "blocked", "blocks_gets", "until_up_s",
            "pending_s", "wake_s", "on_reset",
        )}  # fmt: skip
        self._timer_behaviours = [b for b in behaviours if b.has_timers or b is self._processing]
        self._timers = sorted((phase for b in behaviours for phase in b.timers()), key=lambda p: p[0])
        self.timers_on = any(b.has_timers for b in behaviours)

    def behaviour(self, name: str) -> ChamberBehaviour | None:
        """The behaviour of that name if the recipe uses it."""
        return next((b for b in self.behaviours if b.name == name), None)

    def _seed_streams(self, seed: int) -> None:
        """Arrival jitter keeps its (seed, cell) stream; process times and faults get one stream per chamber."""
        self.seed = seed
        # Each entry an UnseededStream until it first draws, then a Generator or, after copy_cells, a SavedStream:
        # draw through variability.drawable.
        self.rngs: list = [UnseededStream(stream_key(seed, c)) for c in range(self.n)]

        def streams(purpose: int) -> list[list]:
            return [[UnseededStream(stream_key(seed, c, purpose, k)) for k in range(self.K)] for c in range(self.n)]

        self.process_rngs = streams(PROCESS_STREAM) if self.var.varies else None
        self.fault_rngs = streams(FAULT_STREAM) if self.var.fails else None

    # ------------------------------------------------------------------------------------------
    # What an engine provides
    # ------------------------------------------------------------------------------------------
    time: np.ndarray  # (N,) simulated seconds

    def heading_rad(self) -> np.ndarray:
        """(N,) turret angle."""
        raise NotImplementedError

    def _reset_engine(self, ids: np.ndarray) -> None:
        raise NotImplementedError

    def _execute(self, ids: np.ndarray, kind: np.ndarray, arg: np.ndarray, wait_s: np.ndarray, terms: dict) -> None:
        """Carry out each cell's macro action (waits last ``wait_s``), calling the transitions below."""
        raise NotImplementedError

    def _place_glass(self, ids: np.ndarray, slots: np.ndarray, k: int) -> None:
        """A new glass appears on station k (the physics engine places its body)."""

    def _park_glass(self, ids: np.ndarray, slots: np.ndarray) -> None:
        """A glass left the cell (the physics engine parks its body)."""

    def _carry_figures(self, c: int, g: int) -> dict:
        """The put's ``carried`` event fields of glass g: how far it moved on its hand since its get (None: the engine
        has no bodies) and, with the bending model, its largest sag and stress (the physics engine's)."""
        return {"max_offset_mm": None}

    # ------------------------------------------------------------------------------------------
    # Episode start
    # ------------------------------------------------------------------------------------------
    def reset(self, ids: np.ndarray | list[int] | None = None, seed: int | None = None) -> None:
        """Empty cells, robot at the loader with hand 0 in front, first glass arriving at t = 0.

        ``seed`` re-seeds every cell's arrival stream (one stream per cell, so a cell's arrivals do
        not depend on how many cells run beside it).
        """
        ids = np.arange(self.n) if ids is None else np.asarray(ids, dtype=np.int64)
        if seed is not None:
            self._seed_streams(seed)
        if len(ids) == 0:
            return
        state.reset(self, self.state_arrays, ids)
        self.station[ids] = self.loader
        self.lift_code[ids] = [self.lift_level_code[self.kin.home_level_hand(h), 0] for h in range(self.H)]
        self.counters.clear(ids)
        for c in ids:
            self.events[c] = []
        self._reset_engine(ids)
        for b in self._hooks["on_reset"]:
            b.on_reset(ids)
        self._arrivals(ids)

    def freeze_variation(self) -> None:
        """Run these cells at the mean process times with no cleaning, residency limit or fault.

        For timing motion (the bound's measurements), where a scrapped or held glass would only get
        in the way; call it before the first reset.
        """
        self.var = without_variation(self.var)
        self._use_behaviours([self._processing])
        self._seed_streams(self.seed)
        self.reset()

    # ------------------------------------------------------------------------------------------
    # The event log
    # ------------------------------------------------------------------------------------------
    def _log(
        self, c: int, event: str, slot: int = -1, chamber: int = -1, hand: int = -1, t: float | None = None, **extra
    ) -> None:
        if not self.log_events:
            return
        if event not in EVENT_KINDS:
            raise ValueError(f"event {event!r} is not declared (glasstwin.twin.events, or a chamber behaviour's events)")
        item = {
            "t": round(float(self.time[c] if t is None else t), 6),
            "event": event,
            "glass": int(self.glass_id[c, slot]) if slot >= 0 else -1,
            "chamber": self.chamber_names[chamber] if chamber >= 0 else None,
            "hand": hand if hand >= 0 else None,
        }
        item.update(extra)
        self.events[c].append(item)

    # ------------------------------------------------------------------------------------------
    # One decision step
    # ------------------------------------------------------------------------------------------
    def _new_terms(self) -> dict[str, np.ndarray]:
        return {k: np.zeros(self.n) for k in REWARD_TERMS}

    def step(self, actions: np.ndarray | list[int], ids: np.ndarray | None = None) -> StepResult:
        """Carry out one action per cell (``ids``: the cells that act; the others stay frozen).

        An action the mask forbids is a no-op of one substep with the ``invalid_action`` reward.
        """
        ids = np.arange(self.n) if ids is None else np.asarray(ids, dtype=np.int64)
        actions = np.asarray(actions, dtype=np.int64).reshape(-1)
        if actions.shape[0] != len(ids):
            raise ValueError(f"expected {len(ids)} actions, got {actions.shape[0]}")
        bad = (actions < 0) | (actions >= self.actions.n)
        if bad.any():
            self.actions.decode(int(actions[bad][0]))  # raises the clear out-of-range error
        terms = self._new_terms()
        start = self.time.copy()
        mask = self.valid_mask()
        live = ~self.fault[ids]
        ids, actions = ids[live], actions[live]
        kind, arg = self.actions.decode_many(actions)
        valid = mask[ids, actions]
        self._terms = terms  # the clock's exits (overdue, fault scrap) add their rewards to this step
        gets = valid & (kind == GET)
        self.picking[ids[gets], self.station[ids[gets]]] = True
        wait_s = np.zeros(len(ids))
        waits = (kind == WAIT) & valid
        if waits.any():
            wait_s[waits] = self.wait_s(ids[waits])
        if not valid.all():
            terms["invalid"][ids[~valid]] += self.rw.invalid_action
            kind = np.where(valid, kind, WAIT)
            arg = np.where(valid, arg, -1)
            wait_s[~valid] = self.dt
        turns = kind == ROTATE
        if turns.any():
            self.turn_to_front[ids[turns]] = rules.approach_hand(self, ids[turns], arg[turns])
        if self.log_events:
            for i, c in enumerate(ids):
                c, kd = int(c), int(kind[i])
                if not valid[i]:
                    self._log(c, "invalid_action", action=self.action_names[int(actions[i])])
                elif kd == WAIT:
                    self._log(c, "wait_start", duration_s=round(float(wait_s[i]), 6))
                elif kd == ROTATE:
                    self._log(c, "rotate_start", chamber=int(arg[i]), hand=int(self.turn_to_front[c]))
                else:
                    self._log(c, f"{KIND_NAMES[kd]}_start", chamber=int(self.station[c]), hand=int(arg[i]))
        if len(ids):
            self._execute(ids, kind, arg, wait_s, terms)
            self._process_clock(ids)
            self._arrivals(ids)
        duration = self.time - start
        terms["time"] += self.rw.time_penalty_per_s * duration
        reward = sum(terms.values())
        invalid = np.zeros(self.n, dtype=bool)
        invalid[ids[~valid]] = True
        return StepResult(duration, reward, terms, invalid, self.fault.copy())

    # ------------------------------------------------------------------------------------------
    # Queries (masks, observations and scripted policies read these)
    # ------------------------------------------------------------------------------------------
    def valid_mask(self) -> np.ndarray:
        return rules.valid_mask(self)

    def chamber_state(self) -> np.ndarray:
        return rules.chamber_state(self)

    @rules.memoised
    def remaining_process_s(self) -> np.ndarray:
        """(N, K) processing time left; a glass a fault holds counts the repair time too, a pre-heat its heating."""
        rem = self.proc_end - self.time[:, None]
        for b in self._hooks["pending_s"]:
            rem = np.where(np.isfinite(rem), rem, b.pending_s())
        return np.where(np.isfinite(rem), np.maximum(rem, 0.0), 0.0)

    @rules.memoised
    def unavailable_s(self) -> np.ndarray:
        """(N, K) time until each station is up again (the latest end of its blocks: cleaning, repair; 0 if up)."""
        until = np.zeros((self.n, self.K))
        for b in self._hooks["until_up_s"]:
            u = b.until_up_s()
            until = np.maximum(until, np.where(np.isfinite(u), u, 0.0))
        return np.maximum(until - self.time[:, None], 0.0)

    @rules.memoised
    def slack_s(self) -> np.ndarray:
        """(N, K) time a processed glass may still wait in its chamber before it is overdue (inf: no limit)."""
        residency = self.behaviour("residency")
        return residency.slack_s() if residency is not None else np.full((self.n, self.K), np.inf)

    @rules.memoised
    def busy(self) -> np.ndarray:
        """(N, K) a behaviour keeps the chamber busy with its glass though no process timer runs (held, pre-heat)."""
        out = np.zeros((self.n, self.K), dtype=bool)
        for b in self._hooks["processing"]:
            out |= b.processing()
        return out

    @rules.memoised
    def blocked(self) -> np.ndarray:
        """(N, K) the chamber takes no glass now (failed, cleaning)."""
        out = np.zeros((self.n, self.K), dtype=bool)
        for b in self._hooks["blocked"]:
            out |= b.blocked()
        return out

    @rules.memoised
    def gets_blocked(self) -> np.ndarray:
        """(N, K) the chamber's glass cannot be taken out now (failed)."""
        out = np.zeros((self.n, self.K), dtype=bool)
        for b in self._hooks["blocks_gets"]:
            out |= b.blocks_gets()
        return out

    def display_state(self) -> list[list[str]]:
        """Per cell and chamber, the display state of the first behaviour that blocks or holds it ("" if none)."""
        out = [[""] * self.K for _ in range(self.n)]
        for b in reversed(self.behaviours):
            if not b.display:
                continue
            on = np.zeros((self.n, self.K), dtype=bool)
            for part in (b.blocked(), b.processing()):
                if part is not None:
                    on |= part
            for c, k in zip(*np.nonzero(on), strict=True):
                out[c][k] = b.display
        return out

    @rules.memoised
    def time_to_arrival_s(self) -> np.ndarray:
        occupied = self.chamber_glass[:, self.loader] >= 0
        return np.where(occupied, 0.0, np.maximum(self.next_arrival - self.time, 0.0))

    def destination_step(self, c: int, g: int) -> int:
        """The route step a glass goes to next (n + 1 means the unloader)."""
        return int(self.glass_steps[c, g]) + 1

    def place_robot(self, c: int, station: int) -> None:
        """Put cell c's robot before ``station`` as if it had just turned there (to time moves from it)."""
        self.station[c] = station

    def station_heading_rad(self, station: np.ndarray, front: np.ndarray) -> np.ndarray:
        """Turret angle that puts hand ``front`` in front of ``station`` (mod 2 pi)."""
        headings = np.array([st.heading_rad for st in self.geo.stations])
        return headings[station] - np.asarray(self.geo.hand_yaw_rad)[front]

    def copy_cells(self, src: np.ndarray, dst: np.ndarray) -> None:
        """Make cells ``dst`` exact copies of cells ``src`` (state, counters, log, random streams).

        For searches over schedules. Every declared state array is copied (:mod:`glasstwin.twin.state`);
        an engine whose cells hold more than that (the physics engine's bodies) refuses.
        """
        src, dst = np.asarray(src, dtype=np.int64), np.asarray(dst, dtype=np.int64)
        state.copy(self, self.state_arrays, src, dst)
        self.counters.copy(src, dst)
        for s, d in zip(src, dst, strict=True):
            self.events[d] = list(self.events[s])
            # Both rows share one snapshot of each stream; each makes its own generator when it draws.
            self.rngs[s] = self.rngs[d] = saved(self.rngs[s])
            for streams in (self.process_rngs, self.fault_rngs):
                if streams is not None:
                    streams[s] = [saved(r) for r in streams[s]]
                    streams[d] = list(streams[s])

    def copy_into(self, c: int, other: CellModel, rows: np.ndarray) -> None:
        """Make rows ``rows`` of ``other`` (cells of the same recipe, on any engine) copies of cell ``c``.

        Every state array both declare (the cell model's, its behaviours') and the counters; an engine's own
        arrays stay as they are, and the random streams are not copied: the look-ahead
        (:mod:`glasstwin.runs.lookahead`) copies a physics cell into timed ones and draws their futures itself.
        """
        rows = np.asarray(rows, dtype=np.int64)
        mine = {a.name for a in self.state_arrays}
        shared = tuple(a for a in other.state_arrays if a.name in mine)
        src = np.full(len(rows), c, dtype=np.int64)
        state.copy(self, shared, src, rows, into=other)
        self.counters.copy(src, rows, into=other.counters)

    # ------------------------------------------------------------------------------------------
    # Accounting
    # ------------------------------------------------------------------------------------------
    def lost(self) -> np.ndarray:
        return self.counters.lost()

    def inside_count(self) -> np.ndarray:
        """Glass tracked inside each cell (on stages and hands)."""
        return (self.glass_where >= 0).sum(axis=1)

    def check_conservation(self) -> None:
        """Every glass that entered is delivered, unprocessed-at-unloader, broken, dropped or inside."""
        diff = self.counters.inside() - self.inside_count()
        if np.any(diff != 0):
            raise AssertionError(f"glass unaccounted for in cells {np.flatnonzero(diff).tolist()}: {diff.tolist()}")
