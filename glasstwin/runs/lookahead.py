"""The look-ahead dispatcher: at each decision, plans tried on copies of the cell on the timed engine, the best taken.

A plan is a first action and a scripted rule that follows it. With ``actions=rules`` (the default) the plans are
each rule's own next action, followed by that rule (choosing, at every decision, the rule whose future is best);
with ``actions=all`` they are every valid action, each followed by every rule. Where every plan starts with the
same action there is nothing to decide and nothing is simulated.

At a decision of a cell (on either engine) it copies the cell's state into rows of one
:class:`~glasstwin.engines.timed.TimedCell`, ``samples`` rows per plan. In each row it draws again what the cell
has not revealed (the process times of glass not yet started, the arrival jitter of glass not yet due, when an
up chamber fails next: :meth:`~glasstwin.twin.chambers.base.ChamberBehaviour.redraw_hidden`) from a stream of
its own; the rows of one sample share their streams over the plans (common random numbers: two plans are
compared on the same future). Each row runs its plan for ``horizon_s`` of simulated time (by default as long as
the ceiling's cycle takes for 20 glasses). A plan's value is the
mean over its samples of the recipe's rewards for the glass that left the cell (deliveries and losses at their
reward, ``rewards``), each discounted by exp(-t / (2 horizon_s)) at the time t it was earned, plus the delivery
reward times the route progress of the glass still inside at the end (the estimate of what follows), less
``loss_cost`` delivery rewards for each glass the future lost (0 by default: the recipe's rewards alone). The time
penalty is left out: every row spends the same horizon. Ties go to the first rule's plan.

On a deterministic cell whose best schedule repeats (the schedule search, ``glasstwin bound --search-s``), the
default rules take in that schedule too, as the rule ``cycle`` (:mod:`glasstwin.runs.cycle_plan`): a schedule no
rule runs, which the plans "an action, then a rule" cannot find. Where the cell is in a state of that schedule it
takes the schedule's action without looking ahead (the rest of the best schedule is the best plan from a state on
it: a look-ahead that weighed it against the rules over its horizon left it for swap's earlier deliveries and
delivered less than either, on ``layouts/examples/robot_bound.yaml``); elsewhere (a physics cell whose
durations took it off the schedule) it looks ahead with the cycle as one more plan, and falls back into it where a future does.

What it sees is what the rules and the observation see (a chamber's remaining process time, a repair's end,
the next arrival); what it draws again is what no rule is told. On a cell without random draws one sample is
exact, so ``samples`` is then 1. On the physics engine the futures run on the timed engine, calibrated on the
physics (a recipe without a cached calibration measures one once).

Named ``lookahead`` or ``lookahead:rules=best,actions=rules,samples=4,horizon_s=1200,loss_cost=1`` wherever a policy is
(``run``, ``eval --also``, ``sweep``, ``timetable``; ``runs/simulate.py: named_policy`` resolves the names);
docs/lookahead.md. It runs the timed engine and reads the ceiling, so it sits with the runs, above the engines and
the metrics, not with the scripted policies.
"""

from __future__ import annotations

import time as wallclock
from dataclasses import dataclass, fields

import numpy as np

from glasstwin.engines.calibration import Calibration, load_or_measure
from glasstwin.engines.timed import TimedCell
from glasstwin.errors import GlasstwinError
from glasstwin.metrics.bound import ceiling
from glasstwin.policies.scripted import SCRIPTED, same_rule_as, scripted_for
from glasstwin.runs.cycle_plan import NAME as CYCLE
from glasstwin.runs.cycle_plan import POLICY as CYCLE_POLICY
from glasstwin.runs.cycle_plan import SearchedCycle
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin.events import REWARD_TERMS
from glasstwin.twin.model import CellModel
from glasstwin.twin.variability import FAULT_STREAM, PROCESS_STREAM, has_random_draws

NAME = "lookahead"
# Rewards are discounted in simulated time with a time constant of horizon_s / DISCOUNT_HORIZONS: a future in which
# every delivery comes a few seconds later is worth less, though it delivers as many glasses within the horizon
# (undiscounted, a detour of a rotate scores the same as the best move whenever the rule makes up for it).
DISCOUNT_HORIZONS = 0.5
# Without horizon_s a future runs as long as the ceiling's cycle takes for this many glasses (glasstwin bound): long
# enough to see a cleaning or a fault come and go, so the horizon scales with the cell. Measured on the timed engine
# (docs/lookahead.md): on cleaning 300 s and 600 s horizons take worse plans than fetch-ahead alone, 1200 s better.
HORIZON_GLASS = 20.0
# Where plans tie, the first rule's plan is taken: with "best" or "all", the rules in this order (the best first, as measured
# across the shipped layouts in docs/benchmarks.md).
# The searched cycle comes first: where it ties a rule, the cell stays on the best schedule found.
TIE_ORDER = (CYCLE, "fetch-ahead", "swap", "least-slack", "backward", "fab-rule")


