"""Commands on a recipe and its layout: ``validate``, ``schema``, ``build-layout`` and ``sag`` (``bound``: :mod:`.bound`)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from glasstwin.cli.common import (
    JsonOpt,
    RecipeArg,
    compile_scene,
    emit_json,
    load,
    out,
    progress,
    warn,
)
from glasstwin.errors import GlasstwinError


def validate(recipe: RecipeArg, json_out: JsonOpt = False) -> None:
    """Check a recipe without building it: one line per problem, exit code 2 if any.

    Warnings (exit code 0) name what is valid but probably not meant, such as a cruise speed that no
    move of the layout is long enough to reach, a glass mass far from what its size and thickness weigh, or a slot
    valve that the sheet's sag on the fork does not fit.
    """
    from glasstwin.runs.warnings import recipe_warnings
    from glasstwin.scene.geometry import compute_geometry

    r = load(recipe)
    warnings = recipe_warnings(r, compute_geometry(r))
    if json_out:
        emit_json({"valid": True, "name": r.name, "chambers": len(r.chambers), "steps": r.n_steps, "warnings": warnings})
        return
    out.print(f"[green]ok[/green] {recipe}: '{r.name}', {len(r.chambers)} chambers, {r.n_steps} process step(s)")
    for w in warnings:
        warn(w)


def schema() -> None:
    """Print the recipe JSON Schema (for editor completion, e.g. yaml-language-server)."""
    from glasstwin.recipe import Recipe

    sys.stdout.write(json.dumps(Recipe.model_json_schema(), indent=2) + "\n")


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

    scene = compile_scene(recipe)
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        output.write_text(scene.xml, encoding="utf-8")
    except OSError as exc:
        raise GlasstwinError(f"-o: cannot write {output}: {exc}") from None
    info = summary(scene)
    info["scene"] = str(output)
    if png is not None:
        from glasstwin.scene.render import render_png

        try:
            render_png(scene, png)
        except OSError as exc:
            raise GlasstwinError(f"--png: cannot write {png}: {exc}") from None
        info["png"] = str(png)
    if json_out:
        emit_json(info)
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


SpacingOpt = Annotated[
    float | None,
    typer.Option(
        "--spacing-mm",
        help="Largest grid interval of the plate model in mm (finer: slower). Default: 80, or 1/20 of a shorter side.",
    ),
]
ReferenceOpt = Annotated[
    bool,
    typer.Option(
        "--reference",
        help="Also run each support layout as a MuJoCo flex sheet that bends and stretches (slow: seconds to a minute "
        "each) and give the ratio of the sags.",
    ),
]


def sag(recipe: RecipeArg, spacing_mm: SpacingOpt = None, reference: ReferenceOpt = False, json_out: JsonOpt = False) -> None:
    """How the recipe's glass bends on the fork's pads and on each station's pins: sag, stress, ringing.

    The sheet is a thin plate with stretching (docs/physics.md) resting on the supports, which push only and
    let it slide. Per support layout: the largest sag (and what linear plate theory would say), the largest
    stress beside the glass's strength (glass.strength_mpa, from its flaw), the contact stress where the pads or
    pins push it (their force's point-load stress added to the grid's), the first natural frequencies about the
    rest, the supports it lifts off and the largest support force. Clearance: how far the sheet on the
    fork clears the pins as a put brings it in, and the sheet on the pins clears the tines as a get slides them
    under it (the lift's 20 mm margin less the sag; negative: they touch). Below the table: the least slot valve
    opening the sheet on its fork passes without a touch, and the least cassette pitch the fork fits in on each
    pin layout (chambers[].slot_mm, chambers[].cassette_pitch_mm).
    """
    from glasstwin.bending.on_supports import sag_report, supports_of

    if spacing_mm is not None and not spacing_mm > 0:
        raise GlasstwinError(f"--spacing-mm {spacing_mm:g}: expected a positive spacing")
    r = load(recipe)
    with progress(json_out, unit="solves") as bar:
        task = bar.add_task("sag", total=len(supports_of(r)) * (2 if reference else 1))

        def step(text: str) -> None:
            bar.update(task, description=text)
            bar.advance(task)

        rep = sag_report(r, spacing_mm, reference, progress=step)
    if json_out:
        emit_json(rep)
        return
    w, length, t = rep["glass_mm"]
    table = Table(title=f"{r.name}: {w:g} x {length:g} x {t:g} mm glass (glasstwin.bending, docs/physics.md)")
    columns = (
        "support",
        "points",
        "grid",
        "sag mm",
        "linear mm",
        "stress MPa",
        "contact MPa",
        "of strength",
        "modes Hz",
        "lifted off",
    )
    for column in (*columns, "clearance mm"):
        table.add_column(column, justify="left" if column == "support" else "right")
    if reference:
        table.add_column("flex sag mm", justify="right")
    for row in rep["supports"]:
        cells = [
            row["support"],
            str(row["points"]),
            f"{row['grid'][0]} x {row['grid'][1]}",
            f"{row['max_sag_mm']:.2f}",
            f"{row['linear_sag_mm']:.2f}",
            f"{row['max_stress_mpa']:.1f}",
            f"{row['contact_stress_mpa']:.1f}",
            f"{100 * max(row['stress_of_strength'], row['contact_of_strength']):.0f} %",
            ", ".join(f"{f:.1f}" for f in row["modes_hz"]),
            str(row["lifted_off"]),
            f"{row['clearance_mm']:.1f}" if row["clearance_mm"] >= 0 else f"[red]{row['clearance_mm']:.1f}[/red]",
        ]
        if reference:
            ref = row["reference"]
            cells.append(f"{ref['max_sag_mm']:.2f} ({ref['model_over_reference']:.2f} x)")
        table.add_row(*cells)
    out.print(table)
    fork, *stages = rep["supports"]
    pitches = [f"the pins of {r['support'].removeprefix('stage ')} at {r['min_cassette_pitch_mm']:.1f} mm" for r in stages]
    out.print(
        f"At rest the sheet on its fork passes a slot valve of {fork['min_slot_mm']:.1f} mm or more without a touch (its "
        f"ringing needs more), and the fork fits a cassette's pitch from {'; '.join(pitches)} (docs/physics.md)."
    )
