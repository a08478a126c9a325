"""``glasstwin bound --hindsight``: each seed of a cell with random draws held to what no dispatcher can beat on it.

With ``--search-s`` the hindsight optimum (every schedule searched with the seed's draws known, over minutes); without
it the count the seed's draws allow over ``--hours`` (``metrics/seed_bound.py``), which covers a whole run.
"""

from __future__ import annotations

from pathlib import Path

from rich.table import Table

from glasstwin.cli.common import check_engine_option, emit_json, out, progress, warn


def hindsight_report(
    scene, recipe: Path, engine: str, search_s: float, hours: float, seeds: list[int], also: tuple[str, ...], json_out: bool
) -> None:
    """``bound --hindsight``: the search's table where ``search_s`` > 0, else the draws' count, beside the ceiling."""
    from glasstwin.metrics.bound import compute_bound

    if search_s > 0:
        table = _hindsight(scene, search_s, seeds, also, json_out)
    else:
        table = _draws(scene, 3600.0 * hours, seeds, also, json_out)
    b = compute_bound(scene, engine=check_engine_option(engine, scene, json_out))
    b["hindsight" if search_s > 0 else "draws_bound"] = table
    if json_out:
        emit_json(b)
        return
    _print_ceiling_line(scene, b)
    (_print_hindsight if search_s > 0 else _print_draws)(table)


def _print_ceiling_line(scene, b: dict) -> None:
    from glasstwin.twin.variability import chamber_randomness, has_random_draws

    random = has_random_draws(chamber_randomness(scene.recipe), scene.recipe.line)
    out.print(
        f"[bold]{b['recipe']}[/bold]: ceiling {b['cycle_time_s']:.2f} s per glass = {b['bound_per_h']:.2f} glass/h "
        + ("(an expected value where the cell draws at random: one seed can beat it)" if random else "(no policy can do better)")
    )


def _draws(scene, horizon_s: float, seeds: list[int], also: tuple[str, ...], json_out: bool) -> dict:
    """The draws' count per seed with each policy run beside it, with a progress bar over the seeds."""
    from glasstwin.runs.hindsight import draws_table

    with progress(json_out, unit="seeds") as prog:
        task = prog.add_task(f"{scene.recipe.name} / each seed's draws, every rule over {horizon_s / 3600:g} h", total=len(seeds))
        return draws_table(scene, horizon_s, seeds, also, progress=lambda i: prog.update(task, completed=i))


def _print_draws(table: dict) -> None:
    h = table["horizon_s"]
    out.print(
        f"the most any schedule delivers in {h / 3600:g} h on each seed, counted from the seed's own process times and "
        "faults (a bound for every schedule: the hindsight optimum over the run delivers no more); each policy run "
        "on the timed engine over the same time"
    )
    names = list(table["policies"])
    t = Table(show_header=True, header_style="bold")
    for col in ["seed", "at most", "bottleneck", *names]:
        t.add_column(col, justify="right")
    for r in table["seeds"]:
        cells = [f"{p['delivered']} ({100 * p['fraction']:.1f} %)" for p in r["policies"].values()]
        t.add_row(str(r["seed"]), str(r["most_delivered"]), r["bottleneck"], *cells)
    s = table["policies"]
    t.add_row(
        "mean",
        f"{table['most_delivered_mean']:.2f} ± {table['most_delivered_ci95']:.2f}",
        "",
        *(f"{100 * s[n]['fraction']:.1f} % ± {100 * s[n]['fraction_ci95']:.1f}" for n in names),
    )
    out.print(t)
    out.print("each policy: glasses delivered in the run, and in brackets as a share of what the seed's draws allow")


def _hindsight(scene, horizon_s: float, seeds: list[int], also: tuple[str, ...], json_out: bool) -> dict:
    """The hindsight table with a progress bar over every seed's search."""
    from glasstwin.runs.hindsight import hindsight_table

    with progress(json_out) as prog:
        task = prog.add_task(f"{scene.recipe.name} / every schedule, {len(seeds)} seed(s)", total=horizon_s * len(seeds))
        table = hindsight_table(
            scene, horizon_s, seeds, also, progress=lambda i, t: prog.update(task, completed=i * horizon_s + t)
        )
        prog.update(task, completed=horizon_s * len(seeds))
    return table


def _print_hindsight(table: dict) -> None:
    h = table["horizon_s"]
    out.print(
        f"hindsight optimum per seed: every schedule searched on the timed engine over {h:.0f} s with the seed's draws "
        "known in advance; no dispatcher delivers more on that seed"
    )
    names = list(table["policies"])
    t = Table(show_header=True, header_style="bold")
    for col in ["seed", "optimum", "exact until", "faults", *names]:
        t.add_column(col, justify="right")
    for r in table["seeds"]:
        cells = [f"{p['delivered']} ({100 * p['pace']:.1f} %)" for p in r["policies"].values()]
        t.add_row(str(r["seed"]), str(r["delivered"]), f"{r['exact_until_s']:.0f} s", str(r["faults"]), *cells)
    s = table["policies"]
    t.add_row(
        "mean",
        f"{table['delivered_mean']:.2f} ± {table['delivered_ci95']:.2f}",
        "",
        "",
        *(f"{100 * s[n]['fraction']:.1f} % ± {100 * s[n]['fraction_ci95']:.1f}" for n in names),
    )
    out.print(t)
    out.print(
        "each policy: glasses delivered by the time the search is exact for (pace: the earliest any schedule delivers "
        "as many, over the time it took); mean: its deliveries as a fraction of the optimum's"
    )
    if not table["exact"]:
        warn(
            "the search stopped at its state limit before the horizon on some seeds: the optimum there is exact up to "
            "'exact until' only (search a shorter horizon for an exact one)"
        )
