"""Commands that run the cell and report its KPIs: ``run`` (one policy) and ``eval`` (a brain beside the heuristics).

The figures, their aggregation over seeds and the shape of ``eval --json`` come from the library
(:func:`glasstwin.runs.simulate.policy_kpis`, :func:`glasstwin.runs.evaluate.evaluate`); which KPIs a
table shows, with what label and format, from the KPI registry (:mod:`glasstwin.metrics.registry`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from glasstwin.cli.common import (
    EngineOpt,
    JsonOpt,
    PolicyOpt,
    RecipeArg,
    RrdOpt,
    SeedOpt,
    check_also,
    check_engine_option,
    compile_scene,
    emit_json,
    err,
    out,
    progress,
    warn_once,
)
from glasstwin.errors import GlasstwinError
from glasstwin.metrics.registry import KPIS, kpis_for, pair_heading
from glasstwin.twin.chambers import BEHAVIOURS


def run(
    recipe: RecipeArg,
    policy: PolicyOpt = "swap",
    hours: Annotated[float, typer.Option(help="Simulated hours to run.", min=0.001)] = 1.0,
    seed: SeedOpt = 0,
    rrd: RrdOpt = None,
    engine: EngineOpt = "physics",
    json_out: JsonOpt = False,
) -> None:
    """Run the cell under a scripted policy or a brain and print its KPIs against the bound."""
    from glasstwin.metrics.bound import compute_bound

    scene = compile_scene(recipe)
    engine = check_engine_option(engine, scene, json_out)
    b = compute_bound(scene, engine=engine)
    k = _with_progress(scene, policy, hours, seed, rrd, json_out, b, engine)
    warn_once(k)
    k["motion"] = b["motion"]
    if json_out:
        emit_json(k)
        return
    print_kpis(k)
    if rrd is not None:
        out.print(f"wrote {rrd} (open it with: rerun {rrd})")


def _with_progress(
    scene,
    policy: str,
    hours: float,
    seed: int,
    rrd: Path | None,
    json_out: bool,
    bound: dict,
    engine: str,
    hindsight: dict | None = None,
) -> dict:
    """One run of a policy or brain with a progress bar (:func:`~glasstwin.runs.simulate.policy_kpis`)."""
    from glasstwin.runs.simulate import policy_kpis

    horizon = hours * 3600.0
    with progress(json_out) as prog:
        task = prog.add_task(f"{scene.recipe.name} / {Path(policy).name}", total=horizon)
        k = policy_kpis(scene, policy, hours, seed, bound, engine, lambda t: prog.update(task, completed=t), rrd, hindsight)
        prog.update(task, completed=horizon)
    return k


def print_kpis(k: dict) -> None:
    """The single-run table: each KPI of the ``run`` view that the run has, then each chamber's utilisation."""
    table = Table(title=f"{k['recipe']} / {k['policy']}: {k['sim_hours']:.2f} simulated h on the {k['engine']} engine")
    table.add_column("KPI")
    table.add_column("value", justify="right")
    for kpi in kpis_for("run"):
        if kpi.name not in k or (kpi.hide_zero and not k[kpi.name]):  # e.g. the ceiling of the run's own faults
            continue
        if kpi.pair:
            a, b = k[kpi.name], k[kpi.pair]
            value = "-" if a is None or b is None else f"{kpi.format(a)} / {KPIS[kpi.pair].format(b)}"
            table.add_row(pair_heading(kpi), value)
            continue
        value = kpi.format(k[kpi.name])
        if kpi.note and kpi.unit not in ("", "%"):  # the heading carries the note, so the value carries the unit
            value += f" {kpi.unit}"
        table.add_row(kpi.heading, value)
        if kpi.name == "fraction_of_bound" and k.get("above_bound_why"):
            table.add_row("why above 100 %", k["above_bound_why"])
    # Each chamber: processing, up, and the time each chamber behaviour took (its timed KPIs, labelled as shown).
    timed = [(key, B.shown.get(kind, (kind,))[0]) for B in BEHAVIOURS for key, kind in B.timed_kpis]
    for name, u in k["chamber_utilisation"].items():
        up = k["chamber_availability"][name]
        extra = [f"up {100 * up:.1f} %"] if up < 1 else []
        extra += [f"{label} {100 * k[key][name]:.1f} %" for key, label in timed if k.get(key, {}).get(name, 0) > 0]
        if u > 0 or extra:
            table.add_row(f"utilisation {name}", f"{100 * u:.1f} %" + (f" ({', '.join(extra)})" if extra else ""))
    out.print(table)
    if k.get("fault"):
        err.print("[red]the simulation diverged; see the divergence event in the log[/red]")


