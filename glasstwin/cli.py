"""The ``glasstwin`` command line.

Every command that reports figures has ``--json``; every input problem is printed as one line per
problem and exits with code 2 (never a traceback).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from glasstwin.errors import GlasstwinError

app = typer.Typer(
    name="glasstwin",
    help="A physical digital twin of display-glass transfer robots: recipes, layouts, scripted and "
    "learned dispatching, throughput against the analytic bound.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
_WIDTH = None if sys.stdout.isatty() else 132  # pipes and CI logs get wide tables, not 80 columns
err = Console(stderr=True, soft_wrap=True, width=_WIDTH)
out = Console(soft_wrap=True, width=_WIDTH)

RecipeArg = Annotated[Path, typer.Argument(help="Recipe YAML file (see docs/recipes.md).", show_default=False)]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print the figures as JSON on stdout.")]
EngineOpt = Annotated[
    str,
    typer.Option(
        help="physics: contact physics (the default and the truth). timed: every action takes the duration measured "
        "for it on the physics engine (calibrated once per recipe and cached); microseconds per decision, and it "
        "never breaks or drops glass, so its figures are reported as engine: timed. warp: the physics engine on MuJoCo Warp "
        "(a GPU, else Warp's slow CPU device; pip install 'glasstwin[warp]'; see docs/scale.md)."
    ),
]


def _fail(exc: GlasstwinError) -> None:
    for line in exc.lines():
        err.print(f"[red]error:[/red] {escape(line)}", highlight=False, soft_wrap=True)  # a [bracket] is text
    raise typer.Exit(2)


def _load(recipe: Path):
    from glasstwin.recipe.loading import load_recipe

    try:
        return load_recipe(recipe)
    except GlasstwinError as exc:
        _fail(exc)


def _compile(recipe: Path):
    from glasstwin.scene.compiler import compile_recipe

    r = _load(recipe)
    try:
        return compile_recipe(r)
    except ValueError as exc:  # MuJoCo refused the scene: a compiler bug or an extreme recipe
        _fail(GlasstwinError(f"MuJoCo could not compile the scene: {exc}", str(recipe)))


def _engine(engine: str, scene=None, json_out: bool = False) -> str:
    """Check the engine name; for the timed engine, calibrate the recipe now (with a message) if not cached; for
    warp, check that MuJoCo Warp is installed and say which device it runs on."""
    from glasstwin.twin import check_engine

    try:
        check_engine(engine)
    except GlasstwinError as exc:
        _fail(GlasstwinError(f"--{exc}"))
    if engine == "warp":
        from glasstwin.twin.engines.warp import default_device

        try:
            device = default_device()
        except GlasstwinError as exc:
            _fail(exc)
        if device == "cpu" and not json_out:
            err.print(
                "[yellow]note:[/yellow] no GPU seen by Warp: the warp engine runs on its CPU device, slowly", highlight=False
            )
    if engine == "timed" and scene is not None:
        from glasstwin.twin.calibration import load_or_measure

        try:
            load_or_measure(scene, progress=None if json_out else lambda msg: err.print(f"[dim]{msg}[/dim]", highlight=False))
        except GlasstwinError as exc:
            _fail(exc)
    return engine


def _emit_json(data: dict) -> None:
    def clean(x):
        if isinstance(x, float) and not math.isfinite(x):
            return None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [clean(v) for v in x]
        return x

    sys.stdout.write(json.dumps(clean(data), indent=2) + "\n")


@app.command()
def validate(recipe: RecipeArg, json_out: JsonOpt = False) -> None:
    """Check a recipe without building it: one line per problem, exit code 2 if any.

    Warnings (exit code 0) name what is valid but probably not meant, such as a cruise speed that no
    move of the layout is long enough to reach.
    """
    from glasstwin.motion import cruise_warnings
    from glasstwin.scene.geometry import compute_geometry

    r = _load(recipe)
    warnings = cruise_warnings(r.robot, compute_geometry(r))
    if json_out:
        _emit_json({"valid": True, "name": r.name, "chambers": len(r.chambers), "steps": r.n_steps, "warnings": warnings})
        return
    out.print(f"[green]ok[/green] {recipe}: '{r.name}', {len(r.chambers)} chambers, {r.n_steps} process step(s)")
    for w in warnings:
        err.print(f"[yellow]warning:[/yellow] {w}", highlight=False)


@app.command()
def schema() -> None:
    """Print the recipe JSON Schema (for editor completion, e.g. yaml-language-server)."""
    from glasstwin.recipe import Recipe

    sys.stdout.write(json.dumps(Recipe.model_json_schema(), indent=2) + "\n")


@app.command("build-layout")
def build_layout(
    recipe: RecipeArg,
    output: Annotated[Path, typer.Option("-o", "--output", help="Where to write the MJCF scene.")] = Path("scene.xml"),
    png: Annotated[Path | None, typer.Option("--png", help="Also render the scene offscreen to this PNG.")] = None,
    json_out: JsonOpt = False,
) -> None:
    """Compile a recipe to a MuJoCo (MJCF) scene, prove it loads, and print its summary.

    The file opens in MuJoCo's viewer: python -m mujoco.viewer --mjcf scene.xml
    """
    from glasstwin.scene.compiler import summary

    scene = _compile(recipe)
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        output.write_text(scene.xml, encoding="utf-8")
    except OSError as exc:
        _fail(GlasstwinError(f"-o: cannot write {output}: {exc}"))
    info = summary(scene)
    info["scene"] = str(output)
    if png is not None:
        from glasstwin.scene.render import render_png

        try:
            render_png(scene, png)
        except OSError as exc:
            _fail(GlasstwinError(f"--png: cannot write {png}: {exc}"))
        info["png"] = str(png)
    if json_out:
        _emit_json(info)
        return
    table = Table(title=f"{info['name']} ({info['placement']})")
    for col in ("chamber", "role", "step", "position", "radius mm", "process s"):
        table.add_column(col)
    for c in info["chambers"]:
        pos = f"{c['angle_deg']:.1f} deg" if "angle_deg" in c else f"{c['track_position_mm']:.0f} mm {c['side']}"
        table.add_row(c["name"], c["role"], str(c["step"]), pos, f"{c['radius_mm']:.0f}", str(c.get("process_time_s", "")))
    out.print(table)
    out.print(
        f"robot model: {escape(info['robot_model'])}, "
        f"hands: {info['hands']} ({info['hand_layout']}), stroke {info['stroke_mm']:.0f} mm of reach "
        f"{info['reach_mm']:.0f} mm, glass pool {info['glass_pool']}, bodies {info['bodies']}, "
        f"actuators {info['actuators']}, sensors {info['sensors']}, cameras {info['cameras']}"
    )
    out.print(f"wrote {output}" + (f" and {png}" if png else ""))


SearchOpt = Annotated[
    float,
    typer.Option(
        "--search-s",
        min=0,
        help="Also search every lossless schedule of the cell over this many simulated seconds (timed engine) for the "
        "best one: the most any dispatcher can deliver, reached, where the ceiling may be loose. Deterministic cells "
        "only (no process-time variation, faults or input jitter); 1800 s takes seconds to minutes (docs/bound.md). "
        "0: no search.",
    ),
]


@app.command()
def bound(recipe: RecipeArg, engine: EngineOpt = "physics", search_s: SearchOpt = 0.0, json_out: JsonOpt = False) -> None:
    """The cyclic lower bound on cycle time and the throughput limit, with w, v and s measured on the twin.

    With --search-s, also the best schedule any dispatcher can run on a deterministic cell, found by
    searching every schedule: how far the ceiling is from what can be reached.
    """
    from glasstwin.metrics.bound import compute_bound

    scene = _compile(recipe)
    try:
        # The search first: it refuses a cell with randomness before any motion is measured.
        best = _search_best(scene, recipe, search_s, json_out) if search_s > 0 else None
        b = compute_bound(scene, engine=_engine(engine, scene, json_out))
        if best is not None:
            best["fraction_of_ceiling"] = best["per_h"] / b["bound_per_h"]
            _warn_short_search(scene, best)
            b["best_schedule"] = best
    except GlasstwinError as exc:
        _fail(exc)
    if json_out:
        _emit_json(b)
        return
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
    best = b.get("best_schedule")
    if best is not None:
        out.print(
            f"  [bold]best schedule[/bold]: {best['cycle_s']:.2f} s per glass = [bold]{best['per_h']:.2f} glass/h[/bold] "
            f"({100 * best['fraction_of_ceiling']:.1f} % of the ceiling): every lossless schedule searched on the timed "
            f"engine over {best['horizon_s']:.0f} s ({best['states']:,} states); none delivers any of its "
            f"{best['delivered']} glasses sooner"
        )
        period = best["period_glasses"]
        what = "one cycle of it" if period == 1 else f"one period of it ({period} glasses)"
        out.print(f"    {what}: {', '.join(best['one_cycle'])}")


def _search_best(scene, recipe: Path, horizon_s: float, json_out: bool) -> dict:
    """The best-schedule search with a progress bar; its figures for ``bound``'s report."""
    from glasstwin.runs.optimum import best_schedule

    with _progress(json_out) as prog:
        task = prog.add_task(f"{scene.recipe.name} / every schedule", total=horizon_s)
        try:
            r = best_schedule(scene, horizon_s, progress=lambda t: prog.update(task, completed=t))
        except GlasstwinError as exc:
            raise GlasstwinError(exc.problems, str(recipe)) from None
        prog.update(task, completed=horizon_s)
    keep = ("horizon_s", "delivered", "cycle_s", "period_glasses", "per_h", "delivery_s", "one_cycle", "states", "expanded")
    return {**{k: r[k] for k in keep}, "engine": "timed", "warnings": []}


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
        err.print(f"[yellow]warning:[/yellow] {w}", highlight=False)


