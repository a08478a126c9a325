"""Running a policy in the twin for a span of simulated time, and summarising it against the bound.

A policy is named by a string: a scripted dispatcher (``fab-rule``, ``backward``, ``swap``, ``fetch-ahead``, ``least-slack``,
``random``) or a brain file (``runs/NAME/brain.onnx``, or its run folder), run through
onnxruntime. :func:`run_spec` runs either in one cell, with the same hooks for progress and for
a Rerun recording.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from glasstwin.engines import make_cell
from glasstwin.errors import GlasstwinError
from glasstwin.metrics.bound import realised_ceiling
from glasstwin.metrics.kpis import (
    against_bound,
    against_hindsight,
    fraction_of_bound,
    kpis_from_events,
    steady_availability,
    steady_process_s,
)
from glasstwin.metrics.seed_bound import most_by_draws
from glasstwin.policies import POLICY_NAMES, Policy, get_policy
from glasstwin.runs.lookahead import LookAhead, is_lookahead, parse_spec
from glasstwin.runs.rollout import StepHook, rollout, scripted
from glasstwin.runs.warnings import recipe_warnings
from glasstwin.scene.compiler import CompiledScene
from glasstwin.twin.model import CellModel
from glasstwin.twin.variability import chamber_randomness


def run_policy(
    scene: CompiledScene,
    policy: Policy,
    hours: float,
    seed: int = 0,
    skip_idle: bool = True,
    progress: Callable[[float], None] | None = None,
    max_decisions: int | None = None,
    on_step: StepHook | None = None,
    cell: CellModel | None = None,
    engine: str = "physics",
) -> dict:
    """Run one cell for ``hours`` of simulated time; return its KPIs, event log and decision count."""
    if cell is None:
        cell = make_cell(scene, 1, engine=engine, nthread=1, skip_idle=skip_idle)
        cell.reset(seed=seed)
    setup_s = 0.0
    prepare = getattr(policy, "prepare", None)  # work done once per cell (the look-ahead's), kept out of the per-decision cost
    if prepare is not None:
        t0 = time.perf_counter()
        prepare(cell)
        setup_s = time.perf_counter() - t0
    spent_s = [0.0]

    def timed_policy(cell: CellModel, c: int) -> int:
        t0 = time.perf_counter()
        action = policy(cell, c)
        spent_s[0] += time.perf_counter() - t0
        return action

    decisions = rollout(cell, scripted(timed_policy), hours, on_step=on_step, progress=progress, max_decisions=max_decisions)
    k = kpis_from_events(cell.events[0], float(cell.time[0]), cell.chamber_names, cell.H)
    k["decisions"] = decisions
    k["dispatch_ms_per_decision"] = 1000.0 * spent_s[0] / max(decisions, 1)  # wall time, this machine
    k["dispatch_setup_s"] = setup_s
    k["fault"] = bool(cell.fault[0])
    k["engine"] = cell.engine
    return {"kpis": k, "events": cell.events[0], "cell": cell}


def named_policy(spec: str, seed: int | None = None, field: str = "--policy") -> Policy:
    """A dispatcher by name: a scripted rule, ``random``, or the look-ahead (``lookahead[:key=value,...]``,
    :mod:`glasstwin.runs.lookahead`); a clear error naming the choices (and ``field``, for a look-ahead spec)
    otherwise."""
    if is_lookahead(spec):
        return LookAhead(parse_spec(spec, field), seed or 0)
    return get_policy(spec, seed, field)


def is_brain_spec(spec: str) -> bool:
    if spec in POLICY_NAMES or is_lookahead(spec):
        return False
    return spec.endswith((".onnx", ".json")) or Path(spec).is_dir()


ChoiceHook = Callable[[CellModel, int, int, np.ndarray], None]


def brain_policy(scene: CompiledScene, spec: str, on_choice: ChoiceHook | None = None) -> tuple[Policy, list[str], str]:
    """A loaded brain as a ``policy(cell, c)``; also its warnings and its observation set.

    ``on_choice(cell, c, action, probabilities)`` is called at each decision, before it is carried out
    (the recording logs what the brain chose and how sure it was).
    """
    from glasstwin.policies.brain import load_brain
    from glasstwin.twin.observations import observation_size, observe

    brain = load_brain(spec)
    probe = CellModel(scene, 1, log_events=False)
    warnings = brain.check(scene.recipe, observation_size(probe, brain.observation), probe.actions.n)

    def policy(cell: CellModel, c: int) -> int:
        mask = cell.valid_mask()
        obs = observe(cell, brain.observation, mask)
        action, probabilities = brain.decide(obs[c : c + 1], mask[c : c + 1])
        if on_choice is not None:
            on_choice(cell, c, int(action[0]), probabilities[0])
        return int(action[0])

    return policy, warnings, brain.observation


def resolve_policy(
    scene: CompiledScene, spec: str, seed: int = 0, on_choice: ChoiceHook | None = None
) -> tuple[Policy, list[str]]:
    """A scripted policy by name or a brain by path; warnings (e.g. a brain trained on another recipe)."""
    if is_brain_spec(spec):
        policy, warnings, _ = brain_policy(scene, spec, on_choice)
        return policy, warnings
    return named_policy(spec, seed), []


def run_spec(
    scene: CompiledScene,
    spec: str,
    hours: float,
    seed: int = 0,
    progress: Callable[[float], None] | None = None,
    recorder=None,
    engine: str = "physics",
) -> dict:
    """Run a named policy or a brain in one cell; optionally record it (a :class:`RerunRecorder`)."""
    policy, warnings = resolve_policy(scene, spec, seed, recorder.on_choice if recorder is not None else None)
    cell = make_cell(scene, 1, engine=engine, nthread=1)
    cell.reset(seed=seed)
    hook = None
    if recorder is not None:
        recorder.attach(cell)
        hook = lambda cell, res: recorder.on_step(cell, float(res.reward[0]))  # noqa: E731
    res = run_policy(scene, policy, hours, seed=seed, progress=progress, on_step=hook, cell=cell)
    res["warnings"] = warnings + recipe_warnings(scene.recipe, scene.geometry)
    return res


def policy_kpis(
    scene: CompiledScene,
    spec: str,
    hours: float,
    seed: int,
    bound: dict,
    engine: str = "physics",
    progress: Callable[[float], None] | None = None,
    rrd: Path | None = None,
    hindsight: dict | None = None,
) -> dict:
    """One run of a policy or brain and its KPIs against the bound: a row of ``glasstwin run`` and ``eval``.

    The KPIs carry ``policy``, ``recipe``, ``seed`` and ``warnings``; with ``rrd``, the run is recorded to that
    Rerun file (and ``rrd`` is in the KPIs); with ``hindsight`` (the seed's hindsight optimum), the run is held
    to it too (``metrics/kpis.py: against_hindsight``).
    """
    recorder = None
    if rrd is not None:
        from glasstwin.review.recorder import RerunRecorder, check_recordable

        check_recordable(engine)
        try:
            name = Path(spec).name if Path(spec).exists() else spec
            recorder = RerunRecorder(rrd, scene, name, seed=seed, bound_per_h=bound["bound_per_h"])
        except OSError as exc:
            raise GlasstwinError(f"--rrd: cannot write {rrd}: {exc}") from None
    res = run_spec(scene, spec, hours, seed=seed, progress=progress, recorder=recorder, engine=engine)
    k = against_realised_bound(against_bound(res["kpis"], bound), scene, bound, res["events"], float(res["cell"].time[0]))
    against_draws_bound(k, scene, bound, seed, float(res["cell"].time[0]))
    k.update(policy=spec, recipe=scene.recipe.name, seed=seed, warnings=res["warnings"])
    k["above_bound_why"] = above_bound_why(k, scene)
    if hindsight is not None:
        against_hindsight(k, hindsight, res["events"])
    if recorder is not None:
        from glasstwin.review.recorder import recording_summary

        recorder.close(recording_summary(scene, spec, res["cell"], k, bound["bound_per_h"]))
        k["rrd"] = str(rrd)
    return k


def against_realised_bound(kpis: dict, scene: CompiledScene, bound: dict, events: list[dict], sim_s: float) -> dict:
    """Where chambers fail or their process times vary: the run's own ceiling (its faults' real up time, the mean
    of its process times' real draws) and the fraction of it.

    ``realised_bound_per_h`` and ``fraction_of_realised_bound`` (``metrics/bound.py: realised_ceiling``,
    over the window the throughput counts); absent on a recipe without either, where they would equal the
    ceiling. In place; also returned.
    """
    var = chamber_randomness(scene.recipe)
    if not (var.fails or var.varies):
        return kpis
    up = steady_availability(events, sim_s, [c.name for c in scene.recipe.chambers])
    top = realised_ceiling(scene, up, bound.get("motion_floor"), steady_process_s(events, sim_s))
    kpis.update(
        realised_bound_per_h=top["per_h"], fraction_of_realised_bound=fraction_of_bound(kpis["throughput_per_h"], top["per_h"])
    )
    return kpis


def against_draws_bound(kpis: dict, scene: CompiledScene, bound: dict, seed: int, sim_s: float) -> dict:
    """The most any schedule delivers in this run's time on its seed, counted from the seed's own draws
    (``draws_most_delivered``, ``metrics/seed_bound.py``: a bound for every schedule, the hindsight optimum over the
    run included), and the run's deliveries as a fraction of it (``fraction_of_draws_bound``). In place; also
    returned."""
    most = most_by_draws(scene, seed, sim_s, bound.get("motion_floor"))["most_delivered"]
    kpis.update(draws_most_delivered=most, fraction_of_draws_bound=kpis["delivered"] / most if most else 0.0)
    return kpis


def above_bound_why(kpis: dict, scene: CompiledScene) -> str | None:
    """Why a run's fraction of the ceiling passes 1 (None where it does not): the ceiling is an expected value
    where the recipe draws faults, process times or arrivals, and one run's draws can be kinder than the mean;
    on a recipe without draws it holds for every run, and passing it is a bug."""
    if not kpis.get("fraction_of_bound", 0.0) > 1.0 + 1e-9:
        return None
    own = kpis.get("fraction_of_realised_bound")
    if own is not None and own <= 1.0 + 1e-9:
        return (
            "the ceiling counts each chamber's expected up time and process times; this run's draws were kinder: "
            f"{100 * own:.1f} % of the ceiling of its own faults and process times"
        )
    var, r = chamber_randomness(scene.recipe), scene.recipe
    if var.varies or var.cleans or var.fails or r.line.input_jitter_s > 0:
        return "the ceiling is an expected value over this recipe's random draws; this run's draws were kinder than the mean"
    return "a ceiling that holds for every run was passed: a bug in the twin or the ceiling (please report it)"


def policy_kpis_in_worker(
    recipe_path: str,
    spec: str,
    hours: float,
    seed: int,
    bound: dict,
    engine: str,
    rrd: Path | None = None,
    hindsight: dict | None = None,
) -> dict:
    """:func:`policy_kpis` in a worker process (``glasstwin eval --workers``): the recipe, already checked by the
    parent, is compiled again here; the bound is the parent's, so every row is measured against the same one."""
    from glasstwin.scene.compiler import compile_recipe
    from glasstwin.scene.loading import load_recipe

    return policy_kpis(compile_recipe(load_recipe(recipe_path)), spec, hours, seed, bound, engine, rrd=rrd, hindsight=hindsight)
