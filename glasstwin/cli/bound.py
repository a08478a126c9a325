"""``glasstwin bound``: the ceiling, and with ``--search-s`` the best schedule, the most deliveries (``--most``) or
each seed's hindsight optimum (``--hindsight``; without ``--search-s`` the count each seed's draws allow over a run),
and with ``--steady`` the fastest cycle any schedule keeps, all on one recipe."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from glasstwin.cli.common import (
    EngineOpt,
    JsonOpt,
    RecipeArg,
    check_also,
    check_engine_option,
    compile_scene,
    emit_json,
    out,
    progress,
    warn,
)
from glasstwin.errors import GlasstwinError

SearchOpt = Annotated[
    float,
    typer.Option(
        "--search-s",
        min=0,
        help="Also search every lossless schedule of the cell over this many simulated seconds (timed engine) for the "
        "best one: the most any dispatcher can deliver, reached, where the ceiling may be loose. Deterministic cells "
        "only (no process-time variation, faults or input jitter) unless --hindsight; 1800 s takes seconds to minutes "
        "(docs/bound.md). "
        "0: no search.",
    ),
]


HindsightOpt = Annotated[
    bool,
    typer.Option(
        "--hindsight",
        help="On a cell with random draws (process-time variation, faults, input jitter), each seed held to what no "
        "dispatcher can beat on it, beside what each rule delivers there (timed engine; docs/bound.md). With "
        "--search-s: the best schedule of each seed with its draws known in advance, over minutes. Without: the most "
        "any schedule delivers in --hours, counted from each seed's own process times and faults (seconds).",
    ),
]
MostOpt = Annotated[
    bool,
    typer.Option(
        "--most",
        help="With --search-s on a deterministic cell: search only for the most glasses any lossless schedule "
        "delivers within the horizon, proven with a bound that drops every state unable to beat the best rule or "
        "schedule found. Scales to cells whose every schedule is too many to search (two_step_cluster over 1800 s: "
        "seconds); where it stops at --max-states it reports the gap it proved (docs/bound.md).",
    ),
]
MaxStatesOpt = Annotated[
    int,
    typer.Option(
        "--max-states",
        help="With --most: stop after this many states and report the gap. With --steady: the most states the graph "
        "may take before it closes.",
        min=1000,
    ),
]
SteadyOpt = Annotated[
    bool,
    typer.Option(
        "--steady",
        help="On a deterministic cell: the fastest cycle any lossless schedule can keep over an unending run, proven "
        "over the cell's state graph (its states seen from now, a dominated one merged into one that dominates it), and "
        "the most glasses any schedule delivers from the empty cell in --hours. Where the graph's best cycle runs "
        "through merged states it is a bound that may be loose (docs/bound.md).",
    ),
]
NearOpt = Annotated[
    float | None,
    typer.Option(
        "--near-s",
        help="With --steady: merge a state only into one whose clocks are at most this many seconds ahead: a tighter "
        "bound, a larger graph. Default: any state that dominates it.",
        min=0.0,
    ),
]
RefineOpt = Annotated[
    bool,
    typer.Option(
        "--refine",
        help="With --steady: give the merged edges of every loop faster than the fastest cycle known their exact states, "
        "until no loop is more than 0.1 % faster or one turns out to be a cycle the cell runs: a bound within 0.1 % of "
        "a cycle the cell keeps, at the cost of rounds over the graph (docs/bound.md).",
    ),
]
RefineFromOpt = Annotated[
    float | None,
    typer.Option(
        "--refine-from-s",
        help="With --refine: start from this cycle time (s per glass), for example the cycle `bound --search-s` found, "
        "instead of the best rule's: fewer rounds where it is near the best. The bound holds whatever it is; only "
        "the cycle it is said to be within 0.1 % of is then yours.",
        min=0.001,
    ),
]
HoursOpt = Annotated[
    float,
    typer.Option(
        "--hours", help="With --steady, or --hindsight without --search-s: the run the most-glasses figure is for.", min=0.0
    ),
]
SeedsOpt = Annotated[int, typer.Option("--seeds", help="With --hindsight: how many seeds (--seed, --seed + 1, ...).", min=1)]
FirstSeedOpt = Annotated[int, typer.Option("--seed", help="With --hindsight: the first seed.", min=0)]
AlsoOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--also",
        help="With --hindsight: another policy to hold to the optimum beside the rules (repeat it): lookahead[:...] "
        "or a brain (runs/NAME/brain.onnx).",
    ),
]


def bound(
    recipe: RecipeArg,
    engine: EngineOpt = "physics",
    search_s: SearchOpt = 0.0,
    most: MostOpt = False,
    max_states: MaxStatesOpt = 2_000_000,
    steady: SteadyOpt = False,
    near_s: NearOpt = None,
    refine: RefineOpt = False,
    refine_from_s: RefineFromOpt = None,
    hours: HoursOpt = 2.0,
    hindsight: HindsightOpt = False,
    seeds: SeedsOpt = 1,
    seed: FirstSeedOpt = 0,
    also: AlsoOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """The cyclic lower bound on cycle time and the throughput limit, with w, v and s measured on the twin.

    With --search-s, also the best schedule any dispatcher can run on a deterministic cell, found by
    searching every schedule: how far the ceiling is from what can be reached. With --hindsight as well,
    the best schedule of each seed of a cell with random draws, its draws known in advance; with --hindsight
    alone, the most each seed's draws let any schedule deliver in --hours. With --steady,
    the fastest cycle any schedule keeps, proven over the cell's state graph.
    """
    from glasstwin.metrics.bound import compute_bound

    if steady:
        if search_s > 0 or hindsight or most:
            raise GlasstwinError("--steady goes alone: no --search-s, --most or --hindsight", str(recipe))
        scene = compile_scene(recipe)
        if refine_from_s is not None and not refine:
            raise GlasstwinError("--refine-from-s goes with --refine", str(recipe))
        found = _steady(scene, recipe, hours, near_s, max_states, (refine, refine_from_s), json_out)
        _beside_ceiling(scene, engine, json_out, "steady", found, _print_steady)
        return
    if near_s is not None or refine or refine_from_s is not None:
        raise GlasstwinError("--near-s and --refine go with --steady", str(recipe))
    if not hindsight and (also or seeds > 1):
        raise GlasstwinError("--also and --seeds go with --hindsight", str(recipe))
    if most and (search_s <= 0 or hindsight):
        raise GlasstwinError("--most needs --search-s S (and no --hindsight): the simulated seconds to search over", str(recipe))
    extra = check_also(also, str(recipe))
    scene = compile_scene(recipe)
    if hindsight:
        from glasstwin.cli.bound_hindsight import hindsight_report

        hindsight_report(scene, recipe, engine, search_s, hours, list(range(seed, seed + seeds)), extra, json_out)
        return
    if most:
        found = _search_most(scene, recipe, search_s, max_states, json_out)
        _beside_ceiling(scene, engine, json_out, "most_deliveries", found, _print_most)
        return
    # The search first: it refuses a cell with randomness before any motion is measured.
    best = _search_best(scene, recipe, search_s, json_out) if search_s > 0 else None
    b = compute_bound(scene, engine=check_engine_option(engine, scene, json_out))
    if best is not None:
        best["fraction_of_ceiling"] = best["per_h"] / b["bound_per_h"]
        _warn_short_search(scene, best)
        b["best_schedule"] = best
    if json_out:
        emit_json(b)
        return
    _print_ceiling(b)
    best = b.get("best_schedule")
    if best is not None:
        _print_best(best)


def _beside_ceiling(scene, engine: str, json_out: bool, key: str, found: dict, show) -> None:
    """A search's figures beside the ceiling: in the JSON under ``key``, or the ceiling's lines, then ``show``'s."""
    from glasstwin.metrics.bound import compute_bound

    b = compute_bound(scene, engine=check_engine_option(engine, scene, json_out))
    found["fraction_of_ceiling"] = found["per_h"] / b["bound_per_h"]
    b[key] = found
    if json_out:
        emit_json(b)
        return
    _print_ceiling(b)
    show(found)