PolicyOpt = Annotated[
    str,
    typer.Option(
        help="fab-rule, backward, swap, fetch-ahead, least-slack, random, or a brain file (runs/NAME/brain.onnx) or run folder."
    ),
]
SeedOpt = Annotated[int, typer.Option(help="Seed of the run (arrival jitter, the random policy).")]
RrdOpt = Annotated[Path | None, typer.Option("--rrd", help="Write a Rerun recording of the run to this .rrd file.")]


def _progress(json_out: bool, unit: str = "sim s") -> Progress:
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn(f"{{task.completed:.0f}}/{{task.total:.0f}} {unit}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=err,
        disable=json_out or not err.is_terminal,
    )


_WARNED: set[str] = set()


def _warn_once(k: dict) -> None:
    """Print a run's warnings, each once per command (not once per policy and seed)."""
    for w in k["warnings"]:
        if w not in _WARNED:
            _WARNED.add(w)
            err.print(f"[yellow]warning:[/yellow] {w}", highlight=False)


def _run_one(
    scene, policy: str, hours: float, seed: int, rrd: Path | None, json_out: bool, bound: dict, engine: str = "physics"
) -> dict:
    """Run a policy or brain in one cell with a progress bar; record it if asked; KPIs against the bound."""
    from glasstwin.runs.simulate import policy_kpis

    horizon = hours * 3600.0
    with _progress(json_out) as prog:
        task = prog.add_task(f"{scene.recipe.name} / {Path(policy).name}", total=horizon)
        k = policy_kpis(scene, policy, hours, seed, bound, engine, lambda t: prog.update(task, completed=t), rrd)
        prog.update(task, completed=horizon)
    _warn_once(k)
    return k


