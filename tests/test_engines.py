"""The two engines behind one cell model: the timed engine reproduces the physics engine's events.

For every shipped layout under every scripted policy, the action sequence the physics engine chose
is replayed on the timed engine: the event sequences must be the same and the throughputs agree
within 0.5 %. The full hour of every pair is marked slow (``pytest -m slow``); ``make test`` runs
0.05 h of the first layouts under the fab rule and swap, and the full hour of the default layout under swap.
"""

import dataclasses
import json

import gymnasium
import numpy as np
import pytest
from typer.testing import CliRunner

import glasstwin  # noqa: F401 - registers glasstwin/Cell-v0
from glasstwin.cli import app
from glasstwin.engines import make_cell
from glasstwin.engines.calibration import (
    DEFAULT_HOURS_PER_RUN,
    Calibration,
    cache_dir,
    calibration_hours,
    load_or_measure,
    motion_key_space,
    planned_durations,
    recipe_hash,
)
from glasstwin.errors import GlasstwinError
from glasstwin.metrics.kpis import kpis_from_events
from glasstwin.policies import SCRIPTED, get_policy
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import load_recipe, parse_recipe_text
from glasstwin.twin.observations import observe
from tests.conftest import LARGE_GLASS, LAYOUTS, ROOT

_SCENES: dict = {}


def _scene(name: str):
    if name not in _SCENES:
        _SCENES[name] = compile_recipe(load_recipe(ROOT / "layouts" / f"{name}.yaml"))
    return _SCENES[name]


def _replay(name: str, policy: str, hours: float):
    """Physics chooses; timed replays the same actions. Returns both cells."""
    scene = _scene(name)
    phys = make_cell(scene, 1, "physics", nthread=1)
    phys.reset(seed=0)
    choose = get_policy(policy)
    actions = []
    while phys.time[0] < hours * 3600.0:
        a = choose(phys, 0)
        actions.append(a)
        phys.step([a])
    timed = make_cell(scene, 1, "timed")
    timed.reset(seed=0)
    for a in actions:
        timed.step([a])
        timed.check_conservation()
    return phys, timed


def _agree(name: str, policy: str, hours: float) -> dict:
    """Replay and compare; returns the physics run's KPIs."""
    phys, timed = _replay(name, policy, hours)
    key = lambda e: (e["event"], e["glass"], e["chamber"], e["hand"])  # noqa: E731
    ep, et = [key(e) for e in phys.events[0]], [key(e) for e in timed.events[0]]
    first = next((i for i, (x, y) in enumerate(zip(ep, et, strict=False)) if x != y), None)
    assert ep == et, (len(ep), len(et), first, ep[first : first + 3] if first is not None else None)
    names = phys.chamber_names
    kp = kpis_from_events(phys.events[0], float(phys.time[0]), names, phys.H)
    kt = kpis_from_events(timed.events[0], float(timed.time[0]), names, timed.H)
    assert kp["delivered"] > 0
    assert abs(kt["throughput_per_h"] / kp["throughput_per_h"] - 1.0) < 0.005, (kp["throughput_per_h"], kt["throughput_per_h"])
    if name in HARD:  # random states the calibration's own streams did not visit: timed by the planner, counted
        # 1 % of the events with the default 0.25 h calibration; a shorter one (the tests' 0.1 h) meets fewer states.
        share = 0.01 * max(1.0, DEFAULT_HOURS_PER_RUN / calibration_hours())
        assert timed.uncalibrated[0] <= share * len(timed.events[0]), (timed.uncalibrated[0], len(timed.events[0]))
    else:
        assert timed.uncalibrated[0] == 0, "every action of a scripted run was measured in the calibration"
    return kp


HARD = ("extension_variable", "cleaning", "residency", "faults", "fab_mix")
LARGE = LARGE_GLASS  # their physics runs go under -m slow
PAIRS = [(p.stem, pol) for p in LAYOUTS for pol in SCRIPTED]
# make test: every deterministic layout under the fab rule (the backward sequence too on the one-hand basic
# layout, the swap sequence too on the default layout) for 0.05 h, and fab_mix (every source of variation at
# once) under least-slack for 0.1 h (it delivers nothing steady in 0.05 h); every pair runs for an hour under
# -m slow.
QUICK_PAIRS = [
    (n, p)
    for n, p in PAIRS
    if n not in HARD + LARGE and (p == "fab-rule" or (n, p) in (("basic", "backward"), ("extension", "swap")))
]
QUICK_PAIRS += [("fab_mix", "least-slack")]


@pytest.mark.parametrize(("name", "policy"), QUICK_PAIRS, ids=[f"{n}-{p}" for n, p in QUICK_PAIRS])
def test_timed_replays_physics_briefly(name, policy):
    _agree(name, policy, 0.1 if name == "fab_mix" else 0.05)