def _print_ceiling(b: dict) -> None:
    """The ceiling, its terms and the scripted sequences' cycles."""
    m = b["motion"]
    out.print(
        f"[bold]{b['recipe']}[/bold]: ceiling {b['cycle_time_s']:.2f} s per glass = "
        f"[bold]{b['bound_per_h']:.2f} glass/h[/bold] (no policy can do better; bottleneck: {b['bottleneck']})"
    )
    for k, v in b["terms_s"].items():
        out.print(f"  {k:>16}: {v:8.2f} s")
    for name, seq in b["sequences"].items():
        out.print(
            f"  {name} sequence: {seq['cycle_time_s']:.2f} s per glass = {seq['per_h']:.2f} glass/h "
            f"({100 * seq['per_h'] / b['bound_per_h']:.1f} % of the ceiling; bottleneck {seq['bottleneck']})"
        )
    swap_s = f", s (hand switch) {m['s_s']:.2f} s" if m.get("s_s") is not None else ""
    out.print(f"  measured on the {b['engine']} engine: get {m['w_get_s']:.2f} s, put {m['w_put_s']:.2f} s{swap_s}")


def _print_best(best: dict) -> None:
    """The best schedule's figures (``bound --search-s``)."""
    searched = (
        f"every lossless schedule searched on the timed engine over {best['horizon_s']:.0f} s ({best['states']:,} "
        f"states); none delivers any of its {best['delivered']} glasses sooner"
    )
    rep = best["repeat"]
    if rep is None:  # no state repeats: the pace of a transient, never a cycle the cell can keep
        out.print(
            f"  [bold]best schedule[/bold] within {best['horizon_s']:.0f} s: {best['delivered']} glasses, "
            f"{best['cycle_s']:.2f} s per glass over the second half ({100 * best['fraction_of_ceiling']:.1f} % of "
            f"the ceiling's pace): a transient, not a steady cycle (no state of it repeats; search longer); {searched}"
        )
        return
    out.print(
        f"  [bold]best schedule[/bold]: {rep['cycle_s']:.2f} s per glass = [bold]{best['per_h']:.2f} glass/h[/bold] "
        f"({100 * best['fraction_of_ceiling']:.1f} % of the ceiling), {_repeats(rep)}; {searched}"
    )
    period = best["period_glasses"]
    what = "one cycle of it" if period == 1 else f"one period of it ({period} glasses)"
    out.print(f"    {what}: {', '.join(best['one_cycle'])}")