def _pooled_runs(
    recipe: Path,
    title: str,
    jobs: list[tuple[str, int]],
    hours: float,
    rrd: Path | None,
    json_out: bool,
    bound: dict,
    engine: str,
    workers: int,
) -> dict[tuple[str, int], dict]:
    """The (policy, seed) runs in ``workers`` spawned processes, one MuJoCo thread each; the first job is recorded
    if asked. Each worker compiles the scene again (a second or two), so this pays on runs of minutes."""
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from multiprocessing import get_context

    from glasstwin.runs.simulate import policy_kpis_in_worker

    results: dict[tuple[str, int], dict] = {}
    n = min(workers, len(jobs))
    with _progress(json_out, "runs") as prog, ProcessPoolExecutor(n, mp_context=get_context("spawn")) as pool:
        task = prog.add_task(f"{title}: {len(jobs)} runs of {hours:g} h on {n} processes", total=len(jobs))
        futures = {
            pool.submit(policy_kpis_in_worker, str(recipe), p, hours, s, bound, engine, rrd if i == 0 else None): (p, s)
            for i, (p, s) in enumerate(jobs)
        }
        try:
            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                _warn_once(results[futures[fut]])
                prog.advance(task)
        except BaseException:  # a failed run fails the command: do not start the others
            for f in futures:
                f.cancel()
            raise
    return results


# Counters summed over seeds (a glass lost in any seed shows); every other figure is a mean.
_SUMMED = ("entered", "delivered", "unprocessed_at_unloader", "broken", "dropped", "overdue", "fault_scrapped", "scrapped")
_SUMMED += ("residency_violations", "slipped", "lost", "inside", "faults", "cleanings")
_SUMMED += ("invalid_actions", "missed_gets", "divergences", "decisions")


