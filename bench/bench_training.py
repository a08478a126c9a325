"""Training benchmark: the user's commands, timed, in one table.

For each layout and training seed: ``glasstwin train LAYOUT --config CONFIG --minutes M --seed S --json``,
then ``glasstwin eval LAYOUT --policy RUN/brain.onnx --hours H --seeds N --json`` on the physics engine
(the brain through onnxruntime beside every scripted heuristic, the same seeds, 95 % intervals).
One row per (layout, configuration, seed): wall minutes, decisions trained, the brain's fraction of the
ceiling, the best scripted policy's (no glass lost), their ratio, the glass the brain lost, and the
issue's target, min(1.05 x best scripted, 0.98 x the ceiling) in glass/h, with whether the brain met it
(where chambers fail, against the ceiling of the evaluation seeds' own faults: ``target_per_h``).

With ``--robustness``, each brain is also evaluated on the recipe with every process time scaled by
0.8 and by 1.2 (the brain reused unchanged, as after a recipe change), beside the heuristics on the same
variant; the row gets the brain's fraction of that variant's ceiling and its ratio to the best heuristic there.
The evaluation seeds (1000 + i) are never training seeds.

The scripted policies are evaluated once per (recipe, hours, seeds) in an ``OUT``: a later row on the same
layout (another configuration or training seed) runs only its brain and copies their rows from the earlier
row's ``eval.json`` (named in its ``baselines_from``); each ``eval.json`` keeps the recipe's digest for that.

Rows are appended to ``OUT/results.jsonl`` as they finish; a row already there (the same layout, seed,
budget, evaluation, and a run trained with the same configuration, every field the same) is not run
again, so a killed benchmark started again with the same ``--out`` continues, and an edited configuration
gets rows of its own (its run folder names the configuration's digest).

Usage:
  python bench/bench_training.py --layout extension --config train/from_scratch.yaml --minutes 10 --seeds 1 2 3
  python bench/bench_training.py --layout basic --config train/from_scratch.yaml --minutes 2 --seeds 1 2 3
  python bench/bench_training.py --layout faults --config train/recommended.yaml --minutes 30 --eval-hours 2 --eval-seeds 5
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
GLASSTWIN = [sys.executable, "-m", "glasstwin"]


def run_json(cmd: list[str]) -> dict:
    """Run a glasstwin command from the repository root and read its ``--json`` output."""
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({done.returncode}): {done.stderr[-2000:]}")
    return json.loads(done.stdout)


EVAL_SEED = 1000  # evaluation seeds start here: never a training seed


def recipe_sha256(recipe: str) -> str:
    """The recipe file's digest: scripted figures are reused only for the very same recipe."""
    return hashlib.sha256(Path(recipe).read_bytes()).hexdigest()


def _eval(recipe: str, brain: str, hours: float, seeds: int, baselines: tuple[list[dict], str] | None = None) -> dict:
    """The brain beside every scripted heuristic on the physics engine, the same seeds.

    ``baselines`` (the rows and the ``eval.json`` they came from) are an earlier evaluation's scripted
    rows for the same recipe, hours and seeds: a scripted policy runs the same on every seed whatever
    brain it is compared with, so only the brain is run and the heuristics' rows are copied.
    """
    cmd = [*GLASSTWIN, "eval", recipe, "--policy", brain, "--hours", str(hours), "--seeds", str(seeds)]
    cmd += ["--workers", str(os.cpu_count() or 1)]  # the runs side by side: the same figures, sooner
    if baselines is not None:
        cmd.append("--no-baselines")
    ev = run_json([*cmd, "--seed", str(EVAL_SEED), "--engine", "physics", "--json"])
    ev["recipe_sha256"] = recipe_sha256(recipe)
    if baselines is not None:
        ev["baselines"], ev["baselines_from"] = baselines
    clean = [b for b in ev["baselines"] if b["lost"] == 0] or ev["baselines"]
    best = max(clean, key=lambda b: b["throughput_per_h"])
    ev["best"] = best
    ev["ratio"] = ev["brain"]["throughput_per_h"] / best["throughput_per_h"] if best["throughput_per_h"] > 0 else float("inf")
    if baselines is not None:  # as glasstwin eval gives them: against the best scripted policy that lost no glass
        clean_per_h = [b["throughput_per_h"] for b in ev["baselines"] if b["lost"] == 0]
        ev["best_scripted_per_h"] = max(clean_per_h, default=None)
        ev["brain_vs_best_scripted"] = ev["brain"]["throughput_per_h"] / max(clean_per_h) if clean_per_h else None
    return ev


