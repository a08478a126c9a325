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
    target_per_h: Annotated[
        float | None,
        typer.Option(
            "--target-per-h",
            help="A throughput to meet (glass/h): --best then picks the cheapest point that meets it with no glass lost, "
            "and a search minimises the cell's cost under it.",
        ),
    ] = None,
    costs: Annotated[
        Path | None,
        typer.Option(
            "--costs",
            help="YAML of the prices of a cell's parts (process_chamber, loader, unloader, robot_one_arm, "
            "robot_two_arms_stacked, robot_two_arms_opposed, track_per_m, size_exponent); default: glasstwin/runs/cost.py.",
        ),
    ] = None,
    search: Annotated[
        str,
        typer.Option(
            help="'grid' (every combination of the --set values) or 'optuna' (--trials points of them, chosen by Optuna "
            "from the results so far: TPE, or NSGA-II for throughput against cost; pip install 'glasstwin[search]')."
        ),
    ] = "grid",
    trials: Annotated[int, typer.Option(help="With --search optuna: how many points to run.", min=1)] = 20,
    seed: Annotated[int, typer.Option("--seed", help="With --search optuna: the sampler's seed (same seed, same trials).")] = 0,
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

    Each point reports its cell's cost beside its throughput; pareto.csv and plots/pareto.png hold the points that
    no other beats on both. Started again with the same --out, a killed sweep (or search) continues: finished
    points are kept, none runs twice, and a search ends at the same best point as one never stopped.
    The points run in local processes (--workers), or as Ray tasks with --ray, on this machine or a cluster.
    A point that fails is reported with its reason and the others go on (exit code 1; run again to retry it).
    """
    from glasstwin.runs.cost import load_costs
    from glasstwin.runs.sweep import plan_sweep, run_sweep, write_best

    plan = plan_sweep(
        recipe, set_, policy, hours, seeds, check_engine_option(engine, compile_scene(recipe), json_out), load_costs(costs),
        target_per_h, search, trials if search != "grid" else 0, seed,
    )  # fmt: skip
    for w in plan.warnings:
        warn(w)
    warned = len(plan.warnings)
    name = f"{load(recipe).name}-" + "-".join(a.field.split(".")[-1] for a in plan.axes)
    out_path = out_dir or Path("sweeps") / name
    with progress(json_out, "runs", label="sweep") as prog:
        task = prog.add_task("sweep", total=(len(plan.points) if search == "grid" else trials) * seeds)
        res = run_sweep(
            plan,
            out_path,
            workers,
            progress=lambda n, total: prog.update(task, completed=n, total=total),
            use_ray=use_ray or ray_address is not None,
            ray_address=ray_address,
        )
    for w in plan.warnings[warned:]:  # found while running (a search's trial that is not a valid cell)
        warn(w)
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
            why = (res.get("best_sentence") or "every point lost glass").rstrip(".")
            warn(f"{why}; no best.yaml written")
    if json_out:
        emit_json(res)
    else:
        if (out_path / "results.md").exists():
            out.print((out_path / "results.md").read_text())
        out.print(
            f"wrote {out_path}/results.csv, results.md, pareto.csv and plots/ "
            f"({res['ran']} runs this time, {len(plan.points)} points)"
        )
        if res.get("best_yaml"):
            out.print(f"best recipe: {res['best_yaml']}")
    if res["failed"]:
        err.print(f"{len(res['failed'])} run(s) failed; run the same command again to retry them", highlight=False)
        raise typer.Exit(1)


def study(
    study_file: Annotated[Path, typer.Argument(help="A study file (e.g. studies/paper.yaml).", show_default=False)],
    out_dir: Annotated[Path | None, typer.Option("--out", help="Study folder (default sweeps/study-<name>).")] = None,
    workers: Annotated[int | None, typer.Option(help="Worker processes (default: one per CPU core).", min=1)] = None,
    json_out: JsonOpt = False,
) -> None:
    """The paper's split test whole: each parameter of a study file swept from its cell, and the table of picks.

    Each split runs as a sweep in its own folder under --out (resumable: run the same command again after a
    kill); study.md and study.json hold, per parameter, the paper's initial and optimal values beside the value
    glasstwin picks, its throughput, its fraction of the ceiling and the ceiling's bottleneck there.
    """
    from glasstwin.runs.study import load_study, run_study

    name = load_study(study_file).name
    out_path = out_dir or Path("sweeps") / f"study-{name}"
    with progress(json_out, "runs", label="study") as prog:
        task = prog.add_task("study", total=None)
        res = run_study(study_file, out_path, workers, progress=lambda n, total: prog.update(task, completed=n, total=total))
    for w in res["warnings"]:
        warn(w)
    for f in res["failed"]:
        label = ", ".join(f"{k}={v}" for k, v in f["point"].items())
        err.print(f"[red]failed:[/red] {escape(f['split'])}: {escape(label)}: {escape(str(f['reason']))}", highlight=False)
    if json_out:
        emit_json(res)
    else:
        out.print((out_path / "study.md").read_text())
        out.print(f"wrote {out_path}/study.md, study.json and one sweep folder per parameter")
    if res["failed"]:
        raise typer.Exit(1)
