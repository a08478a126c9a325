"""Physical soundness: glass at rest stays put; glass on a turning hand slips where friction says."""

import math

import numpy as np
import pytest

from glasstwin.recipe.loading import load_recipe, parse_recipe_text
from glasstwin.scene.compiler import compile_recipe
from glasstwin.twin.engines.physics import PhysicsCell as CellBatch
from tests.conftest import ROOT

BASIC = (
    "name: slip\nrobot: {{arms: 1, rotation_speed_dps: {v}, rotation_accel_dps2: {a}}}\n"
    "glass: {{friction: {mu}}}\nchambers: [{{name: LD, role: loader}}, {{name: ULD, role: unloader}}]\n"
)


def _hold(cell: CellBatch, seconds: float) -> None:
    n = int(seconds / cell.dt)
    cell._run_plans(
        {0: __import__("glasstwin.twin.engines.physics", fromlist=["_Plan"])._Plan(np.repeat(cell.target[0][None], n, 0))},
        cell._new_terms(),
    )


@pytest.mark.parametrize("name", ["basic", "extension", "inline", "gen6"])
def test_glass_settles_on_every_stage_and_hand(name):
    scene = compile_recipe(load_recipe(ROOT / "layouts" / f"{name}.yaml"))
    cell = CellBatch(scene, 1, nthread=1, skip_idle=False)
    for k in range(cell.K):
        if cell.chamber_glass[0, k] < 0:
            cell.enter([0], k)
    cell.batch.forward()
    _hold(cell, 0.5)
    slots = np.flatnonzero(cell.glass_where[0] >= 0)
    before = np.stack([cell.qpos[0, cell.glass_qadr[g] : cell.glass_qadr[g] + 3].copy() for g in slots])
    _hold(cell, 2.0)
    after = np.stack([cell.qpos[0, cell.glass_qadr[g] : cell.glass_qadr[g] + 3] for g in slots])
    assert np.abs(after - before).max() < 1e-3
    z_rest = scene.geometry.stage_z_m + scene.geometry.glass_t_m / 2
    assert np.abs(after[:, 2] - z_rest).max() < 1e-3, "no penetration into the pins"
    # On each hand: pick the loader glass up and hold it still.
    for h in range(cell.H):
        cell2 = CellBatch(scene, 1, nthread=1, skip_idle=False)
        cell2.step([cell2.actions.get(h)])
        g = int(cell2.hand_glass[0, h])
        assert g >= 0
        _hold(cell2, 0.5)
        p0 = cell2.qpos[0, cell2.glass_qadr[g] : cell2.glass_qadr[g] + 3].copy()
        _hold(cell2, 2.0)
        p1 = cell2.qpos[0, cell2.glass_qadr[g] : cell2.glass_qadr[g] + 3]
        assert np.abs(p1 - p0).max() < 1e-3
        assert cell2.counters.broken[0] == cell2.counters.dropped[0] == 0


def _slips(mu: float, speed_dps: float) -> bool:
    recipe = parse_recipe_text(BASIC.format(v=speed_dps, a=2 * speed_dps, mu=mu))[0]
    cell = CellBatch(compile_recipe(recipe), 1, nthread=1)
    cell.step([cell.actions.get(0)])
    cell.step([cell.actions.rotate(cell.unloader)])
    return bool(cell.counters.slipped[0] or cell.counters.broken[0] or cell.counters.dropped[0])


def _threshold_dps(mu: float, speeds: list[float]) -> float:
    for v in speeds:
        if _slips(mu, v):
            return v
    return math.inf


def _formula_dps(mu: float, r: float) -> float:
    """Solve mu g = r sqrt(alpha^2 + w^4) with alpha = 2 w (the test's profile) for w."""
    g = 9.81
    # w^4 + 4 w^2 - (mu g / r)^2 = 0
    c = (mu * g / r) ** 2
    w2 = (-4 + math.sqrt(16 + 4 * c)) / 2
    return math.degrees(math.sqrt(w2))


def test_slip_threshold_follows_friction():
    r = compile_recipe(parse_recipe_text(BASIC.format(v=90, a=180, mu=0.5))[0]).geometry.r_home_m
    speeds = [40 * 1.15**i for i in range(16)]
    measured = {mu: _threshold_dps(mu, speeds) for mu in (0.25, 0.5)}
    predicted = {mu: _formula_dps(mu, r) for mu in measured}
    assert not _slips(0.5, 40), "a slow turn holds the glass"
    assert measured[0.5] > measured[0.25], measured
    for mu in measured:
        assert 0.6 * predicted[mu] <= measured[mu] <= 1.6 * predicted[mu], (mu, measured, predicted)


@pytest.mark.parametrize(("speed_dps", "accel_dps2"), [(90, 180), (450, 900)])
def test_a_motion_ends_in_position(speed_dps, accel_dps2):
    """After every rotate the turret is within its in-position window before the next extension starts."""
    text = (
        f"robot: {{arms: 1, rotation_speed_dps: {speed_dps}, rotation_accel_dps2: {accel_dps2}}}\n"
        "chambers: [{name: LD, role: loader}, {name: P1, role: process, process_time_s: 5}, {name: ULD, role: unloader}]\n"
    )
    recipe = parse_recipe_text(text)[0]
    cell = CellBatch(compile_recipe(recipe), 1, nthread=1)
    tol_rad = math.radians(recipe.robot.in_position_deg)
    for k in (1, 2, 0, 2, 1, 0):
        cell.step([cell.actions.rotate(k)])
        err = abs(float(cell.qpos[0, cell.q_theta] - cell.target[0, cell.act.theta]))
        assert err <= tol_rad, (k, err, tol_rad)
        assert abs(float(cell.qvel[0, cell.v_theta])) * 0.1 <= tol_rad
    assert not any(e["event"] == "in_position_timeout" for e in cell.events[0])


def test_glass_offset_on_the_hand_is_measured_and_reported():
    """run/eval report how far any glass moved on its hand between get and put (physics only)."""
    from glasstwin.policies import get_policy
    from glasstwin.runs.simulate import run_policy

    scene = compile_recipe(load_recipe(ROOT / "layouts" / "extension.yaml"))
    k = run_policy(scene, get_policy("swap"), hours=0.05)["kpis"]
    pins = scene.recipe.robot.guide_pin_clearance_mm
    # Today the glass creeps to the guide pins on a turn (the honest-figures issue); it cannot pass them.
    assert 0.0 < k["max_glass_offset_mm"] <= pins + 1.0, k["max_glass_offset_mm"]
    timed = run_policy(scene, get_policy("swap"), hours=0.05, engine="timed")["kpis"]
    assert timed["max_glass_offset_mm"] is None