@pytest.mark.slow  # the default layout's quick pairs run in make test; the hour under -m slow
def test_timed_replays_physics_default_layout_one_hour():
    """The hour of physics also checks the swap sequence against its own cycle and the ceiling (the basic
    layout's backward sequence is checked so in test_cell)."""
    from glasstwin.metrics.bound import compute_bound

    k = _agree("extension", "swap", 1.0)
    assert k["broken"] == k["dropped"] == 0
    b = compute_bound(_scene("extension"))
    cycle = b["sequences"]["swap"]["per_h"]  # the sequence's own steady-state cycle
    assert abs(k["throughput_per_h"] / cycle - 1.0) < 0.02, (k["throughput_per_h"], cycle)
    assert k["throughput_per_h"] <= b["bound_per_h"] * 1.005, "no policy beats the ceiling"


@pytest.mark.slow
@pytest.mark.parametrize(("name", "policy"), PAIRS, ids=[f"{n}-{p}" for n, p in PAIRS])
def test_timed_replays_physics_one_hour(name, policy):
    _agree(name, policy, 1.0)


def cal_dt(scene) -> float:
    return float(scene.model.opt.timestep)


def test_calibration_is_cached_by_content_and_measured_values_match_the_planner():
    scene = _scene("extension")
    cal = load_or_measure(scene)
    path = cache_dir() / f"{recipe_hash(scene)}.json"
    assert path.exists()
    again = Calibration.from_json(path.read_text())
    np.testing.assert_array_equal(again.samples, cal.samples)
    cov = cal.coverage()
    assert cov["measured"] > 0 and cov["measured"] <= cov["keys"]
    # An action ends when the robot is in position: never before its planned profile ends (the planner is
    # the floor the ceiling uses), and a turn takes measurably longer than its profile.
    seen = ~np.isnan(cal.measured_s)
    planned = planned_durations(scene)
    assert (cal.measured_s[seen] >= planned[seen] - 1e-9).all()
    rotates = np.flatnonzero(seen[: motion_key_space(make_cell(scene, 1, "timed")).n_rotate])
    assert (cal.measured_s[rotates] > planned[rotates] + cal_dt(scene)).all()
    # A different recipe is a different entry.
    faster = scene.recipe.model_copy(update={"robot": scene.recipe.robot.model_copy(update={"rotation_speed_dps": 200.0})})
    assert recipe_hash(compile_recipe(faster)) != recipe_hash(scene)
    # So is a calibration of another length (the tests run 0.1 h per dispatcher, users 0.25 h by default).
    assert recipe_hash(scene, 0.25) != recipe_hash(scene, 0.1)
    assert cal.recipe_hash == recipe_hash(scene) == recipe_hash(scene, calibration_hours())
    assert cal.policies[: len(SCRIPTED)] == list(SCRIPTED)  # every scripted dispatcher's motions are in it


def test_a_calibration_of_other_dispatchers_is_another_entry(monkeypatch):
    """A table measured before a dispatcher existed lacks its motions: adding one changes the key."""
    scene = _scene("extension")
    before = recipe_hash(scene)
    monkeypatch.setitem(SCRIPTED, "another-rule", get_policy("swap"))
    assert recipe_hash(scene) != before


@pytest.mark.parametrize("name", ["two_step_cluster", "inline"])
def test_an_unmeasured_motion_takes_the_lag_of_its_kind(name):
    """A key no calibration run met is timed as the planner's profile plus the in-position lag of measured
    keys of its kind, not by the bare planner (which was shorter than every measurement, and learners on the
    timed engine favoured such keys). Held out, each measured key is predicted from the others."""
    scene = _scene(name)
    cal = load_or_measure(scene)
    space = motion_key_space(make_cell(scene, 1, "timed"))
    seen = np.flatnonzero(~np.isnan(cal.measured_s) & (cal.planned_s > 0))
    assert len(seen) > 10
    worst_planner = worst_estimate = 0.0
    for key in seen:
        held = np.array(cal.measured_s)
        held[key] = np.nan
        estimate = dataclasses.replace(cal, measured_s=held).durations(space)[key]
        worst_estimate = max(worst_estimate, abs(estimate - cal.measured_s[key]))
        worst_planner = max(worst_planner, abs(cal.planned_s[key] - cal.measured_s[key]))
    # The bare planner misses by a tenth of a second or more. The estimate hits: the lag is the same for
    # every key of a group (inline's turns include a travel along the track, so there it is per station pair).
    assert worst_planner >= 0.1, worst_planner
    assert worst_estimate <= 1e-9, worst_estimate
    # Measured keys keep their measurement, and a table with no measurement is the planner's.
    np.testing.assert_array_equal(cal.durations(space)[seen], cal.measured_s[seen])
    np.testing.assert_array_equal(Calibration.from_planner(scene).durations(space), cal.planned_s)