def _digest(fields: dict) -> str:
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()


def config_digest(config: str | Path) -> str:
    """The digest of the configuration as the trainer reads it (defaults filled in, comments ignored)."""
    from glasstwin.training.config import load_train_config

    return _digest(load_train_config(config).model_dump())


def trained_with(row: dict, digest: str) -> bool:
    """Whether the row's run was trained with the configuration of this ``digest``: its stored ``config.yaml``
    holds every field with the same value. A run whose stored configuration lacks a field was trained by
    code without it, which may not have done what the field's default does, so it does not count."""
    stored = Path(row["run"]) / "config.yaml"
    if not stored.exists():
        return False
    return _digest(yaml.safe_load(stored.read_text())) == digest


def earlier_baselines(
    done: list[dict], layout: str, recipe: str, hours: float, seeds: int, policies: set[str]
) -> tuple[list[dict], str] | None:
    """The scripted rows of an earlier row of this benchmark on the same recipe, hours and seeds, if any,
    and only if they hold every scripted dispatcher of ``policies`` (a dispatcher added since runs again)."""
    sha = recipe_sha256(recipe)
    for r in reversed(done):
        f = Path(r["run"]) / "eval.json"
        if (r["layout"], r["eval_hours"], r["eval_seeds"]) != (layout, hours, seeds) or not f.exists():
            continue
        ev = json.loads(f.read_text())
        ran = {b["policy"] for b in ev["baselines"]}
        if ev.get("recipe_sha256") == sha and ev.get("seeds") == seeds and ev.get("hours") == hours and policies <= ran:
            return ev["baselines"], str(f)
    return None


def open_results(out: Path) -> tuple[Path, list[dict]]:
    """``OUT/results.jsonl`` and the rows already in it (a benchmark started again skips them)."""
    out.mkdir(parents=True, exist_ok=True)
    results_file = out / "results.jsonl"
    done = [json.loads(line) for line in results_file.read_text().splitlines()] if results_file.exists() else []
    return results_file, done


def append_result(results_file: Path, row: dict) -> None:
    """Add one finished row to ``results.jsonl`` (one JSON object per line)."""
    with results_file.open("a") as f:
        f.write(json.dumps(row) + "\n")


def scaled_recipe(recipe: str, scale: float, folder: Path) -> str:
    """The recipe with every process time (and its clips) multiplied by ``scale``."""
    data = yaml.safe_load(Path(recipe).read_text())
    for ch in data["chambers"]:
        for key in ("process_time_s", "process_time_min_s", "process_time_max_s"):
            if ch.get(key) is not None:
                ch[key] = round(ch[key] * scale, 6)
        if ch.get("role", "process") == "process" and ch.get("process_time_s") is None:
            ch["process_time_s"] = 30.0 * scale  # the recipe default
    data["name"] = f"{data['name']}-x{scale:g}"
    path = folder / f"{data['name']}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def variant_row(ev: dict) -> dict:
    """One evaluation (``_eval``) as a row of the robustness table: the brain against the best heuristic."""
    return {
        "brain_fraction": ev["brain"]["fraction_of_bound"],
        "brain_lost": ev["brain"]["lost"],
        "best_scripted": ev["best"]["policy"],
        "best_scripted_fraction": ev["best"]["fraction_of_bound"],
        "ratio": ev["ratio"],
    }


