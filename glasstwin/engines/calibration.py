"""The timed engine's calibration: how long each macro action takes, measured on the physics engine.

An action's duration depends only on the motion state it starts from, which a :class:`MotionKey`
names: for a rotate the stations it turns between, the hand in front before it and after it (its
approach hand, :func:`glasstwin.twin.rules.approach_hand`) and whether a glass is on board; for a
get or a put the station, the hand, the hand in front and where the lifts stand. The
table holds, per key, the duration the physics engine measured for it while running the scripted
dispatchers and random ones on the recipe; a key no run met takes the duration the physics engine's
motion planner gives it (``planned_s``) plus the in-position lag that measured keys of its kind show
(:meth:`Calibration.durations`), and the timed engine counts each use of one. A put ends
when its glass rests on the stage: if the physics showed a glass still settling after a put, the
mean delay is added to that station's puts.

Tables are cached by the recipe's content hash under ``$GLASSTWIN_CACHE`` (default
``~/.cache/glasstwin``), so each recipe is measured once. Each dispatcher runs
``$GLASSTWIN_CALIBRATION_HOURS`` simulated hours (default 0.25): a steady cycle repeats its motions
within minutes, so a shorter calibration (the test suite uses 0.1 h) covers a deterministic cell's
scripted runs; the hours are part of the cache key.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from glasstwin.engines.physics import PhysicsCell
from glasstwin.engines.planner import actuators_of, plan_segments, set_base_target
from glasstwin.errors import GlasstwinError
from glasstwin.io import cache_root, load_or_make
from glasstwin.motion import plan_controls
from glasstwin.policies import SCRIPTED, make_random
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin import rules
from glasstwin.twin.actions import GET, PUT, ROTATE, WAIT
from glasstwin.twin.intervals import intervals
from glasstwin.twin.model import CellModel
from glasstwin.twin.variability import chamber_randomness, has_random_draws

CALIBRATION_FORMAT = "glasstwin-calibration/2"  # 2: a rotate key names the front it ends with
DEFAULT_HOURS_PER_RUN = 0.25
DEFAULT_RANDOM_SEEDS = (1, 2, 3)


@dataclass(frozen=True)
class MotionKey:
    """Flat indices of the motion states of a cell with K stations, H hands and L lift values."""

    K: int
    H: int
    L: int

    @property
    def n_rotate(self) -> int:
        return self.K * self.K * self.H * self.H * 2

    @property
    def n_lift(self) -> int:
        return self.L**self.H

    @property
    def size(self) -> int:
        return self.n_rotate + 2 * self.K * self.H * self.H * self.n_lift

    def rotate(self, src, dst, front, to_front, loaded):
        pair = np.asarray(src) * self.K + dst
        return ((pair * self.H + front) * self.H + to_front) * 2 + np.asarray(loaded, dtype=np.int64)

    def hand(self, is_put, station, hand, front, lift):
        return (
            self.n_rotate
            + (((np.asarray(is_put, dtype=np.int64) * self.K + station) * self.H + hand) * self.H + front) * self.n_lift
            + lift
        )

    def groups(self) -> tuple[np.ndarray, np.ndarray]:
        """Two groupings of every key: by station pair (a turn) or station and get-or-put (a hand's
        motion), and by kind (0 turn, 1 get, 2 put); keys of a group share their in-position lag."""
        keys = np.arange(self.size)
        rotate = keys < self.n_rotate
        pair = keys // (self.H * self.H * 2)  # src * K + dst, for a turn
        station_op = np.maximum(keys - self.n_rotate, 0) // (self.H * self.H * self.n_lift)  # is_put * K + station
        fine = np.where(rotate, pair, self.K * self.K + station_op)
        kind = np.where(rotate, 0, 1 + station_op // self.K)
        return fine, kind

    def decode(self, key: int) -> tuple[int, int, int, int, tuple[int, ...]]:
        """(kind, station-or-source, destination-or-hand, front, (loaded, front after) or lift codes) of a flat key."""
        if key < self.n_rotate:
            rest, loaded = divmod(key, 2)
            rest, to_front = divmod(rest, self.H)
            rest, front = divmod(rest, self.H)
            src, dst = divmod(rest, self.K)
            return ROTATE, src, dst, front, (loaded, to_front)
        rest, lift = divmod(key - self.n_rotate, self.n_lift)
        rest, front = divmod(rest, self.H)
        rest, hand = divmod(rest, self.H)
        is_put, station = divmod(rest, self.K)
        codes = tuple((lift // self.L**h) % self.L for h in range(self.H))
        return (PUT if is_put else GET), station, hand, front, codes


def motion_key_space(cell: CellModel) -> MotionKey:
    return MotionKey(cell.K, cell.H, len(cell.lift_values_m))


def motion_keys(
    cell: CellModel, ids: np.ndarray, kind: np.ndarray, arg: np.ndarray, to_front: np.ndarray | None = None
) -> np.ndarray:
    """The flat motion key of each cell's action (-1 for waits), from the state before it. ``to_front``: the
    fronts the rotates end with, where the step has chosen them already (else the rule chooses them here)."""
    space = motion_key_space(cell)
    ids = np.asarray(ids, dtype=np.int64)
    st, fr = cell.station[ids], cell.front[ids]
    loaded = (cell.hand_glass[ids] >= 0).any(axis=1)
    lift = (cell.lift_code[ids] * (space.L ** np.arange(cell.H))[None, :]).sum(axis=1)
    turns = kind == ROTATE
    if to_front is None:
        to_front = fr.copy()
        to_front[turns] = rules.approach_hand(cell, ids[turns], arg[turns])
    rot = space.rotate(st, np.where(turns, arg, 0), fr, np.where(turns, to_front, fr), loaded)
    hand = space.hand(kind == PUT, st, np.maximum(arg, 0), fr, lift)
    return np.where(kind == ROTATE, rot, np.where(kind == WAIT, -1, hand))


def planned_durations(scene: CompiledScene) -> np.ndarray:
    """Every key's duration as the physics engine's motion planner lays it out (no physics)."""
    cell = CellModel(scene, 1, log_events=False)
    act = actuators_of(scene)
    space = motion_key_space(cell)
    dt = cell.dt
    out = np.zeros(space.size)
    for key in range(space.size):
        kind, a, b, front, extra = space.decode(key)
        station = a
        target = np.zeros(scene.model.nu)
        set_base_target(cell, act, target, station, front)
        codes = extra if kind != ROTATE else tuple(cell.lift_level_code[h, 0] for h in range(cell.H))
        for h in range(cell.H):
            target[act.lift[h]] = cell.lift_values_m[codes[h]]
        if kind == ROTATE and (a == b or (not cell.kin.rotate_picks_hand and extra[1] != front)):
            continue  # never a motion: a rotate to where the robot stands, or to another front where no rotate picks one
        segs = plan_segments(cell, act, target.copy(), station, extra[1] if kind == ROTATE else front, kind, b)
        out[key] = len(plan_controls(target, segs, dt)) * dt  # 0: no motion, a rotate approach_hand never makes
    return out


def calibration_hours() -> float:
    """Simulated hours per dispatcher of a calibration: ``$GLASSTWIN_CALIBRATION_HOURS``, else 0.25."""
    text = os.environ.get("GLASSTWIN_CALIBRATION_HOURS")
    if text is None:
        return DEFAULT_HOURS_PER_RUN
    try:
        hours = float(text)
    except ValueError:
        hours = float("nan")
    if not hours > 0 or not np.isfinite(hours):
        raise GlasstwinError(f"GLASSTWIN_CALIBRATION_HOURS={text!r}: expected a positive number of simulated hours")
    return hours


def calibration_dispatchers(random_seeds: tuple[int, ...] = DEFAULT_RANDOM_SEEDS) -> list[str]:
    """The dispatchers a calibration runs: every scripted one, then random ones with these seeds."""
    return [*SCRIPTED, *(f"random:{s}" for s in random_seeds)]


def recipe_hash(scene: CompiledScene, hours_per_run: float | None = None) -> str:
    """Content hash of everything a table depends on: the recipe, the compiled scene, the MuJoCo version,
    how long the calibration runs (``calibration_hours()`` unless given) and which dispatchers it runs
    (a table measured before ``fetch-ahead`` existed lacks that rule's motions)."""
    h = hashlib.sha256()
    h.update(CALIBRATION_FORMAT.encode())
    h.update(mujoco.__version__.encode())
    hours = calibration_hours() if hours_per_run is None else hours_per_run
    if hours != DEFAULT_HOURS_PER_RUN:  # the default keeps the keys of tables measured before the setting existed
        h.update(f"hours={hours!r}".encode())
    h.update(("dispatchers=" + ",".join(calibration_dispatchers())).encode())
    h.update(scene.recipe.model_dump_json().encode())
    h.update(scene.xml.encode())
    return h.hexdigest()[:20]


@dataclass
class Calibration:
    """Measured durations per motion key, with the planner's where nothing was measured."""

    recipe: str
    recipe_hash: str
    measured_s: np.ndarray  # NaN where no physics run met the key
    planned_s: np.ndarray
    samples: np.ndarray
    spread_s: np.ndarray  # max - min of the measurements per key
    settle_delay_s: np.ndarray  # (K,) mean time from a put's end to its glass resting, added to puts
    physics_hours: float
    policies: list[str]

    @classmethod
    def from_planner(cls, scene: CompiledScene) -> Calibration:
        """A table with no physics measurement: every action takes its planned profile length.

        The physics engine takes a little longer (it ends a motion when the robot is in position, about
        0.12 s after the profile); searches over many generated layouts use this table to avoid a physics
        calibration per layout, and every action there is timed alike.
        """
        planned = planned_durations(scene)
        nan = np.full_like(planned, np.nan)
        K = len(scene.recipe.chambers)
        return cls(
            scene.recipe.name, recipe_hash(scene), nan, planned, np.zeros(len(planned), np.int64), nan, np.zeros(K), 0.0, []
        )

    def durations(self, space: MotionKey) -> np.ndarray:
        """Each key's duration: the measurement; where no run met the key, the planner's plus the lag of its kind.

        A physics motion ends when the robot is in position, a little after its planned profile: 0.12 s
        for a get or put and 0.14 s for a turn on the shipped layouts, the same for every key of a group.
        A key timed by the bare planner would be that much shorter than anything measured, and a
        learner on the timed engine would drift towards the hand and station orders no scripted run met
        (tests/test_engines.py). So an unmeasured key gets the median lag (measured minus planned) of the measured keys
        of its group: the same pair of stations for a turn (a turn may include a travel along a track),
        or the same station and get-or-put for a hand's motion, else the same kind; with nothing
        measured of its kind, the planner's duration alone.
        """
        measured = ~np.isnan(self.measured_s)
        reach = self.planned_s > 0
        lag = np.where(measured & reach, self.measured_s - self.planned_s, np.nan)
        fine, coarse = space.groups()
        estimate = np.zeros(space.size)
        for groups in (coarse, fine):  # the finer group, where it has a measurement, wins
            for g in np.unique(groups):
                sel = groups == g
                if np.isfinite(lag[sel]).any():
                    estimate[sel] = np.nanmedian(lag[sel])
        return np.where(measured, self.measured_s, np.where(reach, self.planned_s + estimate, self.planned_s))

    def coverage(self) -> dict:
        reach = self.planned_s > 0
        seen = ~np.isnan(self.measured_s) & reach
        return {
            "keys": int(reach.sum()),
            "measured": int(seen.sum()),
            "max_spread_s": float(np.nanmax(self.spread_s, initial=0.0)),
        }

    def to_json(self) -> str:
        nan = lambda a: [None if np.isnan(x) else float(x) for x in a]  # noqa: E731
        return json.dumps(
            {
                "format": CALIBRATION_FORMAT,
                "recipe": self.recipe,
                "recipe_hash": self.recipe_hash,
                "measured_s": nan(self.measured_s),
                "planned_s": self.planned_s.tolist(),
                "samples": self.samples.tolist(),
                "spread_s": nan(self.spread_s),
                "settle_delay_s": self.settle_delay_s.tolist(),
                "physics_hours": self.physics_hours,
                "policies": self.policies,
            }
        )

    @classmethod
    def from_json(cls, text: str) -> Calibration:
        d = json.loads(text)
        if d.get("format") != CALIBRATION_FORMAT:
            raise ValueError(f"not a {CALIBRATION_FORMAT} file")
        arr = lambda k: np.array([np.nan if x is None else x for x in d[k]], dtype=float)  # noqa: E731
        return cls(
            d["recipe"],
            d["recipe_hash"],
            arr("measured_s"),
            arr("planned_s"),
            np.array(d["samples"], dtype=np.int64),
            arr("spread_s"),
            arr("settle_delay_s"),
            float(d["physics_hours"]),
            list(d["policies"]),
        )


def _settle_delays(events: list[dict], chamber_names: list[str]) -> dict[str, list[float]]:
    """Per station, the time from each put's end to its glass coming to rest (the ``settle`` intervals)."""
    out: dict[str, list[float]] = {n: [] for n in chamber_names}
    for iv in intervals(events, end_s=0.0):
        if iv.kind == "settle" and iv.closed:
            out[iv.chamber].append(iv.end_s - iv.start_s)
    return out


def measure_calibration(
    scene: CompiledScene, hours_per_run: float | None = None, random_seeds: tuple[int, ...] = DEFAULT_RANDOM_SEEDS
) -> Calibration:
    """Run the scripted dispatchers and random ones side by side on the physics engine; time every action."""

    # A cell with random process times, faults or jitter visits other states under another stream: each
    # scripted dispatcher runs in two cells there (each cell has its own streams), to cover more of them.
    var = chamber_randomness(scene.recipe)
    hours_per_run = calibration_hours() if hours_per_run is None else hours_per_run
    random_cell = has_random_draws(var, scene.recipe.line)
    replicas = 2 if random_cell else 1
    policies = []
    for name in calibration_dispatchers(random_seeds):  # the list the cache key names
        if name in SCRIPTED:
            policies += [(name, SCRIPTED[name])] * replicas
        else:
            policies.append((name, make_random(int(name.removeprefix("random:")))))
    n = len(policies)
    cell = PhysicsCell(scene, n, nthread=0)
    cell.reset(seed=0)
    space = motion_key_space(cell)
    total = np.zeros(space.size)
    count = np.zeros(space.size, dtype=np.int64)
    lo = np.full(space.size, np.inf)
    hi = np.full(space.size, -np.inf)
    horizon = hours_per_run * 3600.0
    while True:
        ids = np.flatnonzero((cell.time < horizon) & ~cell.fault)
        if len(ids) == 0:
            break
        actions = np.array([policies[c][1](cell, int(c)) for c in ids])
        kind, arg = cell.actions.decode_many(actions)
        valid = cell.valid_mask()[ids, actions]
        keys = motion_keys(cell, ids, kind, arg)
        handled = lambda: cell.counters.broken[ids] + cell.counters.dropped[ids]  # noqa: E731, B023
        lost_before = handled()
        res = cell.step(actions, ids=ids)
        # Only actions that ran whole: valid motions in cells that did not break or drop glass or diverge on
        # the way (a glass scrapped by the cell's rules meanwhile, overdue or in a fault, does not spoil a motion).
        ok = valid & (keys >= 0) & ~res.fault[ids] & (handled() == lost_before)
        d = res.duration_s[ids]
        np.add.at(total, keys[ok], d[ok])
        np.add.at(count, keys[ok], 1)
        np.minimum.at(lo, keys[ok], d[ok])
        np.maximum.at(hi, keys[ok], d[ok])
    measured = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    spread = np.where(count > 0, hi - lo, np.nan)
    delays = np.zeros(cell.K)
    for c in range(n):
        for name, ds in _settle_delays(cell.events[c], cell.chamber_names).items():
            if ds:
                k = cell.chamber_names.index(name)
                delays[k] = max(delays[k], float(np.mean(ds)))
    return Calibration(
        recipe=scene.recipe.name,
        recipe_hash=recipe_hash(scene, hours_per_run),
        measured_s=measured,
        planned_s=planned_durations(scene),
        samples=count,
        spread_s=spread,
        settle_delay_s=delays,
        physics_hours=float(cell.time.sum() / 3600.0),
        policies=[p for p, _ in policies],
    )


def cache_dir() -> Path:
    return cache_root() / "calibration"


def load_or_measure(scene: CompiledScene, progress=None) -> Calibration:
    """The recipe's calibration from the cache, measured (and cached) the first time (:func:`glasstwin.io.load_or_make`)."""

    def measure() -> Calibration:
        if progress is not None:
            progress(f"calibrating the timed engine on the physics engine (once per recipe, cached in {cache_dir()})")
        return measure_calibration(scene)

    return load_or_make(cache_dir() / f"{recipe_hash(scene)}.json", Calibration.from_json, measure, Calibration.to_json)
