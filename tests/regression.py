"""The cell's behaviour on every shipped layout under every scripted dispatcher, as a fingerprint.

``python -m tests.regression --write`` stores the fingerprints in ``tests/data/regression.json.gz`` (``--add NAME ...``
measures only a layout added since and adds it);
``tests/test_regression.py`` runs the same cells and compares. A refactoring of the cell model must
leave every fingerprint as it is: the same events (a digest of the whole log), deliveries and losses,
on the physics engine and on the timed engine. The timed runs use the calibration stored beside the
fingerprints, so the comparison needs no physics calibration; ``test_regression`` checks separately
that a calibration measured now is the stored one.
"""

from __future__ import annotations

import argparse
import gzip
import hashlib
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BASELINE = ROOT / "tests" / "data" / "regression.json.gz"
POLICIES = ("fab-rule", "backward", "swap", "fetch-ahead", "least-slack", "random")
PHYSICS_S = 240.0  # simulated seconds per physics run (all dispatchers of a layout in one batch)
TIMED_S = 3600.0  # simulated seconds per timed run
CALIBRATION_HOURS = 0.05


def digest(events: list[dict]) -> str:
    return hashlib.sha256(json.dumps(events, sort_keys=True, default=str).encode()).hexdigest()[:16]


def fingerprint(cell, c: int) -> dict:
    counters = {name: int(getattr(cell.counters, name)[c]) for name in vars(cell.counters)}
    return {"events": digest(cell.events[c]), "n_events": len(cell.events[c]), "counters": counters}


def run_layout(scene, engine: str, horizon_s: float, calibration=None) -> dict[str, dict]:
    """Every dispatcher of :data:`POLICIES` in its own cell of one batch, for ``horizon_s``."""
    from glasstwin.engines import make_cell
    from glasstwin.policies import SCRIPTED, make_random

    policies = [SCRIPTED[p] if p != "random" else make_random(1) for p in POLICIES]
    cell = make_cell(scene, len(policies), engine=engine, nthread=0, calibration=calibration)
    cell.reset(seed=3)
    while True:
        ids = np.flatnonzero((cell.time < horizon_s) & ~cell.fault)
        if len(ids) == 0:
            break
        cell.step(np.array([policies[c](cell, int(c)) for c in ids]), ids=ids)
        cell.check_conservation()
    return {p: fingerprint(cell, c) for c, p in enumerate(POLICIES)}


def layouts() -> list[Path]:
    return sorted((ROOT / "layouts").glob("*.yaml"))


def measure(paths: list[Path] | None = None, calibrations: dict[str, str] | None = None) -> dict:
    """Fingerprints of each layout; ``calibrations`` (layout name to JSON) skips measuring them."""
    from glasstwin.engines.calibration import Calibration, measure_calibration
    from glasstwin.scene.compiler import compile_recipe
    from glasstwin.scene.loading import load_recipe

    out = {}
    for path in paths or layouts():
        scene = compile_recipe(load_recipe(path))
        if calibrations is not None:
            cal = Calibration.from_json(calibrations[path.stem])
        else:
            cal = measure_calibration(scene, hours_per_run=CALIBRATION_HOURS)
        out[path.stem] = {
            "physics": run_layout(scene, "physics", PHYSICS_S),
            "timed": run_layout(scene, "timed", TIMED_S, calibration=cal),
            "calibration": cal.to_json(),
        }
    return out


def measure_engine(path: Path, engine: str, calibration_json: str | None = None) -> dict[str, dict]:
    """One layout's fingerprints on one engine (the timed engine under the given calibration)."""
    from glasstwin.engines.calibration import Calibration
    from glasstwin.scene.compiler import compile_recipe
    from glasstwin.scene.loading import load_recipe

    scene = compile_recipe(load_recipe(path))
    if engine == "timed":
        return run_layout(scene, "timed", TIMED_S, calibration=Calibration.from_json(calibration_json))
    return run_layout(scene, engine, PHYSICS_S)


def load() -> dict:
    return json.loads(gzip.decompress(BASELINE.read_bytes()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help=f"store the fingerprints in {BASELINE.relative_to(ROOT)}")
    parser.add_argument(
        "--add", nargs="+", metavar="LAYOUT", help="measure only these layouts (by name) and add them to the stored fingerprints"
    )
    args = parser.parse_args()
    if args.add:
        data = load()
        data.update(measure([ROOT / "layouts" / f"{name}.yaml" for name in args.add]))
    else:
        data = measure()
    text = json.dumps(data, sort_keys=True)
    if args.write:
        BASELINE.write_bytes(gzip.compress(text.encode(), mtime=0))
    for name, d in data.items():
        print(name, {e: {p: v["counters"]["delivered"] for p, v in d[e].items()} for e in ("physics", "timed")})


if __name__ == "__main__":
    main()
