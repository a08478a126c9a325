"""What every command module shares: the consoles, the options they all take, loading a recipe, the engine
check, JSON output, progress bars and warnings. Printing and parsing only; the work is in the library."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from glasstwin.errors import GlasstwinError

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
PolicyOpt = Annotated[
    str,
    typer.Option(
        help="fab-rule, backward, swap, fetch-ahead, least-slack, random, lookahead (or lookahead:rules=best,"
        "actions=rules,samples=4,horizon_s=1200: docs/lookahead.md), or a brain file (runs/NAME/brain.onnx) or run folder."
    ),
]
SeedOpt = Annotated[int, typer.Option(help="Seed of the run (arrival jitter, the random policy).")]
RrdOpt = Annotated[Path | None, typer.Option("--rrd", help="Write a Rerun recording of the run to this .rrd file.")]


def print_error(exc: GlasstwinError) -> None:
    """One red line per problem on stderr (a [bracket] in a problem is text, not markup)."""
    for line in exc.lines():
        err.print(f"[red]error:[/red] {escape(line)}", highlight=False, soft_wrap=True)


def warn(text: str) -> None:
    err.print(f"[yellow]warning:[/yellow] {text}", highlight=False)


_WARNED: set[str] = set()


def warn_once(k: dict) -> None:
    """Print a run's warnings, each once per command (not once per policy and seed)."""
    for w in k["warnings"]:
        if w not in _WARNED:
            _WARNED.add(w)
            warn(w)


def load(recipe: Path):
    from glasstwin.scene.loading import load_recipe

    return load_recipe(recipe)


def compile_scene(recipe: Path):
    from glasstwin.scene.compiler import compile_recipe

    r = load(recipe)
    try:
        return compile_recipe(r)
    except ValueError as exc:  # MuJoCo refused the scene: a compiler bug or an extreme recipe
        raise GlasstwinError(f"MuJoCo could not compile the scene: {exc}", str(recipe)) from None


def check_also(names: list[str] | None, source: str = "") -> tuple[str, ...]:
    """Each --also name is a named policy (a rule, random, a look-ahead spec) or a brain file, refused before
    anything runs (exit code 2)."""
    from glasstwin.runs.simulate import is_brain_spec, named_policy

    for name in names or ():
        if is_brain_spec(name):
            if not Path(name).exists():
                raise GlasstwinError(f"--also: no brain at {name}", source)
        else:
            named_policy(name, field="--also")  # an unknown name or a bad look-ahead spec is named here
    return tuple(names or ())


def check_engine_option(engine: str, scene=None, json_out: bool = False) -> str:
    """Check the engine name; for the timed engine, calibrate the recipe now (with a message) if not cached; for
    warp, check that MuJoCo Warp is installed and say which device it runs on."""
    from glasstwin.engines import check_engine

    try:
        check_engine(engine)
    except GlasstwinError as exc:
        raise GlasstwinError(f"--{exc}") from None
    if engine == "warp":
        from glasstwin.engines.warp import default_device

        if default_device() == "cpu" and not json_out:
            err.print(
                "[yellow]note:[/yellow] no GPU seen by Warp: the warp engine runs on its CPU device, slowly", highlight=False
            )
    if engine == "timed" and scene is not None:
        from glasstwin.engines.calibration import load_or_measure

        load_or_measure(scene, progress=None if json_out else lambda msg: err.print(f"[dim]{msg}[/dim]", highlight=False))
    return engine


def emit_json(data: dict) -> None:
    """``data`` as JSON on stdout; a float that is not finite (a cycle time with nothing delivered) is null."""

    def clean(x):
        if isinstance(x, float) and not math.isfinite(x):
            return None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [clean(v) for v in x]
        return x

    sys.stdout.write(json.dumps(clean(data), indent=2) + "\n")


def progress(json_out: bool, unit: str = "sim s", label: str = "{task.description}") -> Progress:
    """A progress bar on stderr, shown on a terminal and never with --json."""
    return Progress(
        TextColumn(f"[bold]{label}"),
        BarColumn(),
        TextColumn(f"{{task.completed:.0f}}/{{task.total:.0f}} {unit}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=err,
        disable=json_out or not err.is_terminal,
    )