def robustness_rows(recipe: str, brain_file: str, eval_hours: float, eval_seeds: int) -> dict:
    """The brain, unchanged, on the recipe with every process time at 0.8x and 1.2x, beside the heuristics."""
    robust = {}
    with tempfile.TemporaryDirectory() as tmp:
        for scale in (0.8, 1.2):
            v = _eval(scaled_recipe(recipe, scale, Path(tmp)), brain_file, eval_hours, eval_seeds)
            robust[f"x{scale:g}"] = variant_row(v)
    return robust


def bench_one(
    layout: str,
    config: str,
    minutes: float,
    seed: int,
    eval_hours: float,
    eval_seeds: int,
    out: Path,
    robustness: bool,
    done: list[dict],
) -> dict:
    recipe = str(ROOT / "layouts" / f"{layout}.yaml")
    run = out / f"{layout}-{Path(config).stem}-{config_digest(config)[:8]}-seed{seed}"
    t0 = time.perf_counter()
    cmd = [*GLASSTWIN, "train", recipe, "--config", config, "--out", str(run), "--minutes", str(minutes), "--seed", str(seed)]
    if (run / "checkpoints" / "last.pt").exists() or (run / "members").is_dir():  # killed with the benchmark: resume it
        cmd = [*GLASSTWIN, "train", recipe, "--out", str(run), "--resume", "--minutes", str(minutes)]
    train = run_json([*cmd, "--json"])
    wall_s = time.perf_counter() - t0
    brain_file = str(run / "brain.onnx")
    from glasstwin.policies import scripted_for
    from glasstwin.scene.loading import load_recipe

    scripted = set(scripted_for(load_recipe(recipe).robot.arms))
    reused = earlier_baselines(done, layout, recipe, eval_hours, eval_seeds, scripted)
    ev = _eval(recipe, brain_file, eval_hours, eval_seeds, reused)
    (run / "eval.json").write_text(json.dumps(ev, indent=1))  # every policy's figures, for the record
    brain, best = ev["brain"], ev["best"]
    robust = robustness_rows(recipe, brain_file, eval_hours, eval_seeds) if robustness else {}
    return {
        "layout": layout,
        "config": config,
        "seed": seed,
        "minutes_budget": minutes,
        "wall_min": wall_s / 60.0,
        "train_wall_min": train["wall_s"] / 60.0,
        "decisions": train["decisions"],
        "sim_hours_trained": train["sim_hours_trained"],
        "engines": train["engines"],
        "bound_per_h": ev["bound_per_h"],
        # Where chambers fail: the mean over the evaluation seeds of each seed's own-faults ceiling.
        "realised_bound_per_h": ev.get("realised_bound_per_h"),
        "brain_fraction_of_realised": brain.get("fraction_of_realised_bound"),
        "eval_hours": eval_hours,
        "eval_seeds": eval_seeds,
        "brain_per_h": brain["throughput_per_h"],
        "brain_fraction": brain["fraction_of_bound"],
        "brain_fraction_ci95": brain.get("fraction_of_bound_ci95", 0.0),
        "brain_lost": brain["lost"],
        "best_scripted": best["policy"],
        "best_scripted_fraction": best["fraction_of_bound"],
        "best_scripted_fraction_ci95": best.get("fraction_of_bound_ci95", 0.0),
        "ratio": ev["ratio"],
        "baselines_from": ev.get("baselines_from"),
        "process_time_scaled": robust,
        "run": str(run),
    }


def target_per_h(row: dict) -> float:
    """The issue's target for a brain: min(1.05 x the best scripted policy, 0.98 x the ceiling), in glass/h.

    Where chambers fail the ceiling is the evaluation seeds' own (``realised_bound_per_h``): the
    expected-value ceiling is out of reach on seeds with more faults than the expectation and below
    what a policy delivers on seeds with fewer (docs/bound.md).
    """
    best_per_h = row["best_scripted_fraction"] * row["bound_per_h"]
    ceiling_per_h = row.get("realised_bound_per_h") or row["bound_per_h"]
    return min(1.05 * best_per_h, 0.98 * ceiling_per_h)


