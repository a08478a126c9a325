"""The ``glasstwin`` command line.

Every command that reports figures has ``--json``; every input problem is printed as one line per
problem and exits with code 2 (never a traceback).
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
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
err = Console(stderr=True)
out = Console()

RecipeArg = Annotated[Path, typer.Argument(help="Recipe YAML file (see docs/recipes.md).", show_default=False)]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print the figures as JSON on stdout.")]


def _fail(exc: GlasstwinError) -> None:
    for line in exc.lines():
        err.print(f"[red]error:[/red] {line}", highlight=False, soft_wrap=True)
    raise typer.Exit(2)


def _load(recipe: Path):
    from glasstwin.loading import load_recipe

    try:
        return load_recipe(recipe)
    except GlasstwinError as exc:
        _fail(exc)


def _compile(recipe: Path):
    from glasstwin.compiler import compile_recipe

    r = _load(recipe)
    try:
        return compile_recipe(r)
    except ValueError as exc:  # MuJoCo refused the scene: a compiler bug or an extreme recipe
        _fail(GlasstwinError(f"MuJoCo could not compile the scene: {exc}", str(recipe)))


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
    """Check a recipe without building it: one line per problem, exit code 2 if any."""
    r = _load(recipe)
    if json_out:
        _emit_json({"valid": True, "name": r.name, "chambers": len(r.chambers), "steps": r.n_steps})
    else:
        out.print(f"[green]ok[/green] {recipe}: '{r.name}', {len(r.chambers)} chambers, {r.n_steps} process step(s)")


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
    from glasstwin.compiler import summary

    scene = _compile(recipe)
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        output.write_text(scene.xml, encoding="utf-8")
    except OSError as exc:
        _fail(GlasstwinError(f"-o: cannot write {output}: {exc}"))
    info = summary(scene)
    info["scene"] = str(output)
    if png is not None:
        from glasstwin.render import render_png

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
        f"hands: {info['hands']} ({info['hand_layout']}), stroke {info['stroke_mm']:.0f} mm of reach "
        f"{info['reach_mm']:.0f} mm, glass pool {info['glass_pool']}, bodies {info['bodies']}, "
        f"actuators {info['actuators']}, sensors {info['sensors']}, cameras {info['cameras']}"
    )
    out.print(f"wrote {output}" + (f" and {png}" if png else ""))


@app.command()
def bound(recipe: RecipeArg, json_out: JsonOpt = False) -> None:
    """The cyclic lower bound on cycle time and the throughput limit, with w, v and s measured on the twin."""
    from glasstwin.bound import compute_bound

    b = compute_bound(_compile(recipe))
    if json_out:
        _emit_json(b)
        return
    m = b["motion"]
    out.print(
        f"[bold]{b['recipe']}[/bold]: {b['method']} bound {b['cycle_time_s']:.2f} s per glass = "
        f"[bold]{b['bound_per_h']:.2f} glass/h[/bold] (bottleneck: {b['bottleneck']})"
    )
    for k, v in b["terms_s"].items():
        out.print(f"  {k:>16}: {v:8.2f} s")
    swap_s = f", s (hand switch) {m['s_s']:.2f} s" if m.get("s_s") is not None else ""
    out.print(f"  measured: get {m['w_get_s']:.2f} s, put {m['w_put_s']:.2f} s{swap_s}")


@app.command()
def run(
    recipe: RecipeArg,
    policy: Annotated[str, typer.Option(help="fab-rule, backward, swap or random.")] = "swap",
    hours: Annotated[float, typer.Option(help="Simulated hours to run.", min=0.001)] = 1.0,
    seed: Annotated[int, typer.Option(help="Seed of the random policy.")] = 0,
    json_out: JsonOpt = False,
) -> None:
    """Run the cell under a scripted policy and print its KPIs against the bound."""
    from glasstwin.bound import compute_bound
    from glasstwin.policies import get_policy
    from glasstwin.simulate import run_policy

    scene = _compile(recipe)
    try:
        pol = get_policy(policy, seed)
    except GlasstwinError as exc:
        _fail(exc)
    b = compute_bound(scene)
    horizon = hours * 3600.0
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed:.0f}/{task.total:.0f} sim s"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=err,
        disable=json_out or not err.is_terminal,
    ) as prog:
        task = prog.add_task(f"{scene.recipe.name} / {policy}", total=horizon)
        res = run_policy(scene, pol, hours, seed=seed, progress=lambda t: prog.update(task, completed=t))
        prog.update(task, completed=horizon)
    k = res["kpis"]
    k.update(
        bound_per_h=b["bound_per_h"],
        fraction_of_bound=k["throughput_per_h"] / b["bound_per_h"],
        policy=policy,
        recipe=scene.recipe.name,
        motion=b["motion"],
        bound_cycle_time_s=b["cycle_time_s"],
    )
    if json_out:
        _emit_json(k)
        return
    _print_kpis(k)


def _print_kpis(k: dict) -> None:
    table = Table(title=f"{k['recipe']} / {k['policy']}: {k['sim_hours']:.2f} simulated h")
    table.add_column("KPI")
    table.add_column("value", justify="right")
    rows = [
        ("throughput (glass/h)", f"{k['throughput_per_h']:.2f}"),
        ("bound (glass/h)", f"{k['bound_per_h']:.2f}"),
        ("fraction of bound", f"{100 * k['fraction_of_bound']:.2f} %"),
        ("cycle time (s)", f"{k['cycle_time_s']:.2f}"),
        ("entered", str(k["entered"])),
        ("delivered", str(k["delivered"])),
        ("unprocessed at unloader", str(k["unprocessed_at_unloader"])),
        ("broken", str(k["broken"])),
        ("dropped", str(k["dropped"])),
        ("slipped", str(k["slipped"])),
        ("inside at end", str(k["inside"])),
        ("robot utilisation", f"{100 * k['robot_utilisation']:.1f} %"),
        ("mean flow time (s)", f"{k['mean_flow_time_s']:.1f}"),
        ("work in process", f"{k['work_in_process']:.2f}"),
    ]
    rows += [(f"utilisation {name}", f"{100 * u:.1f} %") for name, u in k["chamber_utilisation"].items() if u > 0]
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
