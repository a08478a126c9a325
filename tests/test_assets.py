"""The MJCF assets: each model compiles alone and in every shipped layout, the robot contract is
checked with the missing element named, the example third-party robot runs with no glass lost, the
meshes are what the script writes, and the installed package carries them."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tomllib
from fnmatch import fnmatch
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from glasstwin.cli import app
from glasstwin.errors import RecipeError
from glasstwin.policies import get_policy
from glasstwin.review.scene_to_rerun import HIDDEN_GROUP
from glasstwin.runs.simulate import run_policy
from glasstwin.scene.assets import SHIPPED_ROBOTS, assets_dir, robot_contract_problems, yaw_quat
from glasstwin.scene.compiler import compile_recipe
from glasstwin.scene.loading import load_recipe
from tests.conftest import LAYOUTS, ROOT

runner = CliRunner()

ASSETS = ROOT / "assets"
MODELS = (
    sorted(ASSETS.glob("robots/*.xml")) + sorted(ASSETS.glob("robots/examples/*.xml")) + sorted(ASSETS.glob("chambers/*.xml"))
)
ROBOTS = [*SHIPPED_ROBOTS, "examples/kestrel_gt2"]
KESTREL = ROOT / "layouts/examples/kestrel.yaml"


@pytest.mark.parametrize("path", MODELS, ids=lambda p: str(p.relative_to(ASSETS)))
def test_every_asset_compiles_alone_with_its_meshes(path):
    m = mujoco.MjModel.from_xml_path(str(path))
    assert m.nmesh >= 1
    visual = [g for g in range(m.ngeom) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
    # Meshes are drawn (groups 0-2), touch nothing and weigh nothing: the physics does not see them.
    assert visual and all(m.geom_group[g] < HIDDEN_GROUP and m.geom_contype[g] == m.geom_conaffinity[g] == 0 for g in visual)
    without = mujoco.MjSpec.from_file(str(path))
    for geom in list(without.geoms):
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH:
            without.delete(geom)
    bare = without.compile()
    assert bare.body_mass.tolist() == pytest.approx(m.body_mass.tolist())


def _with_robot(layout: Path, robot: str) -> dict:
    data = yaml.safe_load(layout.read_text())
    data.setdefault("robot", {})["model"] = robot
    return data


@pytest.mark.parametrize("layout", LAYOUTS, ids=lambda p: p.stem)
def test_every_robot_model_compiles_in_every_layout_it_fits(layout):
    """A robot fits a layout when it meets the contract for it; otherwise the problems name what is missing."""
    from glasstwin.recipe import Recipe
    from glasstwin.scene.assets import load_model, robot_model_path

    fitted = 0
    for robot in ROBOTS:
        recipe = Recipe.model_validate(_with_robot(layout, robot))
        problems = robot_contract_problems(load_model(robot_model_path(recipe), "robot"), recipe)
        if problems:
            assert all("'" in p for p in problems), problems  # each names an element
            with pytest.raises(RecipeError, match="robot.model"):
                compile_recipe(recipe)
            continue
        scene = compile_recipe(recipe)
        fitted += 1
        m = scene.model
        names = {m.body(b).name for b in range(m.nbody)}
        assert {c.name for c in recipe.chambers} <= names  # one chamber model per station, named after it
        assert all(f"{c.name}_pin{k}" in {m.geom(g).name for g in range(m.ngeom)} for c in recipe.chambers for k in range(4))
        assert m.nu == 2 * len(scene.names.joints)
        # Whatever the model wrote, each hand points where the recipe says and its fork's origin (the glass
        # centre at pad-top height) is at the fork's home radius and the hand's base height.
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        geo = scene.geometry
        for h in range(geo.n_hands):
            q = m.body(f"hand{h}").quat
            assert abs(abs(float(np.dot(q, yaw_quat(geo.hand_yaw_rad[h])))) - 1) < 1e-9, (robot, h, q)
            x, y, z = d.body(f"hand{h}_fork").xpos
            assert math.hypot(x, y) == pytest.approx(geo.r_home_m, abs=1e-9) and z == pytest.approx(
                geo.hand_base_z_m[h], abs=1e-9
            )
    assert fitted >= 1


def test_default_models_follow_placement_and_hands():
    from glasstwin.scene.assets import default_robot

    expected = {"basic": "one_hand", "extension": "two_stacked", "two_step_cluster": "two_opposed", "inline": "inline_track"}
    for name, robot in expected.items():
        assert default_robot(load_recipe(ROOT / f"layouts/{name}.yaml")) == robot


def test_an_inline_cell_with_one_hand_drops_the_track_robots_second_hand():
    data = yaml.safe_load((ROOT / "layouts/inline.yaml").read_text())
    data["robot"]["arms"] = 1
    from glasstwin.recipe import Recipe

    scene = compile_recipe(Recipe.model_validate(data))
    m = scene.model
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "hand1") == -1
    assert sorted(m.actuator(i).name for i in range(m.nu)) == sorted(scene.names.actuators)
    res = run_policy(scene, get_policy("fab-rule"), 0.05)
    assert res["kpis"]["delivered"] >= 1 and res["kpis"]["lost"] == 0


def _broken_model(tmp_path: Path, edit) -> Path:
    """A copy of the shipped one-hand robot with ``edit`` applied to its text, meshes beside it."""
    text = (ASSETS / "robots/one_hand.xml").read_text().replace('meshdir="../meshes"', f'meshdir="{ASSETS / "meshes"}"')
    path = tmp_path / "robot.xml"
    path.write_text(edit(text))
    recipe = tmp_path / "cell.yaml"
    data = yaml.safe_load((ROOT / "layouts/basic.yaml").read_text())
    data["robot"]["model"] = "robot.xml"  # relative to the recipe's folder
    recipe.write_text(yaml.safe_dump(data))
    return recipe


BREAKS = {  # what is changed in a copy of the shipped one-hand model -> what the message must name
    "missing-joint": ('name="hand0_extend" type="slide"', 'name="arm_extend" type="slide"', "joint 'hand0_extend' is missing"),
    "missing-site": ('<site name="hand0_presence_site"', '<site name="glass_sensor"', "site 'hand0_presence_site' is missing"),
    "wrong-joint-type": ('name="theta" type="hinge"', 'name="theta" type="slide"', "joint 'theta' must be a hinge joint"),
    "wrong-servo": (
        '<velocity name="hand0_lift_vel"',
        '<position name="hand0_lift_vel"',
        "actuator 'hand0_lift_vel' must be a velocity servo",
    ),
    "wrong-geom-type": ('name="hand0_pad2" type="sphere"', 'name="hand0_pad2" type="box"', "geom 'hand0_pad2' must be a sphere"),
    "missing-mesh": ('file="turret.obj"', 'file="no_such.obj"', "mesh 'turret': file not found"),
    "bad-xml": ("<worldbody>", "<worldbody", "not valid MJCF"),
}


@pytest.mark.parametrize("case", BREAKS)
def test_a_user_model_that_breaks_the_contract_is_refused_with_the_name(tmp_path, case):
    old, new, named = BREAKS[case]
    assert old in (ASSETS / "robots/one_hand.xml").read_text()
    recipe = _broken_model(tmp_path, lambda text: text.replace(old, new))
    for command in (["validate", str(recipe)], ["build-layout", str(recipe), "-o", str(tmp_path / "s.xml")]):
        r = runner.invoke(app, command)
        assert r.exit_code == 2, (r.output, r.exception)
        assert named in r.output and "robot.model" in r.output and "Traceback" not in r.output, r.output


def test_a_model_with_a_track_in_a_cluster_cell_and_a_missing_file_are_refused(tmp_path):
    data = yaml.safe_load((ROOT / "layouts/extension.yaml").read_text())
    data["robot"]["model"] = "inline_track"
    path = tmp_path / "cell.yaml"
    path.write_text(yaml.safe_dump(data))
    r = runner.invoke(app, ["validate", str(path)])
    assert r.exit_code == 2 and "joint 'travel' is a linear track" in r.output, r.output
    data["robot"]["model"] = "nowhere/robot.xml"
    path.write_text(yaml.safe_dump(data))
    r = runner.invoke(app, ["validate", str(path)])
    assert r.exit_code == 2 and "robot model file not found" in r.output and "nowhere" in r.output, r.output


def test_the_example_third_party_robot_runs_a_scripted_policy_with_no_glass_lost():
    recipe = load_recipe(KESTREL)
    assert Path(recipe.robot.model).is_absolute() and Path(recipe.robot.model).is_file()
    scene = compile_recipe(recipe)
    assert scene.model.geom("kestrel_column").type == mujoco.mjtGeom.mjGEOM_MESH
    k = run_policy(scene, get_policy("swap"), 0.25)["kpis"]
    assert k["delivered"] >= 10 and k["lost"] == 0 and k["slipped"] == 0 and k["divergences"] == 0
    assert k["entered"] == k["delivered"] + k["lost"] + k["inside"]


def test_a_scene_is_one_self_contained_deterministic_mjcf_text(tmp_path):
    scene = compile_recipe(load_recipe(ROOT / "layouts/inline.yaml"))
    assert "file=" not in scene.xml  # meshes are inlined: scene.xml opens anywhere
    assert compile_recipe(load_recipe(ROOT / "layouts/inline.yaml")).xml == scene.xml
    again = mujoco.MjModel.from_xml_string(scene.xml)
    assert (again.nbody, again.ngeom, again.nmesh, again.nu) == (
        scene.model.nbody,
        scene.model.ngeom,
        scene.model.nmesh,
        scene.model.nu,
    )


def test_meshes_are_what_the_script_writes():
    r = subprocess.run([sys.executable, str(ROOT / "scripts/make_meshes.py"), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_every_asset_file_is_package_data():
    """pip install glasstwin must carry every model and mesh (pyproject's package-data globs)."""
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert conf["package-dir"]["glasstwin.assets"] == "assets"
    files = [p.relative_to(ASSETS) for p in ASSETS.rglob("*") if p.is_file() and p.suffix in (".xml", ".obj")]
    assert len(files) >= 20
    for f in files:
        package = ".".join(["glasstwin.assets", *f.parent.parts])
        assert package in conf["packages"], package
        assert any(fnmatch(f.name, g) for g in conf["package-data"][package]), f
    assert assets_dir().resolve() == ASSETS.resolve()  # the editable install maps the package onto assets/


def _bench_assets():
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_assets", ROOT / "bench/bench_assets.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


BEFORE = json.loads((ROOT / "tests/data/assets_before_move.json").read_text())


def _within_half_a_percent(name: str, figures: dict) -> None:
    """Every figure the file holds for the layout (a rule added since, such as fetch-ahead, has none)."""
    before = BEFORE["layouts"][name]
    for key, value in figures.items():
        if key in before:
            assert value == pytest.approx(before[key], rel=0.005, abs=1e-9), (name, key, before[key], value)


# The layouts the lxml compiler measured (tests/data): a layout added since has no figure from before the move.
MOVED = [p for p in LAYOUTS if p.stem in BEFORE["layouts"]]


@pytest.mark.parametrize("layout", MOVED, ids=lambda p: p.stem)
def test_motion_times_are_those_from_before_the_move_to_assets(layout):
    """bench/bench_assets.py's motion figures against the ones the lxml compiler gave (tests/data). The opposed
    layouts' figures are those measured with a rotate that brings the acting hand (the file's ``remeasured``):
    their moves and swaps follow the motion they stand for, not the assets."""
    _within_half_a_percent(layout.stem, _bench_assets().layout_figures(layout, 0.0, policies=()))


@pytest.mark.slow  # test_regression pins extension's swap run on physics event by event
@pytest.mark.parametrize("layout", ["extension"])  # every layout and policy: test_every_scripted_throughput_...
def test_swap_throughput_is_the_one_from_before_the_move(layout):
    figures = _bench_assets().layout_figures(ROOT / f"layouts/{layout}.yaml", BEFORE["hours"], policies=("swap",))
    _within_half_a_percent(layout, figures)


@pytest.mark.slow
@pytest.mark.parametrize("layout", MOVED, ids=lambda p: p.stem)
def test_every_scripted_throughput_is_the_one_from_before_the_move(layout):
    _within_half_a_percent(layout.stem, _bench_assets().layout_figures(layout, BEFORE["hours"]))