def _over_seeds(runs: list[dict]) -> dict:
    """One policy's runs on seeds seed..seed+n-1 as one row: means, sums and 95 % intervals."""
    from glasstwin.metrics.stats import mean_ci95

    if len(runs) == 1:
        return runs[0]
    k = dict(runs[0])
    for key, value in runs[0].items():
        if key in _SUMMED:
            k[key] = sum(r[key] for r in runs)
        elif isinstance(value, float) and all(isinstance(r.get(key), float) for r in runs):
            k[key], half = mean_ci95([r[key] for r in runs])
            if key in ("throughput_per_h", "fraction_of_bound", "fraction_of_realised_bound"):
                k[f"{key}_ci95"] = half
    k["fault"] = any(r["fault"] for r in runs)
    k["longest_stall_s"] = max(r["longest_stall_s"] for r in runs)  # the worst seed's, not a mean
    k["max_glass_offset_mm"] = max((r["max_glass_offset_mm"] for r in runs if r["max_glass_offset_mm"] is not None), default=None)
    k["seeds"] = [r["seed"] for r in runs]
    k["throughput_per_h_per_seed"] = [r["throughput_per_h"] for r in runs]
    if "realised_bound_per_h" in k:
        k["realised_bound_per_h_per_seed"] = [r["realised_bound_per_h"] for r in runs]
    k["longest_stall_s_per_seed"] = [r["longest_stall_s"] for r in runs]
    return k


@app.command()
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

    scene = _compile(recipe)
    engine = _engine(engine, scene, json_out)
    try:
        b = compute_bound(scene, engine=engine)
        k = _run_one(scene, policy, hours, seed, rrd, json_out, b, engine)
    except GlasstwinError as exc:
        _fail(exc)
    k["motion"] = b["motion"]
    if json_out:
        _emit_json(k)
        return
    _print_kpis(k)
    if rrd is not None:
        out.print(f"wrote {rrd} (open it with: rerun {rrd})")


