"""Commands that make a brain: ``train`` (PPO in the twin, with a progress bar) and ``export-brain``."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from glasstwin.cli.common import JsonOpt, RecipeArg, check_engine_option, emit_json, err, load, out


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
    use_ray: Annotated[
        bool,
        typer.Option(
            "--ray",
            help="Train a population's members (runner.population > 1) as Ray actors, each a CPU of its own, all at once: "
            "on a local Ray instance or the cluster of --ray-address (the members' folders must be on a disk the "
            "driver shares; pip install 'glasstwin[ray]'; docs/scale.md).",
        ),
    ] = False,
    ray_address: Annotated[
        str | None,
        typer.Option(
            "--ray-address",
            help="A Ray cluster's address (HOST:6379, or ray://HOST:10001 for Ray Client); implies --ray.",
        ),
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """Train the dispatching policy with PPO (rsl-rl) in the twin; write checkpoints, logs and the brain.

    The run folder gets config.yaml, recipe.yaml, checkpoints/{last,best}.pt, tb/ (TensorBoard:
    tensorboard --logdir runs), history.json, brain.onnx, brain.pt, brain.json and summary.json.
    """
    from glasstwin.training.population import make_trainer

    r = load(recipe)
    out_path = out_dir or Path("runs") / r.name
    if engine is not None:
        check_engine_option(engine)
    trainer = make_trainer(
        recipe,
        out_path,
        config,
        seed=seed,
        resume=resume,
        n_cells=cells,
        engine=engine,
        use_ray=use_ray or ray_address is not None,
        ray_address=ray_address,
    )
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
        emit_json(summary)
        return
    best = summary["best"]
    out.print(
        f"stopped after {summary['iterations']} iterations ({summary['stopped']}), {summary['sim_hours_trained']:.1f} "
        f"simulated h in {summary['wall_s'] / 60:.1f} min; best greedy evaluation: {best['throughput_per_h']:.2f} glass/h "
        f"= {100 * best['fraction_of_bound']:.1f} % of the bound, {best['lost']} lost (iteration {best['iteration']})"
    )
    g = summary["glass_in_training"]
    ratio = f"{g['delivered_per_lost']:g}:1" if g["delivered_per_lost"] is not None else "none lost"
    out.print(
        f"glass in training: {g['entered']:,} in, {g['delivered']:,} delivered, {g['lost']:,} lost "
        f"({g['broken']:,} broken, {g['dropped']:,} dropped), {g['inside']:,} inside a cell when its episode ended; "
        f"delivered:lost {ratio}"
    )
    e = summary["engines"]
    phases = ", ".join(f"{k} on {v}" for k, v in e.items() if v is not None)
    out.print(f"engines: {phases}; curves: {summary['curves']}")
    out.print(
        f"brain: {summary['brain']} (+ brain.pt, brain.json); evaluate: glasstwin eval {recipe} --policy {summary['brain']}"
    )


def export_brain_cmd(
    checkpoint: Annotated[Path, typer.Argument(help="A checkpoint: runs/NAME/checkpoints/last.pt or best.pt.")],
    out_dir: Annotated[Path | None, typer.Option("--out", help="Folder for the brain files (default: beside the run).")] = None,
    json_out: JsonOpt = False,
) -> None:
    """Write the brain (ONNX, TorchScript, JSON) from any checkpoint of a run."""
    from glasstwin.training.trainer import export_from_checkpoint

    sidecar = export_from_checkpoint(checkpoint, out_dir)
    if json_out:
        emit_json({"out": str(sidecar["out"]), "iteration": sidecar["trained"]["iteration"]})
        return
    out.print(f"wrote {sidecar['out']}/brain.onnx, brain.pt and brain.json (iteration {sidecar['trained']['iteration']})")