def target_met(row: dict) -> bool:
    return row["brain_per_h"] >= target_per_h(row) and row["brain_lost"] == 0


def table(rows: list[dict]) -> str:
    head = "| layout | configuration | seed | wall min | decisions | brain % of ceiling | best scripted | ratio | brain lost |"
    head += " target glass/h | brain glass/h | met |"
    lines = [head, "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['layout']} | {Path(r['config']).name} | {r['seed']} | {r['wall_min']:.1f} | {r['decisions'] / 1e6:.2f} M | "
            f"{100 * r['brain_fraction']:.1f} ± {100 * r['brain_fraction_ci95']:.1f} | "
            f"{r['best_scripted']} {100 * r['best_scripted_fraction']:.1f} | {r['ratio']:.3f} | {r['brain_lost']} | "
            f"{target_per_h(r):.2f} | {r['brain_per_h']:.2f} | {'yes' if target_met(r) else 'no'} |"
        )
    robust = [r for r in rows if r.get("process_time_scaled")]
    if robust:
        lines += [
            "",
            "| layout | seed | process times | brain % of ceiling | best scripted | ratio | brain lost |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in robust:
            nominal = {"brain_fraction": r["brain_fraction"], "best_scripted": r["best_scripted"], "ratio": r["ratio"]}
            nominal |= {"best_scripted_fraction": r["best_scripted_fraction"], "brain_lost": r["brain_lost"]}
            for name, v in {"x1 (trained)": nominal, **r["process_time_scaled"]}.items():
                lines.append(
                    f"| {r['layout']} | {r['seed']} | {name} | {100 * v['brain_fraction']:.1f} | "
                    f"{v['best_scripted']} {100 * v['best_scripted_fraction']:.1f} | {v['ratio']:.3f} | {v['brain_lost']} |"
                )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layout", action="append", required=True, help="layout name under layouts/ (repeatable)")
    ap.add_argument("--config", default="train/from_scratch.yaml", help="training configuration")
    ap.add_argument("--minutes", type=float, default=10.0, help="wall-time budget of each training run")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3], help="training seeds, one run each")
    ap.add_argument("--eval-hours", type=float, default=1.0, help="simulated hours per evaluation seed (physics)")
    ap.add_argument("--eval-seeds", type=int, default=1, help="evaluation seeds (95 %% intervals when > 1)")
    ap.add_argument("--robustness", action="store_true", help="also evaluate at 0.8x and 1.2x the process times")
    ap.add_argument("--out", default="out/bench-training", help="folder for the runs and results.jsonl")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    out = (ROOT / a.out).resolve()
    results_file, done = open_results(out)
    rows = []
    for layout in a.layout:
        for seed in a.seeds:
            key = (layout, a.config, seed, a.minutes, a.eval_hours, a.eval_seeds)
            fields = ("layout", "config", "seed", "minutes_budget", "eval_hours", "eval_seeds")
            digest = config_digest(ROOT / a.config)  # an edited configuration is a new row
            old = [r for r in done if tuple(r[f] for f in fields) == key and trained_with(r, digest)]
            if old:
                r = old[-1]
                if a.robustness and not r.get("process_time_scaled"):  # the brain exists: evaluate it, do not retrain
                    recipe = str(ROOT / "layouts" / f"{layout}.yaml")
                    r["process_time_scaled"] = robustness_rows(
                        recipe, str(Path(r["run"]) / "brain.onnx"), a.eval_hours, a.eval_seeds
                    )
                    append_result(results_file, r)
                rows.append(r)
                continue
            r = bench_one(layout, a.config, a.minutes, seed, a.eval_hours, a.eval_seeds, out, a.robustness, done)
            append_result(results_file, r)
            rows.append(r)
            done.append(r)
            if not a.json:
                print(table([r]).splitlines()[-1], flush=True)
    print(json.dumps(rows, indent=2) if a.json else "\n" + table(rows))
    print(f"\ncpu count {os.cpu_count()}", file=sys.stderr)


if __name__ == "__main__":
    main()