def _searched(scene, recipe: Path, horizon_s: float, json_out: bool, what: str, search, keep: tuple[str, ...]) -> dict:
    """A search over ``horizon_s`` simulated seconds with a progress bar, its refusals named by the recipe's file,
    and the figures ``bound`` reports of it."""
    with progress(json_out) as prog:
        task = prog.add_task(f"{scene.recipe.name} / {what}", total=horizon_s)
        try:
            r = search(lambda t: prog.update(task, completed=t))
        except GlasstwinError as exc:
            raise GlasstwinError(exc.problems, str(recipe)) from None
        prog.update(task, completed=horizon_s)
    return {**{k: r[k] for k in keep}, "engine": "timed"}


def _search_best(scene, recipe: Path, horizon_s: float, json_out: bool) -> dict:
    """The best-schedule search's figures for ``bound``'s report."""
    from glasstwin.runs.optimum import best_schedule

    keep = (
        "horizon_s", "delivered", "cycle_s", "period_glasses", "per_h", "steady", "repeat", "delivery_s", "one_cycle", "states",
        "expanded",
    )  # fmt: skip
    found = _searched(
        scene,
        recipe,
        horizon_s,
        json_out,
        "every schedule",
        lambda report: best_schedule(scene, horizon_s, progress=report),
        keep,
    )
    return {**found, "warnings": []}


def _search_most(scene, recipe: Path, horizon_s: float, max_states: int, json_out: bool) -> dict:
    """The most-deliveries search's figures for ``bound --most``."""
    from glasstwin.runs.most import most_deliveries

    keep = (
        "horizon_s", "delivered", "upper_delivered", "gap", "exact", "exact_until_s", "schedule_from", "rules_delivered",
        "rules_lost", "ceiling_delivered", "cycle_s", "period_glasses", "per_h", "steady", "repeat", "one_cycle", "states",
        "expanded",
    )  # fmt: skip
    return _searched(
        scene,
        recipe,
        horizon_s,
        json_out,
        "the most deliveries",
        lambda report: most_deliveries(scene, horizon_s, max_states=max_states, progress=report),
        keep,
    )


def _steady(
    scene, recipe: Path, hours: float, near_s: float | None, max_states: int, refine: tuple[bool, float | None], json_out: bool
) -> dict:
    """The steady bound, with a progress bar over the graph's states (and one over the refinement's rounds)."""
    from glasstwin.runs.steady import steady_bound
    from glasstwin.runs.steady_refine import TOLERANCE

    with progress(json_out, unit="states") as prog:
        task = prog.add_task(f"{scene.recipe.name} / the state graph", total=max_states)
        rounds = prog.add_task(f"{scene.recipe.name} / refining", total=None, visible=False)

        def refined(n: int, nodes: int, known_per_s: float) -> None:
            prog.update(task, completed=nodes)
            what = f"{scene.recipe.name} / refining: round {n}, the fastest cycle known {1 / known_per_s:.2f} s"
            prog.update(rounds, description=what, visible=True)

        try:
            found = steady_bound(
                scene,
                horizon_s=3600.0 * hours,
                max_states=max_states,
                near_s=float("inf") if near_s is None else near_s,
                progress=lambda nodes, _open: prog.update(task, completed=nodes),
                refine_tolerance=TOLERANCE if refine[0] else None,
                refine_progress=refined,
                refine_from_cycle_s=refine[1],
            )
        except GlasstwinError as exc:
            raise GlasstwinError(exc.problems, str(recipe)) from None
    return {**found, "engine": "timed"}