def test_a_bad_calibration_length_is_named(monkeypatch):
    monkeypatch.setenv("GLASSTWIN_CALIBRATION_HOURS", "soon")
    res = CliRunner().invoke(app, ["run", str(ROOT / "layouts" / "basic.yaml"), "--engine", "timed", "--hours", "0.01"])
    assert res.exit_code == 2, res.output
    assert "GLASSTWIN_CALIBRATION_HOURS" in res.output


def test_timed_engine_never_loses_glass_where_physics_does():
    fast = parse_recipe_text(
        "robot: {arms: 1, rotation_speed_dps: 500, rotation_accel_dps2: 2000}\n"
        "chambers: [{name: LD, role: loader}, {name: ULD, role: unloader}]\n"
    )[0]
    scene = compile_recipe(fast)
    from glasstwin.runs.simulate import run_policy

    phys = run_policy(scene, get_policy("backward"), hours=0.05)["kpis"]
    timed = run_policy(scene, get_policy("backward"), hours=0.05, engine="timed")["kpis"]
    assert phys["lost"] > 0 and timed["lost"] == 0
    assert timed["engine"] == "timed" and phys["engine"] == "physics"


@pytest.mark.parametrize("path", LAYOUTS, ids=[p.stem for p in LAYOUTS])
def test_timed_batched_random_conserves_glass_and_observes_finite(path):
    scene = compile_recipe(load_recipe(path))
    cal = Calibration.from_planner(scene) if path.stem in HARD + LARGE else None  # the rules under test, not the timing
    cell = make_cell(scene, 64, "timed", log_events=False, calibration=cal)
    rng = np.random.default_rng(0)
    for _ in range(300):
        mask = cell.valid_mask()
        obs = observe(cell, "compact", mask)
        assert np.isfinite(obs).all()
        cell.step((rng.random(mask.shape) * mask).argmax(axis=1))
        cell.check_conservation()
    # The timed engine breaks and drops nothing; scrap (residency, faults) is the cell's rule, not physics.
    assert cell.counters.delivered.sum() > 0
    assert cell.counters.broken.sum() == cell.counters.dropped.sum() == 0


def test_full_observation_on_timed_is_a_clear_error():
    cell = make_cell(_scene("basic"), 1, "timed")
    with pytest.raises(GlasstwinError, match="physics engine"):
        observe(cell, "full")


JITTER = ROOT / "layouts" / "extension.yaml"


@pytest.mark.parametrize("engine", ["timed", "physics"])
def test_gymnasium_registration_and_seeded_resets(engine):
    recipe = load_recipe(JITTER).model_copy(deep=True)
    recipe.line.input_jitter_s = 4.0
    # The planner's durations: this pins the registration and the seeding, not the timing (the replays do).
    cal = Calibration.from_planner(compile_recipe(recipe)) if engine == "timed" else None
    env = gymnasium.make("glasstwin/Cell-v0", recipe=recipe, engine=engine, episode_hours=0.05, calibration=cal)

    def trajectory(seed):
        obs, info = env.reset(seed=seed)
        rng = np.random.default_rng(0)
        out = [obs]
        for _ in range(40 if engine == "timed" else 15):
            mask = info["action_mask"].astype(bool)
            obs, r, term, trunc, info = env.step(int(rng.choice(np.flatnonzero(mask))))
            out.append(np.append(obs, [r, info["duration_s"]]))
            assert info["engine"] == engine
            if term or trunc:
                break
        return np.concatenate(out)

    a, b, c = trajectory(5), trajectory(5), trajectory(6)
    np.testing.assert_array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c), "another seed gives other arrivals"


def test_cli_engine_flag_and_json_key(tmp_path):
    runner = CliRunner()
    res = runner.invoke(app, ["run", str(ROOT / "layouts" / "basic.yaml"), "--engine", "timed", "--hours", "0.2", "--json"])
    assert res.exit_code == 0, res.output
    k = json.loads(res.stdout)
    assert k["engine"] == "timed" and k["lost"] == 0 and 0.97 < k["fraction_of_bound"] <= 1.0 + 1e-9
    bad = runner.invoke(app, ["run", str(ROOT / "layouts" / "basic.yaml"), "--engine", "turbo"])
    assert bad.exit_code == 2 and "engine" in bad.output
    rrd = tmp_path / "x.rrd"
    rec = runner.invoke(app, ["run", str(ROOT / "layouts" / "basic.yaml"), "--engine", "timed", "--rrd", str(rrd)])
    assert rec.exit_code == 2 and "physics" in rec.output and not rrd.exists()
