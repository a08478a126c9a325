"""The ``sweep`` command: a split test over a grid of recipe values (the work is :mod:`glasstwin.runs.sweep`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from glasstwin.cli.common import (
    EngineOpt,
    JsonOpt,
    PolicyOpt,
    RecipeArg,
    check_engine_option,
    compile_scene,
    emit_json,
    err,
    load,
    out,
    progress,
    warn,
)


def sweep(
    recipe: RecipeArg,
    set_: Annotated[
        list[str],
        typer.Option(
            "--set",
            help="FIELD=V1,V2,... or FIELD=start:stop:step (inclusive); FIELD a dotted recipe path such as "
            "robot.rotation_speed_dps, glass.friction or chambers.PC1.process_time_s. Repeat for a grid.",
        ),
    ],
    policy: PolicyOpt = "swap",
    hours: Annotated[float, typer.Option(help="Simulated hours per point and seed.", min=0.001)] = 0.25,
    seeds: Annotated[int, typer.Option(help="Seeds per point (they matter with line.input_jitter_s > 0 or random).")] = 1,
    out_dir: Annotated[Path | None, typer.Option("--out", help="Sweep folder (default sweeps/<recipe>-<fields>).")] = None,
    workers: Annotated[int | None, typer.Option(help="Worker processes (default: one per CPU core).", min=1)] = None,
    best: Annotated[bool, typer.Option("--best", help="Write best.yaml: the best point with no glass lost.")] = False,
    allow_slips: Annotated[
        bool,
        typer.Option(
            "--allow-slips",
            help="With --best: rank the safe points by throughput first (by default the fewest slips come first).",
        ),
    ] = False,
    engine: EngineOpt = "physics",
    use_ray: Annotated[
        bool,
        typer.Option(
            "--ray",
            help="Run each point as a Ray task: on a local Ray instance, or on the cluster of --ray-address / RAY_ADDRESS "
            "(pip install 'glasstwin[ray]'; see docs/scale.md).",
        ),
    ] = False,
    ray_address: Annotated[
        str | None,
        typer.Option(
            "--ray-address",
            envvar="RAY_ADDRESS",
            help="A Ray cluster's address (HOST:6379, or ray://HOST:10001 for Ray Client); implies --ray.",
        ),
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """Split test: run the recipe over a grid of parameter values and seeds, in parallel, with tables and plots.

    Started again with the same --out, a killed sweep continues: finished points are kept, none runs twice.
    The points run in local processes (--workers), or as Ray tasks with --ray, on this machine or a cluster.
    A point that fails is reported with its reason and the others go on (exit code 1; run again to retry it).
    """
    from glasstwin.runs.sweep import plan_sweep, run_sweep, write_best

    plan = plan_sweep(recipe, set_, policy, hours, seeds, check_engine_option(engine, compile_scene(recipe), json_out))
    for w in plan.warnings:
        warn(w)
    name = f"{load(recipe).name}-" + "-".join(a.field.split(".")[-1] for a in plan.axes)
    out_path = out_dir or Path("sweeps") / name
    with progress(json_out, "runs", label="sweep") as prog:
        task = prog.add_task("sweep", total=len(plan.points) * seeds)
        res = run_sweep(
            plan,
            out_path,
            workers,
            progress=lambda n, total: prog.update(task, completed=n, total=total),
            use_ray=use_ray or ray_address is not None,
            ray_address=ray_address,
        )
    for f in res["failed"]:
        label = ", ".join(f"{k}={v}" for k, v in f["point"].items())
        err.print(f"[red]failed:[/red] {escape(label)}, seed {f['seed']}: {escape(str(f['reason']))}", highlight=False)
    if best and not res["complete"]:
        res["best_yaml"] = None
        warn("some runs failed: no best.yaml written until every point has run")
    elif best:
        path = write_best(plan, res["rows"], out_path, allow_slips)
        res["best_yaml"] = str(path) if path else None
        if path is None:
            warn("every point lost glass: no best.yaml written")
    if json_out:
        emit_json(res)
    else:
        if (out_path / "results.md").exists():
            out.print((out_path / "results.md").read_text())
        out.print(f"wrote {out_path}/results.csv, results.md and plots/ ({res['ran']} runs this time, {len(plan.points)} points)")
        if res.get("best_yaml"):
            out.print(f"best recipe: {res['best_yaml']}")
    if res["failed"]:
        err.print(f"{len(res['failed'])} run(s) failed; run the same command again to retry them", highlight=False)
        raise typer.Exit(1)
