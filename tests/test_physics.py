"""Physical soundness: glass at rest stays put; glass on a turning hand slips where friction says."""

import math

import numpy as np
import pytest

from glasstwin.engines.physics import PhysicsCell as CellBatch
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import load_recipe, parse_recipe_text
from tests.conftest import ROOT

BASIC = (
    "name: slip\nrobot: {{arms: 1, rotation_speed_dps: {v}, rotation_accel_dps2: {a}}}\n"
    "glass: {{friction: {mu}}}\nchambers: [{{name: LD, role: loader}}, {{name: ULD, role: unloader}}]\n"
)


def _hold(cell: CellBatch, seconds: float) -> None:
    n = int(seconds / cell.dt)
    cell._run_plans(
        {0: __import__("glasstwin.engines.physics", fromlist=["_Plan"])._Plan(np.repeat(cell.target[0][None], n, 0))},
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


def _turn(mu: float, speed_dps: float, grip: str = "stick_slip") -> CellBatch:
    """Pick a glass up at the loader and turn it to the unloader, accelerating to cruise in 0.5 s."""
    text = BASIC.format(v=speed_dps, a=2 * speed_dps, mu=mu) + f"physics: {{grip: {grip}}}\n"
    cell = CellBatch(compile_recipe(parse_recipe_text(text)[0]), 1, nthread=1)
    cell.step([cell.actions.get(0)])
    cell.step([cell.actions.rotate(cell.unloader)])
    return cell


def _slipped(cell: CellBatch) -> bool:
    return bool(cell.counters.slipped[0] or cell.counters.broken[0] or cell.counters.dropped[0])


def _speed_for_demand_dps(demand_m_s2: float, scene) -> float:
    """The cruise speed at which the test's turn asks ``demand_m_s2`` of friction (the mu g formula).

    At the end of the ramp (alpha = 2 w) the glass at radius r needs r alpha tangentially, r w^2
    centripetally and, since it turns with the turret, a torque I alpha about its centre, worth
    (I / m) alpha / r_pad at the pads. Solve (r^2 + k^2) alpha^2 + r^2 w^4 = demand^2 for w.
    """
    r = scene.geometry.r_home_m
    pad = scene.model.geom("hand0_pad0").pos
    k = (scene.geometry.glass_l_m**2 + scene.geometry.glass_w_m**2) / 12 / math.hypot(pad[0], pad[1])
    b = 4 * (r * r + k * k)
    w2 = (-b + math.sqrt(b * b + 4 * r * r * demand_m_s2**2)) / (2 * r * r)
    return math.degrees(math.sqrt(w2))


@pytest.mark.parametrize("mu", [0.3, 0.6, 0.9])
def test_friction_holds_the_glass_below_mu_g_and_lets_go_above(mu):
    """Below the friction limit the glass stays put on the hand; the slip starts within 15 % of mu g."""
    scene = compile_recipe(parse_recipe_text(BASIC.format(v=90, a=180, mu=mu))[0])
    held = _turn(mu, _speed_for_demand_dps(0.8 * mu * 9.81, scene))
    assert not _slipped(held)
    assert 1e3 * held.carry_offset_m[0].max() < 0.5, "drift per turn under 0.5 mm at 0.8 mu g"
    assert not _slipped(_turn(mu, _speed_for_demand_dps(0.85 * mu * 9.81, scene)))
    assert _slipped(_turn(mu, _speed_for_demand_dps(1.15 * mu * 9.81, scene)))


def test_contact_only_grip_creeps_whatever_the_friction():
    """The measured reason for the weld: with friction contacts only, a turn well under mu g still moves
    the glass millimetres on the hand, about the same at any friction (docs/benchmarks.md)."""
    scene = compile_recipe(parse_recipe_text(BASIC.format(v=90, a=180, mu=0.6))[0])
    speed = _speed_for_demand_dps(0.5 * 0.6 * 9.81, scene)
    drift_mm = [1e3 * _turn(mu, speed, grip="contact").carry_offset_m[0].max() for mu in (0.6, 1.2)]
    assert min(drift_mm) > 1.0, drift_mm
    assert 1e3 * _turn(0.6, speed).carry_offset_m[0].max() < 0.5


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
    # Friction holds it (the stick-slip grip): it moves well under a millimetre, never to the pins.
    assert 0.0 < k["max_glass_offset_mm"] < 0.5, k["max_glass_offset_mm"]
    timed = run_policy(scene, get_policy("swap"), hours=0.05, engine="timed")["kpis"]
    assert timed["max_glass_offset_mm"] is None


def test_speed_is_a_controller_override():
    """Without an explicit acceleration the profile scales with the speed (acceleration = speed / ramp);
    an explicit acceleration wins; so the paper's rotation-speed split test shows losses at high speed."""
    from glasstwin.recipe.model import Robot

    assert Robot(rotation_speed_dps=200).speed_and_accel("rotation") == (200.0, 400.0)
    assert Robot(rotation_speed_dps=200, rotation_accel_dps2=180).speed_and_accel("rotation") == (200.0, 180.0)
    assert Robot(lift_speed_mm_s=300).speed_and_accel("lift") == (300.0, 1200.0)
    text = (ROOT / "layouts" / "basic.yaml").read_text()
    lost = {}
    for speed in (20, 2000):
        from glasstwin.policies import get_policy
        from glasstwin.runs.simulate import run_policy

        recipe = parse_recipe_text(text.replace("rotation_speed_dps: 90", f"rotation_speed_dps: {speed}"))[0]
        k = run_policy(compile_recipe(recipe), get_policy("backward"), hours=0.02)["kpis"]
        lost[speed] = (k["lost"], k["slipped"])
    assert lost[20] == (0, 0) and lost[2000][0] > 0, lost


def test_a_cruise_speed_no_move_reaches_is_warned():
    from glasstwin.motion import cruise_warnings

    fast = parse_recipe_text(BASIC.format(v=2000, a=180, mu=0.6))[0]
    scene = compile_recipe(fast)
    (w,) = cruise_warnings(fast.robot, scene.geometry)
    assert "robot.rotation_speed_dps = 2000 is never reached" in w and "robot.rotation_accel_dps2" in w
    ok = parse_recipe_text(BASIC.format(v=90, a=180, mu=0.6))[0]
    assert cruise_warnings(ok.robot, compile_recipe(ok).geometry) == []
    for name in ("basic", "extension", "two_step_cluster", "inline", "gen6"):
        r = load_recipe(ROOT / "layouts" / f"{name}.yaml")
        assert cruise_warnings(r.robot, compile_recipe(r).geometry) == [], name