@dataclass(frozen=True)
class LookAheadSettings:
    """What the look-ahead tries: the rules it follows after the first action, which first actions, how many
    futures, how far."""

    rules: str = "best"  # rules joined by "+" (and "cycle", the searched best cycle), "best" or "all" (rule_names)
    actions: str = "rules"  # "rules": each rule's own next action; "all": every valid action, each then every rule
    samples: int = 4  # futures drawn per plan (1 on a cell without random draws)
    horizon_s: float | None = None  # simulated seconds each future runs; None: HORIZON_GLASS at the cell's ceiling
    # What each glass lost in a future costs beside its recipe reward, in deliveries' rewards: 1 weighs a glass
    # scrapped as a glass delivered, for a fab where losing glass is worse than the throughput it buys.
    loss_cost: float = 0.0

    def spec(self) -> str:
        horizon = "" if self.horizon_s is None else f",horizon_s={self.horizon_s:g}"
        loss = "" if not self.loss_cost else f",loss_cost={self.loss_cost:g}"
        return f"{NAME}:rules={self.rules},actions={self.actions},samples={self.samples}{horizon}{loss}"


def in_tie_order(names: list[str]) -> list[str]:
    """``names`` in :data:`TIE_ORDER` (a rule it does not list last)."""
    return sorted(names, key=lambda r: TIE_ORDER.index(r) if r in TIE_ORDER else len(TIE_ORDER))


def rule_names(rules: str, arms: int) -> list[str]:
    """The scripted rules named by ``rules``: ``all`` (every rule that differs on ``arms`` hands), ``best`` (the
    same without the fab's one-glass rule, and without the one-hand sequence on two hands: they are never the
    best rule of a shipped layout, docs/benchmarks.md; the look-ahead adds the recipe's measured best,
    :func:`with_measured_best`, and on a deterministic cell the searched best cycle, :func:`cycle_for`) or names
    joined by "+" (``cycle`` among them); in :data:`TIE_ORDER`."""
    if rules not in ("all", "best"):
        return rules.split("+")
    names = scripted_for(arms)
    if rules == "best":
        names = [r for r in names if r != "fab-rule" and not (arms >= 2 and r == "backward")]
    return in_tie_order(names)


def measured(scene: CompiledScene, calibration: Calibration):
    """The recipe's best rule and searched cycle at ``calibration`` (:func:`~glasstwin.runs.best_rule.measure`: each
    rule over two seeds of an hour of the timed engine, the warm start's ``best`` teacher), once per process."""
    from glasstwin.runs.best_rule import measure  # best_rule runs policies through simulate, which imports this

    return measure(scene, calibration=calibration)


def cycle_for(scene: CompiledScene, calibration: Calibration) -> SearchedCycle:
    """The searched best cycle of the recipe at ``calibration``, falling back on the measured best rule
    (:mod:`glasstwin.runs.cycle_plan`); a clear error with the reason where there is none."""
    found = measured(scene, calibration)
    if found.cycle is None:
        raise GlasstwinError(found.no_cycle, scene.recipe.name)
    return found.cycle


def with_measured_best(names: list[str], scene: CompiledScene, calibration: Calibration) -> list[str]:
    """``names`` and the rule that does best on the recipe over an hour of the timed engine
    (:func:`measured`, as the warm start's ``best`` teacher is picked), in :data:`TIE_ORDER`: a
    cell a user writes may be one where a rule the ``best`` set leaves out is ahead (fab-rule on
    ``layouts/examples/robot_bound.yaml``, by 7 %), and a look-ahead that never follows it stays below it."""
    best = measured(scene, calibration).best_rule
    return in_tie_order(names if best in names else [*names, best])


def is_lookahead(spec: str) -> bool:
    return spec == NAME or spec.startswith(NAME + ":")