def eval_(
    recipe: RecipeArg,
    policy: Annotated[Path, typer.Option(help="The brain: runs/NAME/brain.onnx, or the run folder.")],
    hours: Annotated[float, typer.Option(help="Simulated hours per policy.", min=0.001)] = 1.0,
    baselines: Annotated[bool, typer.Option(help="Also run the scripted heuristics for comparison.")] = True,
    also: Annotated[
        list[str] | None,
        typer.Option(
            "--also",
            help="Another policy to run beside them (repeat it): lookahead, "
            "lookahead:rules=best,actions=rules,samples=4,horizon_s=1200 (docs/lookahead.md), or another brain.",
        ),
    ] = None,
    seed: SeedOpt = 0,
    seeds: Annotated[
        int,
        typer.Option(
            help="Seeds per policy (seed, seed+1, ...): figures are means with a 95 % interval (Student's t); "
            "they differ with line.input_jitter_s > 0 or a sampling brain.",
            min=1,
        ),
    ] = 1,
    rrd: RrdOpt = None,
    engine: EngineOpt = "physics",
    hindsight_s: Annotated[
        float,
        typer.Option(
            "--hindsight-s",
            min=0,
            help="With --engine timed: search each seed's best schedule over its first S simulated seconds with the "
            "seed's draws known in advance, and hold every policy to it (the column 'of hindsight'; docs/bound.md). "
            "0: none.",
        ),
    ] = 0.0,
    workers: Annotated[
        int,
        typer.Option(
            help="Processes to share the (policy, seed) runs; the figures are the same as with 1. "
            "Each compiles the scene again, so use it for runs of minutes (hours of physics).",
            min=1,
        ),
    ] = 1,
    json_out: JsonOpt = False,
) -> None:
    """Run a trained brain in the twin (onnxruntime, no torch) beside the scripted heuristics and the bound."""
    from glasstwin.metrics.bound import compute_bound
    from glasstwin.runs.evaluate import eval_policies, evaluate

    extra = check_also(also, str(recipe))
    if hindsight_s > 0 and engine != "timed":
        raise GlasstwinError("--hindsight-s needs --engine timed: the hindsight optimum is the timed engine's", str(recipe))
    if hindsight_s > 0 and hindsight_s > hours * 3600.0 + 1e-9:
        raise GlasstwinError(f"--hindsight-s {hindsight_s:g} is longer than the runs (--hours {hours:g})", str(recipe))
    scene = compile_scene(recipe)
    engine = check_engine_option(engine, scene, json_out)
    b = compute_bound(scene, engine=engine)
    args = dict(seed=seed, seeds=seeds, baselines=baselines, engine=engine, bound=b, rrd=rrd, also=extra)
    if hindsight_s > 0:
        from glasstwin.runs.evaluate import seed_optima

        with progress(json_out, "seeds") as prog:
            task = prog.add_task(f"{scene.recipe.name}: each seed's hindsight optimum over {hindsight_s:g} s", total=seeds)
            seeds_run = [seed + i for i in range(seeds)]
            args["optima"] = seed_optima(scene, seeds_run, hindsight_s, lambda s: prog.advance(task))
    n_runs = len(eval_policies(scene, str(policy), baselines, extra)) * seeds
    if workers > 1 and n_runs > 1:
        if rrd is not None:
            from glasstwin.review.recorder import check_recordable

            check_recordable(engine)  # before any worker starts
        with progress(json_out, "runs") as prog:
            title = f"{scene.recipe.name}: {n_runs} runs of {hours:g} h on {min(workers, n_runs)} processes"
            task = prog.add_task(title, total=n_runs)

            def done(k: dict) -> None:
                warn_once(k)
                prog.advance(task)

            result = evaluate(scene, str(policy), hours, **args, workers=workers, recipe_path=recipe, on_run=done)
    else:

        def run_one(p: str, s: int, r: Path | None, h: dict | None) -> dict:
            return _with_progress(scene, p, hours, s, r, json_out, b, engine, h)

        result = evaluate(scene, str(policy), hours, **args, run_one=run_one, on_run=warn_once)
    if json_out:
        emit_json(result)
        return
    print_eval(result, rrd)


def print_eval(result: dict, rrd: Path | None = None) -> None:
    """The policy table of ``eval``: a row per policy, a column per KPI of the ``eval`` view that the runs have."""
    seeds, realised = result["seeds"], result["realised_bound_per_h"]
    rows = [result["brain"], *result["baselines"], *result.get("also", [])]
    per = f"{result['hours']:g} simulated h x {seeds} seeds" if seeds > 1 else f"{result['hours']:g} simulated h"
    title = f"{result['recipe']}: {per} per policy on the {result['engine']} engine, bound {result['bound_per_h']:.2f} glass/h"
    if realised is not None:
        title += f" (with the seeds' own draws {realised:.2f})"
    table = Table(title=title)
    shown = [kpi for kpi in kpis_for("eval") if kpi.name in rows[0]]
    table.add_column("policy", justify="left")
    for kpi in shown:
        table.add_column(kpi.column_heading, justify="right")
    for r in rows:
        cells = [kpi.format(r[kpi.name], column=True) for kpi in shown]
        head = shown[0]  # the headline figure carries its interval over seeds
        if seeds > 1 and head.interval:
            cells[0] += f" ± {head.format(r[f'{head.name}_ci95'], column=True)}"
        table.add_row(r["policy"], *cells)
    out.print(table)
    out.print(
        "longest stall: the longest time without a get or a put (worst seed); the wait for a repair counts "
        "only where the robot kept turning"
    )
    if realised is not None:
        out.print(
            "own draws' bound: the ceiling with each chamber up as long as it was on that seed and its process times at "
            "the mean of those it drew (docs/bound.md)"
        )
    if shown and any(kpi.name == "fraction_of_draws_bound" for kpi in shown):
        out.print(
            "of the draws' count: deliveries over the most any schedule can deliver in the run on that seed, counted "
            "from its own process times and faults (docs/bound.md)"
        )
    optima = result.get("hindsight")
    if optima:
        spans = ", ".join(f"seed {o['seed']}: {o['delivered']} by {o['exact_until_s']:.0f} s" for o in optima)
        out.print(
            "of hindsight: deliveries over those of the seed's best schedule with its draws known in advance, which no "
            f"dispatcher can beat ({spans}); pace: the earliest any schedule delivers as many, over the time it took"
        )
    if rrd is not None:
        out.print(f"wrote {rrd} (open it with: rerun {rrd})")