@app.command("eval")
def eval_(
    recipe: RecipeArg,
    policy: Annotated[Path, typer.Option(help="The brain: runs/NAME/brain.onnx, or the run folder.")],
    hours: Annotated[float, typer.Option(help="Simulated hours per policy.", min=0.001)] = 1.0,
    baselines: Annotated[bool, typer.Option(help="Also run the scripted heuristics for comparison.")] = True,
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
    from glasstwin.policies import scripted_for

    scene = _compile(recipe)
    engine = _engine(engine, scene, json_out)
    policies = [str(policy)]
    if baselines:
        policies += scripted_for(scene.recipe.robot.arms)
    jobs = [(p, seed + i) for p in policies for i in range(seeds)]
    try:
        b = compute_bound(scene, engine=engine)
        if workers > 1 and len(jobs) > 1:
            if rrd is not None:
                from glasstwin.review.recorder import check_recordable

                check_recordable(engine)  # before any worker starts
            runs = _pooled_runs(recipe, scene.recipe.name, jobs, hours, rrd, json_out, b, engine, workers)
        else:
            runs = {
                (p, s): _run_one(scene, p, hours, s, rrd if i == 0 else None, json_out, b, engine)
                for i, (p, s) in enumerate(jobs)
            }
    except GlasstwinError as exc:
        _fail(exc)
    rows = [_over_seeds([runs[p, seed + i] for i in range(seeds)]) for p in policies]
    rows[0]["policy"] = f"brain ({policy})"
    best_scripted = max((r["throughput_per_h"] for r in rows[1:] if r["lost"] == 0), default=None)
    result = {
        "recipe": scene.recipe.name,
        "hours": hours,
        "seeds": seeds,
        "engine": engine,
        "bound_per_h": b["bound_per_h"],
        # Where chambers fail: the mean of the seeds' own ceilings (the same faults under every policy).
        "realised_bound_per_h": rows[0].get("realised_bound_per_h"),
        "brain": rows[0],
        "baselines": rows[1:],
        "best_scripted_per_h": best_scripted,
        "brain_vs_best_scripted": rows[0]["throughput_per_h"] / best_scripted if best_scripted else None,
    }
    if json_out:
        _emit_json(result)
        return
    per = f"{hours:g} simulated h x {seeds} seeds" if seeds > 1 else f"{hours:g} simulated h"
    realised = result["realised_bound_per_h"]
    title = f"{scene.recipe.name}: {per} per policy on the {engine} engine, bound {b['bound_per_h']:.2f} glass/h"
    if realised is not None:
        title += f" (with the seeds' own faults {realised:.2f})"
    table = Table(title=title)
    cols = ["policy", "glass/h", "of bound", "delivered", "lost", "slipped", "invalid", "robot util.", "longest stall"]
    if realised is not None:
        cols.insert(3, "of own faults' bound")
    for col in cols:
        table.add_column(col, justify="right" if col != "policy" else "left")
    for r in rows:
        spread = f" ± {r['throughput_per_h_ci95']:.2f}" if seeds > 1 else ""
        own = [f"{100 * r['fraction_of_realised_bound']:.1f} %"] if realised is not None else []
        table.add_row(
            r["policy"],
            f"{r['throughput_per_h']:.2f}{spread}",
            f"{100 * r['fraction_of_bound']:.1f} %",
            *own,
            str(r["delivered"]),
            str(r["lost"]),
            str(r["slipped"]),
            str(r["invalid_actions"]),
            f"{100 * r['robot_utilisation']:.1f} %",
            f"{r['longest_stall_s'] / 60:.1f} min",
        )
    out.print(table)
    out.print(
        "longest stall: the longest time without a get or a put (worst seed); the wait for a repair counts "
        "only where the robot kept turning"
    )
    if realised is not None:
        out.print("own faults' bound: the ceiling with each chamber up as long as it was on that seed (docs/bound.md)")
    if rrd is not None:
        out.print(f"wrote {rrd} (open it with: rerun {rrd})")


@app.command()
def train(
    recipe: RecipeArg,
    config: Annotated[Path | None, typer.Option(help="Training configuration YAML (train/*.yaml).")] = None,
    out_dir: Annotated[Path | None, typer.Option("--out", help="Run folder (default runs/<recipe name>).")] = None,
    iterations: Annotated[int | None, typer.Option(help="PPO iterations in total (default: the config's).", min=0)] = None,
    minutes: Annotated[float | None, typer.Option(help="Stop cleanly after this much wall time.", min=0)] = None,
    resume: Annotated[bool, typer.Option(help="Continue the run in --out from its last checkpoint.")] = False,
    seed: Annotated[int, typer.Option(help="Seed of the networks and the sampling.")] = 0,
    cells: Annotated[int | None, typer.Option(help="Override env.n_cells of the config.", min=1)] = None,
    engine: Annotated[
        str | None,
        typer.Option(
            help="Override env.engine of the config: physics or timed (e.g. --resume a run trained on timed, on physics). "
            "Greedy evaluations run on runner.eval_engine (timed by default; evaluate the brain on physics with eval)."
        ),
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """Train the dispatching policy with PPO (rsl-rl) in the twin; write checkpoints, logs and the brain.

    The run folder gets config.yaml, recipe.yaml, checkpoints/{last,best}.pt, tb/ (TensorBoard:
    tensorboard --logdir runs), history.json, brain.onnx, brain.pt, brain.json and summary.json.
    """
    from glasstwin.training.population import make_trainer

    r = _load(recipe)
    out_path = out_dir or Path("runs") / r.name
    if engine is not None:
        _engine(engine)
    try:
        trainer = make_trainer(recipe, out_path, config, seed=seed, resume=resume, n_cells=cells, engine=engine)
    except GlasstwinError as exc:
        _fail(exc)
    total = iterations if iterations is not None else trainer.cfg.runner.iterations
    if not json_out:
        start = f"resuming at iteration {trainer.iteration}" if resume else "starting"
        out.print(
            f"[bold]{r.name}[/bold]: {start}, {trainer.cfg.env.n_cells} cells on the {trainer.cfg.env.engine} engine"
            + (f" ({trainer.cfg.runner.population} learners)" if trainer.cfg.runner.population > 1 else "")
            + ", "
            f"observation {trainer.observation} "
            f"({trainer.env.obs_size}), {trainer.env.n_choices} actions, bound {trainer.bound['bound_per_h']:.2f} glass/h "
            f"-> {out_path}"
        )
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.fields[count]}"),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=err,
        disable=json_out or not err.is_terminal,
    ) as prog:
        im = trainer.cfg.imitation
        first = "imitation" if im.teacher and trainer.imitation is None else "ppo"
        task = prog.add_task(first, total=None, count="", info="")
        start = time.perf_counter()

        def report(d: dict) -> None:
            if d["phase"] == "imitation":
                prog.update(
                    task,
                    completed=d["decisions"],
                    total=d["total"],
                    count=f"{d['decisions']} decisions",
                    info=f"teacher {d.get('teacher', im.teacher)}",
                )
                return
            # The bar runs to whichever limit ends the run first: the iterations or the wall-time budget.
            elapsed = time.perf_counter() - start
            it_left = (d["total"] - d["iteration"]) * elapsed / max(d["iteration"] - it0, 1)
            by_time = minutes is not None and 60.0 * minutes - elapsed < it_left
            done, whole = (elapsed, 60.0 * minutes) if by_time else (d["iteration"], d["total"])
            rate = (d["decisions"] - decisions0) / max(elapsed, 1e-9)
            ev = d.get("eval") or (trainer.history[-1] if trainer.history else {})
            best = d.get("best") or {}
            info = (
                f"sim {d['sim_hours']:.0f} h | {rate:,.0f} dec/s | greedy {100 * ev.get('fraction_of_bound', 0):.1f} % "
                f"(best {100 * best.get('fraction_of_bound', 0):.1f} %, lost {best.get('lost', 0)}) | "
                f"H {d['loss_entropy']:.2f}"
            )
            count = f"it {d['iteration']}/{d['total']}"
            prog.update(task, description="ppo", total=whole, completed=done, count=count, info=info)
            if not err.is_terminal and not json_out and "eval" in d:
                err.print(
                    f"it {d['iteration']}/{d['total']} sim {d['sim_hours']:.1f} h, {rate:,.0f} decisions/s: greedy "
                    f"{d['eval']['throughput_per_h']:.1f}/h ({100 * d['eval']['fraction_of_bound']:.1f} % of bound), "
                    f"lost {d['eval']['lost']}"
                )

        it0, decisions0 = trainer.iteration, trainer.env.decisions_total
        summary = trainer.train(iterations=total, minutes=minutes, report=report)
    if json_out:
        _emit_json(summary)
        return
    best = summary["best"]
    out.print(
        f"stopped after {summary['iterations']} iterations ({summary['stopped']}), {summary['sim_hours_trained']:.1f} "
        f"simulated h in {summary['wall_s'] / 60:.1f} min; best greedy evaluation: {best['throughput_per_h']:.2f} glass/h "
        f"= {100 * best['fraction_of_bound']:.1f} % of the bound, {best['lost']} lost (iteration {best['iteration']})"
    )
    e = summary["engines"]
    phases = ", ".join(f"{k} on {v}" for k, v in e.items() if v is not None)
    out.print(f"engines: {phases}; curves: {summary['curves']}")
    out.print(
        f"brain: {summary['brain']} (+ brain.pt, brain.json); evaluate: glasstwin eval {recipe} --policy {summary['brain']}"
    )


@app.command("export-brain")
def export_brain_cmd(
    checkpoint: Annotated[Path, typer.Argument(help="A checkpoint: runs/NAME/checkpoints/last.pt or best.pt.")],
    out_dir: Annotated[Path | None, typer.Option("--out", help="Folder for the brain files (default: beside the run).")] = None,
    json_out: JsonOpt = False,
) -> None:
    """Write the brain (ONNX, TorchScript, JSON) from any checkpoint of a run."""
    from glasstwin.training.trainer import export_from_checkpoint

    try:
        sidecar = export_from_checkpoint(checkpoint, out_dir)
    except GlasstwinError as exc:
        _fail(exc)
    if json_out:
        _emit_json({"out": str(sidecar["out"]), "iteration": sidecar["trained"]["iteration"]})
        return
    out.print(f"wrote {sidecar['out']}/brain.onnx, brain.pt and brain.json (iteration {sidecar['trained']['iteration']})")


@app.command()
def review(
    recording: Annotated[Path, typer.Argument(help="A .rrd file written with --rrd.", show_default=False)],
    json_out: JsonOpt = False,
) -> None:
    """Summarise a Rerun recording: layout, policy, duration, KPIs and every lost glass."""
    from glasstwin.metrics.kpis import fraction_of_bound
    from glasstwin.review.read import review as do_review

    try:
        r = do_review(recording)
    except GlasstwinError as exc:
        _fail(exc)
    if json_out:
        _emit_json(r)
        return
    k = r["kpis"]
    out.print(f"[bold]{r['file']}[/bold]: layout {r['layout']}, policy {r['policy']}, {r['sim_hours']:.2f} simulated h")
    frac = (
        f" = {100 * fraction_of_bound(k['throughput_per_h'], r['bound_per_h']):.1f} % of the bound"
        if r.get("bound_per_h")
        else ""
    )
    out.print(
        f"throughput {k['throughput_per_h']:.2f} glass/h{frac}; entered {k['entered']}, delivered {k['delivered']}, "
        f"unprocessed {k['unprocessed_at_unloader']}, broken {k['broken']}, dropped {k['dropped']}, scrapped "
        f"{k['scrapped']} (overdue {k['overdue']}), slipped {k['slipped']}, inside {k['inside']}; {r['events']} events"
    )
    if r["chamber_incidents"]:
        table = Table(title="chamber faults and cleanings")
        for col in ("t (s)", "chamber", "event"):
            table.add_column(col)
        for e in r["chamber_incidents"]:
            note = f" (repair in {e['repair_s']:.0f} s)" if "repair_s" in e else ""
            table.add_row(f"{e['t']:.2f}", str(e["chamber"]), e["event"] + note)
        out.print(table)
    if r["lost_glass"]:
        table = Table(title="lost glass")
        for col in ("t (s)", "glass", "cause", "where"):
            table.add_column(col)
        for g in r["lost_glass"]:
            where = g.get("chamber") or (f"hand {g['hand']}" if g.get("hand") is not None else "")
            table.add_row(f"{g['t']:.2f}", str(g["glass"]), g["cause"], where)
        out.print(table)
    else:
        out.print("no glass lost")
    for d in r["divergences"]:
        err.print(f"[red]divergence at {d['t']:.2f} s: {d.get('message')}[/red]")


@app.command()
def timetable(
    source: Annotated[Path, typer.Argument(help="A recipe YAML (with --policy) or a .rrd recording.", show_default=False)],
    policy: PolicyOpt = "swap",
    output: Annotated[Path, typer.Option("-o", "--output", help="PNG to write.")] = Path("timetable.png"),
    start_s: Annotated[float, typer.Option(help="Start of the window, simulated s.", min=0)] = 0.0,
    span_s: Annotated[float, typer.Option(help="Width of the window, simulated s.", min=1)] = 600.0,
    json_out: JsonOpt = False,
) -> None:
    """Draw the equipment timetable (Gantt chart): a row per chamber and per hand, time across."""
    from glasstwin.review.timetable import plot_timetable

    try:
        if source.suffix == ".rrd":
            from glasstwin.review.read import read_recording

            rec = read_recording(source)
            s = rec["summary"]
            events, chambers, hands, title = rec["events"], s["chambers"], s["hands"], f"{s['recipe']} / {s['policy']}"
        else:
            from glasstwin.runs.simulate import run_spec

            scene = _compile(source)
            res = run_spec(scene, policy, (start_s + span_s) / 3600.0)
            for w in res["warnings"]:
                err.print(f"[yellow]warning:[/yellow] {w}", highlight=False)
            events, chambers, hands = res["events"], [c.name for c in scene.recipe.chambers], res["cell"].H
            title = f"{scene.recipe.name} / {Path(policy).name}"
        info = plot_timetable(events, chambers, hands, output, start_s, span_s, title=title)
    except GlasstwinError as exc:
        _fail(exc)
    except OSError as exc:
        _fail(GlasstwinError(f"-o: cannot write {output}: {exc}"))
    if json_out:
        _emit_json(info)
        return
    out.print(f"wrote {output}: rows {', '.join(info['rows'])}, {start_s:g} to {start_s + span_s:g} s")


@app.command()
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

    try:
        plan = plan_sweep(recipe, set_, policy, hours, seeds, _engine(engine, _compile(recipe), json_out))
    except GlasstwinError as exc:
        _fail(exc)
    for w in plan.warnings:
        err.print(f"[yellow]warning:[/yellow] {w}", highlight=False)
    name = f"{_load(recipe).name}-" + "-".join(a.field.split(".")[-1] for a in plan.axes)
    out_path = out_dir or Path("sweeps") / name
    with Progress(
        TextColumn("[bold]sweep"),
        BarColumn(),
        TextColumn("{task.completed:.0f}/{task.total:.0f} runs"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=err,
        disable=json_out or not err.is_terminal,
    ) as prog:
        task = prog.add_task("sweep", total=len(plan.points) * seeds)
        try:
            res = run_sweep(
                plan,
                out_path,
                workers,
                progress=lambda n, total: prog.update(task, completed=n, total=total),
                use_ray=use_ray or ray_address is not None,
                ray_address=ray_address,
            )
        except GlasstwinError as exc:
            _fail(exc)
    for f in res["failed"]:
        label = ", ".join(f"{k}={v}" for k, v in f["point"].items())
        err.print(f"[red]failed:[/red] {escape(label)}, seed {f['seed']}: {escape(str(f['reason']))}", highlight=False)
    if best and not res["complete"]:
        res["best_yaml"] = None
        err.print("[yellow]warning:[/yellow] some runs failed: no best.yaml written until every point has run", highlight=False)
    elif best:
        path = write_best(plan, res["rows"], out_path, allow_slips)
        res["best_yaml"] = str(path) if path else None
        if path is None:
            err.print("[yellow]warning:[/yellow] every point lost glass: no best.yaml written", highlight=False)
    if json_out:
        _emit_json(res)
    else:
        if (out_path / "results.md").exists():
            out.print((out_path / "results.md").read_text())
        out.print(f"wrote {out_path}/results.csv, results.md and plots/ ({res['ran']} runs this time, {len(plan.points)} points)")
        if res.get("best_yaml"):
            out.print(f"best recipe: {res['best_yaml']}")
    if res["failed"]:
        err.print(f"{len(res['failed'])} run(s) failed; run the same command again to retry them", highlight=False)
        raise typer.Exit(1)


def _pair(a: float | None, b: float | None) -> str:
    return "-" if a is None or b is None else f"{a:.1f} / {b:.1f}"


def _print_kpis(k: dict) -> None:
    table = Table(title=f"{k['recipe']} / {k['policy']}: {k['sim_hours']:.2f} simulated h on the {k['engine']} engine")
    table.add_column("KPI")
    table.add_column("value", justify="right")
    rows = [
        ("throughput (glass/h)", f"{k['throughput_per_h']:.2f}"),
        ("bound (glass/h)", f"{k['bound_per_h']:.2f}"),
        ("fraction of bound", f"{100 * k['fraction_of_bound']:.2f} %"),
        *(
            [
                ("bound with this run's faults (glass/h)", f"{k['realised_bound_per_h']:.2f}"),
                ("fraction of it", f"{100 * k['fraction_of_realised_bound']:.2f} %"),
            ]
            if "realised_bound_per_h" in k
            else []
        ),
        ("cycle time (s)", f"{k['cycle_time_s']:.2f}"),
        ("entered", str(k["entered"])),
        ("delivered", str(k["delivered"])),
        ("unprocessed at unloader", str(k["unprocessed_at_unloader"])),
        ("broken", str(k["broken"])),
        ("dropped", str(k["dropped"])),
        ("scrapped: overdue (residency)", str(k["overdue"])),
        ("scrapped: in a failed chamber", str(k["fault_scrapped"])),
        ("slipped", str(k["slipped"])),
        ("inside at end", str(k["inside"])),
        ("robot utilisation", f"{100 * k['robot_utilisation']:.1f} %"),
        ("longest stall (no get or put; a repair's wait counts only if the robot kept turning)", f"{k['longest_stall_s']:.0f} s"),
        ("mean flow time (s)", f"{k['mean_flow_time_s']:.1f}"),
        ("lead time p50 / p95 (s)", _pair(k["lead_time_p50_s"], k["lead_time_p95_s"])),
        ("work in process", f"{k['work_in_process']:.2f}"),
    ]
    for name, u in k["chamber_utilisation"].items():
        if u > 0 or k["chamber_availability"][name] < 1 or k["chamber_cleaning"][name] > 0:
            extra = []
            if k["chamber_availability"][name] < 1:
                extra.append(f"up {100 * k['chamber_availability'][name]:.1f} %")
            if k["chamber_cleaning"][name] > 0:
                extra.append(f"cleaning {100 * k['chamber_cleaning'][name]:.1f} %")
            rows.append((f"utilisation {name}", f"{100 * u:.1f} %" + (f" ({', '.join(extra)})" if extra else "")))
    for a, b in rows:
        table.add_row(a, b)
    out.print(table)
    if k.get("fault"):
        err.print("[red]the simulation diverged; see the divergence event in the log[/red]")


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        app()
    except GlasstwinError as exc:
        for line in exc.lines():
            err.print(f"[red]error:[/red] {line}", highlight=False)
        sys.exit(2)


if __name__ == "__main__":
    main()