def parse_spec(spec: str, field: str = "--policy") -> LookAheadSettings:
    """``lookahead`` or ``lookahead:key=value,...`` (keys: the fields of :class:`LookAheadSettings`) as settings; a
    clear error naming ``field`` (where the spec was given) and the key otherwise."""
    if not is_lookahead(spec):
        raise GlasstwinError(f"{field}: '{spec}' is not a look-ahead policy")
    values: dict[str, object] = {}
    known = [f.name for f in fields(LookAheadSettings)]
    for part in filter(None, spec[len(NAME) + 1 :].split(",")):
        key, sep, value = part.partition("=")
        key = key.strip()
        if not sep or key not in known:
            raise GlasstwinError(
                f"{field} {spec}: '{part}' is not key=value with a key of: {', '.join(known)} "
                "(for example lookahead:rules=swap+least-slack,samples=8,horizon_s=300)"
            )
        try:
            values[key] = {"rules": str, "actions": str, "samples": int, "horizon_s": float, "loss_cost": float}[key](
                value.strip()
            )
        except ValueError:
            raise GlasstwinError(f"{field} {spec}: {key} must be a number, got '{value}'") from None
    settings = LookAheadSettings(**values)
    bad = [r for r in rule_names(settings.rules, 2) if r not in SCRIPTED and r != CYCLE]
    if bad:
        raise GlasstwinError(
            f"{field} {spec}: '{'+'.join(bad)}' is not a scripted rule; give 'best', 'all' or rules joined by '+' of: "
            f"{', '.join(SCRIPTED)}, {CYCLE} (the searched best cycle)"
        )
    if settings.actions not in ("rules", "all"):
        raise GlasstwinError(f"{field} {spec}: actions must be 'rules' or 'all', got '{settings.actions}'")
    if settings.samples < 1:
        raise GlasstwinError(f"{field} {spec}: samples must be at least 1, got {settings.samples}")
    if settings.horizon_s is not None and not settings.horizon_s > 0:
        raise GlasstwinError(f"{field} {spec}: horizon_s must be above 0, got {settings.horizon_s:g}")
    if not settings.loss_cost >= 0:
        raise GlasstwinError(f"{field} {spec}: loss_cost must be 0 or more, got {settings.loss_cost:g}")
    return settings