def _print_steady(found: dict) -> None:
    """The steady bound's figures (``bound --steady``)."""
    frac, ref = found["fraction_of_ceiling"], found["refined"]
    if ref is not None:
        how = (
            f"refined in {ref['rounds']} rounds ({ref['split_edges']:,} merged edges given their exact states) to "
            f"{100 * ref['tolerance']:g} % of {ref['known_cycle_s']:.2f} s, the fastest cycle known ({ref['known_from']})"
        )
    elif found["exact"]:
        how = "the graph's best cycle is one the cell runs, so the bound is met"
    else:
        how = (
            "the graph's best cycle runs through merged states, so some schedules may not reach it (--refine or --near-s "
            "tightens it)"
        )
    out.print(
        f"  [bold]no lossless schedule keeps a cycle faster than {found['cycle_s']:.2f} s per glass = {found['per_h']:.2f} "
        f"glass/h[/bold] ({100 * frac:.1f} % of the ceiling{'; the ceiling is the tighter bound here' if frac > 1 else ''}): "
        f"{how}"
    )
    out.print(
        f"    from the empty cell, at most {found['most_delivered']} glasses in {found['horizon_s'] / 3600:g} h; the state "
        f"graph: {found['states']:,} states, {found['edges']:,} edges ({found['merged_edges']:,} into a dominating state)"
    )


def _repeats(rep: dict) -> str:
    """A steady cycle's words: where its state repeats."""
    return (
        f"a steady cycle: its state at {rep['from_s']:.1f} s repeats {rep['length_s']:.2f} s and {rep['glasses']} glass(es) later"
    )


def _print_most(found: dict) -> None:
    """The most-deliveries search's figures (``bound --most``)."""
    h, d = found["horizon_s"], found["delivered"]
    src = "a schedule the search found" if found["schedule_from"] == "search" else f"{found['schedule_from']}'s schedule"
    lost = found["rules_lost"]
    rules = ", ".join(f"{k} {v}" + (f" (lost {lost[k]})" if k in lost else "") for k, v in found["rules_delivered"].items())
    size = f"{found['states']:,} states"
    if found["exact"]:
        out.print(
            f"  [bold]most deliveries within {h:.0f} s: {d}[/bold], proven: no lossless schedule delivers more ({src} "
            f"delivers them; the rules: {rules}; the ceiling's terms allow {found['ceiling_delivered']}; {size})"
        )
    else:
        out.print(
            f"  [bold]most deliveries within {h:.0f} s: between {d} and {found['upper_delivered']}[/bold] (gap "
            f"{found['gap']}; {src} delivers {d}, and no schedule can deliver more than {found['upper_delivered']}: the "
            f"search stopped at {size}, exact up to {found['exact_until_s']:.0f} s; the rules: {rules}; the ceiling's "
            f"terms allow {found['ceiling_delivered']}; --max-states searches further)"
        )
    rep = found["repeat"]
    if rep is None:
        out.print(f"    that schedule: {found['cycle_s']:.2f} s per glass over its second half, a transient (no state repeats)")
    else:
        out.print(
            f"    that schedule: {rep['cycle_s']:.2f} s per glass = {found['per_h']:.2f} glass/h "
            f"({100 * found['fraction_of_ceiling']:.1f} % of the ceiling), {_repeats(rep)}"
        )


def _warn_short_search(scene, best: dict) -> None:
    """The ceiling is a long-run rate; on a cell that cleans, a horizon that ends before a cleaning can run faster."""
    from glasstwin.twin.variability import chamber_randomness

    if chamber_randomness(scene.recipe).cleans:
        best["warnings"].append(
            f"the cell cleans its chambers: the cycle over the second half of {best['horizon_s']:.0f} s is a long-run "
            "figure only if the horizon spans many cleanings"
            + (" (here it is shorter than the ceiling's: search longer)" if best["fraction_of_ceiling"] > 1 else "")
        )
    for w in best["warnings"]:
        warn(w)