class LookAhead:
    """``policy(cell, c) -> action``: the look-ahead over the timed engine (see the module docstring)."""

    def __init__(self, settings: LookAheadSettings, seed: int = 0) -> None:
        self.settings = settings
        self.seed = seed
        self.decisions = 0  # decisions it looked ahead for
        self.on_cycle = 0  # decisions taken from the searched best cycle (rules "best" or "cycle" on a deterministic cell)
        self.rollout_steps = 0  # timed-engine steps (all rows together) those took
        self.wall_s = 0.0  # wall time of those decisions
        self._sim = None
        self._scene = None

    def prepare(self, cell: CellModel):
        """The rules it follows and the timed cells the futures run in, made once per recipe."""
        if self._sim is None or self._scene is not cell.scene:
            calibration = getattr(cell, "calibration", None) or load_or_measure(cell.scene)
            named = rule_names(self.settings.rules, cell.H)
            self.cycle = None
            if self.settings.rules == "best":
                named = with_measured_best(named, cell.scene, calibration)
                found = measured(cell.scene, calibration)
                if found.best == CYCLE_POLICY:  # a cycle that delivers more than every rule (none on a random cell)
                    self.cycle = found.cycle
                    named = [CYCLE, *named]
            elif CYCLE in named:
                self.cycle = cycle_for(cell.scene, calibration)  # a clear error where there is none
            # A rule that runs another's steps on this cell (same_rule_as) would only repeat its futures.
            self.rule_names = [r for r in named if same_rule_as(r, cell) not in named]
            self.rules = [self.cycle if r == CYCLE else SCRIPTED[r] for r in self.rule_names]
            self.samples = self.settings.samples if has_random_draws(cell.var, cell.recipe.line) else 1
            plans = len(self.rules) * (cell.actions.n if self.settings.actions == "all" else 1)
            self._sim = TimedCell(cell.scene, plans * self.samples, calibration, log_events=False)
            self._scene = cell.scene
            self._progress_value = cell.rw.delivered / (cell.n_steps + 1)
            self.horizon_s = self.settings.horizon_s
            if self.horizon_s is None:
                self.horizon_s = HORIZON_GLASS * ceiling(cell.scene)["cycle_time_s"]
        return self._sim

    def _draw_futures(self, sim, rows: np.ndarray, sample: np.ndarray) -> None:
        """Give each row the fresh streams of its sample (shared by the rows of one sample) and redraw what is hidden."""
        base = (self.seed, self.decisions)
        for r, s in zip(rows.tolist(), sample.tolist(), strict=True):
            sim.rngs[r] = np.random.default_rng((*base, s, 0))
            for purpose, streams in ((PROCESS_STREAM, sim.process_rngs), (FAULT_STREAM, sim.fault_rngs)):
                if streams is not None:
                    streams[r] = [np.random.default_rng((*base, s, purpose, k)) for k in range(sim.K)]
        for b in sim.behaviours:
            b.redraw_hidden(rows)

    def values(self, cell: CellModel, c: int, first: np.ndarray, follow: np.ndarray) -> np.ndarray:
        """The mean value over the sampled futures of each plan: action ``first[i]``, then rule ``follow[i]``."""
        sim = self.prepare(cell)
        S = self.samples
        n = len(first) * S
        rows = np.arange(n)
        rule_of_row = np.repeat(follow, S)
        cell.copy_into(c, sim, rows)
        self._draw_futures(sim, rows, rows % S)
        t0 = float(cell.time[c])
        end_s = t0 + self.horizon_s
        tau_s = self.horizon_s / DISCOUNT_HORIZONS
        lost_before = sim.counters.lost()[rows].copy()
        res = sim.step(np.repeat(first, S), ids=rows)
        gained = self._earned(res, rows) * np.exp(-(sim.time[rows] - t0) / tau_s)
        steps = 1
        while True:
            active = rows[(sim.time[rows] < end_s) & ~sim.fault[rows]]
            if len(active) == 0:
                break
            sim.memo = {}  # the rules' decisions read the state, not change it: each question answered once
            try:
                actions = np.array([self.rules[rule_of_row[r]](sim, int(r)) for r in active], dtype=np.int64)
            finally:
                sim.memo = None
            res = sim.step(actions, ids=active)
            gained += self._earned(res, rows) * np.exp(-(sim.time[rows] - t0) / tau_s)
            steps += 1
        self.rollout_steps += steps
        inside = sim.glass_where[rows] >= 0
        progress = np.where(inside, sim.glass_steps[rows], 0).sum(axis=1)
        value = gained + self._progress_value * progress * np.exp(-(sim.time[rows] - t0) / tau_s)
        if self.settings.loss_cost:
            value -= self.settings.loss_cost * cell.rw.delivered * (sim.counters.lost()[rows] - lost_before)
        return value.reshape(len(first), S).mean(axis=1)

    @staticmethod
    def _earned(res, rows: np.ndarray) -> np.ndarray:
        """Rewards a step earned in ``rows`` (the exits': deliveries, losses; invalid actions), the time penalty left out."""
        return sum(res.terms[t][rows] for t in REWARD_TERMS if t != "time")

    def plans(self, cell: CellModel, c: int) -> tuple[np.ndarray, np.ndarray]:
        """(first action, rule followed) of each plan tried: each rule's own action, or every valid action per rule."""
        self.prepare(cell)
        own = np.array([rule(cell, c) for rule in self.rules], dtype=np.int64)
        if self.settings.actions == "rules":
            return own, np.arange(len(self.rules))
        valid = np.flatnonzero(cell.valid_mask()[c])
        valid = np.concatenate([[own[0]], valid[valid != own[0]]])  # the first rule's own plan first: it wins a tie
        return np.tile(valid, len(self.rules)), np.repeat(np.arange(len(self.rules)), len(valid))

    def __call__(self, cell: CellModel, c: int) -> int:
        self.prepare(cell)
        if self.cycle is not None:
            on_cycle = self.cycle.lookup(cell, c)
            if on_cycle is not None:
                self.on_cycle += 1
                return on_cycle  # on the searched best schedule: the rest of it is the best plan from here
        first, follow = self.plans(cell, c)
        if len(set(first.tolist())) == 1:
            return int(first[0])  # every plan starts with this action: only the first action is decided now
        t0 = wallclock.perf_counter()
        value = self.values(cell, c, first, follow)
        self.decisions += 1
        self.wall_s += wallclock.perf_counter() - t0
        return int(first[int(np.argmax(value))])  # a tie goes to the first rule's own plan

    def cost(self) -> dict:
        """What its decisions cost: wall ms per decision and timed-engine steps per decision."""
        d = max(self.decisions, 1)
        return {
            "decisions": self.decisions,
            "on_cycle": self.on_cycle,
            "ms_per_decision": 1000.0 * self.wall_s / d,
            "steps_per_decision": self.rollout_steps / d,
        }
