"""The robot and chamber models of ``assets/``, and the contract a robot model must meet.

A robot is an MJCF file (one of the shipped ``assets/robots/*.xml`` or the user's own, named by
``robot.model``) whose bodies, joints, geoms, sites, actuators and sensors carry the names the cell
binds to. :func:`robot_contract_problems` checks those names and their types before anything is
compiled, so that ``glasstwin validate`` names a missing ``hand1_extend`` instead of the physics
failing later; docs/assets.md is the same contract in words.

Meshes are read here (OBJ or STL) and written into the model as vertex lists, so a compiled scene is
one self-contained MJCF text: ``scene.xml`` opens anywhere, and the calibration cache's hash of it
covers every shape.
"""

from __future__ import annotations

import math
import re
import struct
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from glasstwin.errors import RecipeError
from glasstwin.recipe import HandLayout, Placement, Recipe, Role

SHIPPED_ROBOTS = ("one_hand", "two_stacked", "two_opposed", "inline_track")
CHAMBER_MODELS = {Role.loader: "loader", Role.process: "process", Role.unloader: "unloader"}

T = mujoco.mjtObj
J = mujoco.mjtJoint
G = mujoco.mjtGeom
S = mujoco.mjtSensor


def assets_dir() -> Path:
    """The installed ``assets/`` folder (package data ``glasstwin.assets``)."""
    return Path(str(resources.files("glasstwin.assets")))


def default_robot(recipe: Recipe) -> str:
    """The shipped robot a recipe without ``robot.model`` gets: by placement, number and layout of hands."""
    if recipe.placement is Placement.inline:
        return "inline_track"
    if recipe.robot.arms == 1:
        return "one_hand"
    return "two_stacked" if recipe.robot.hands is HandLayout.stacked else "two_opposed"


def robot_model_path(recipe: Recipe) -> Path:
    """The robot's MJCF file: ``robot.model`` (a shipped name or a path) or the default for the recipe."""
    name = recipe.robot.model or default_robot(recipe)
    if name.endswith((".xml", ".XML")):
        return Path(name)
    return assets_dir() / "robots" / f"{name}.xml"


def chamber_model_path(role: Role) -> Path:
    return assets_dir() / "chambers" / f"{CHAMBER_MODELS[role]}.xml"


# --- meshes -----------------------------------------------------------------------------------------


def read_obj(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) and triangles (m, 3) of an OBJ file; polygons are fanned into triangles."""
    verts, faces = [], []
    for line in path.read_text(encoding="utf-8").splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            verts.append([float(x) for x in parts[1:4]])
        elif parts[0] == "f":
            idx = [int(p.split("/")[0]) for p in parts[1:]]
            idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
            faces += [[idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1)]
    return np.array(verts, dtype=float).reshape(-1, 3), np.array(faces, dtype=int).reshape(-1, 3)


def read_stl(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of a binary or ASCII STL file (each triangle its own three vertices)."""
    data = path.read_bytes()
    n = struct.unpack_from("<I", data, 80)[0] if len(data) >= 84 else 0
    if len(data) == 84 + 50 * n:
        rec = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]), offset=84)
        verts = rec["v"].reshape(-1, 3).astype(float)
    else:
        verts = np.array(
            [[float(x) for x in ln.split()[1:4]] for ln in data.decode("utf-8").splitlines() if ln.strip().startswith("vertex")]
        ).reshape(-1, 3)
    return verts, np.arange(len(verts)).reshape(-1, 3)


def inline_meshes(spec: mujoco.MjSpec, model_path: Path) -> None:
    """Replace every mesh file of ``spec`` by its vertices, so the model no longer depends on paths."""
    base = model_path.parent / (spec.meshdir or "")
    for mesh in spec.meshes:
        if not mesh.file:
            continue
        path = base / mesh.file
        if not path.is_file():
            raise RecipeError(f"mesh '{mesh.name}': file not found: {path}", str(model_path))
        reader = read_stl if path.suffix.lower() == ".stl" else read_obj if path.suffix.lower() == ".obj" else None
        if reader is None:
            raise RecipeError(f"mesh '{mesh.name}': {path.name} is neither OBJ nor STL", str(model_path))
        verts, faces = reader(path)
        if len(faces) == 0:
            raise RecipeError(f"mesh '{mesh.name}': {path.name} has no triangles", str(model_path))
        mesh.uservert = verts.ravel().tolist()
        mesh.userface = faces.ravel().tolist()
        mesh.file = ""
    spec.meshdir = ""


def load_model(path: Path, what: str) -> mujoco.MjSpec:
    """Parse an asset's MJCF into a spec with its meshes inlined; a bad file is a RecipeError."""
    if not path.is_file():
        raise RecipeError(f"{what} model file not found: {path}")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        raise RecipeError(f"{what} model is not valid MJCF: {exc}", str(path)) from None
    inline_meshes(spec, path)
    return spec


# --- the robot contract -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Required:
    """One element the cell binds to: its kind, its name, what it must be and why."""

    kind: str  # body, joint, geom, site, actuator, sensor
    name: str
    type: object = None  # mjtJoint / mjtGeom / mjtSensor value, or None
    axis: tuple[float, float, float] | None = None
    body: str | None = None  # the body a joint must belong to
    target: str | None = None  # the joint or site an actuator or sensor acts on


def robot_joints(recipe: Recipe) -> list[str]:
    """The robot's joints in the order the cell lists them."""
    joints = (["travel"] if recipe.placement is Placement.inline else []) + ["theta"]
    for h in range(recipe.robot.arms):
        joints += [f"hand{h}_lift", f"hand{h}_extend"]
    return joints


def robot_contract(recipe: Recipe) -> list[Required]:
    """Every element of a robot model the compiler or the cell looks up by name, for this recipe."""
    req = [Required("body", "robot_base"), Required("body", "turret")]
    req.append(Required("joint", "theta", J.mjJNT_HINGE, (0, 0, 1), "turret"))
    if recipe.placement is Placement.inline:
        req += [Required("body", "carriage"), Required("joint", "travel", J.mjJNT_SLIDE, (1, 0, 0), "carriage")]
    for h in range(recipe.robot.arms):
        p = f"hand{h}"
        req += [Required("body", p), Required("body", f"{p}_lifter"), Required("body", f"{p}_fork")]
        req.append(Required("joint", f"{p}_lift", J.mjJNT_SLIDE, (0, 0, 1), f"{p}_lifter"))
        req.append(Required("joint", f"{p}_extend", J.mjJNT_SLIDE, (1, 0, 0), f"{p}_fork"))
        req += [Required("geom", f"{p}_tine{k}", G.mjGEOM_BOX, body=f"{p}_fork") for k in range(2)]
        req.append(Required("geom", f"{p}_bridge", G.mjGEOM_BOX, body=f"{p}_fork"))
        req += [Required("geom", f"{p}_pad{k}", G.mjGEOM_SPHERE, body=f"{p}_fork") for k in range(4)]
        req += [Required("geom", f"{p}_guide{k}", G.mjGEOM_CAPSULE, body=f"{p}_fork") for k in range(8)]
        req += [Required("site", f"{p}_center", body=f"{p}_fork"), Required("site", f"{p}_presence_site", body=f"{p}_fork")]
        req.append(Required("sensor", f"{p}_presence", S.mjSENS_RANGEFINDER, target=f"{p}_presence_site"))
    for j in robot_joints(recipe):
        req += [Required("actuator", j, "position", target=j), Required("actuator", f"{j}_vel", "velocity", target=j)]
        req += [
            Required("sensor", f"{j}_pos", S.mjSENS_JOINTPOS, target=j),
            Required("sensor", f"{j}_vel", S.mjSENS_JOINTVEL, target=j),
        ]
    return req


def _servo_kind(act) -> str | None:
    """'position' (kp (q_ref - q)) or 'velocity' (kv (qd_ref - qd)) for a joint actuator, else None."""
    if act.trntype != mujoco.mjtTrn.mjTRN_JOINT or act.gaintype != mujoco.mjtGain.mjGAIN_FIXED:
        return None
    if act.biastype != mujoco.mjtBias.mjBIAS_AFFINE:
        return None
    kp, b = act.gainprm[0], act.biasprm
    if kp > 0 and b[1] == -kp and b[2] <= 0:
        return "position"
    if kp > 0 and b[1] == 0 and b[2] == -kp:
        return "velocity"
    return None


def _axis_matches(axis, want) -> bool:
    a = np.asarray(axis, dtype=float)
    return bool(np.linalg.norm(a) > 0 and np.allclose(a / np.linalg.norm(a), want, atol=1e-6))


def robot_contract_problems(spec: mujoco.MjSpec, recipe: Recipe) -> list[str]:
    """One line per required element that is missing or of the wrong kind, naming it."""
    problems = []
    find = {"body": spec.body, "joint": spec.joint, "geom": spec.geom, "site": spec.site}
    for r in robot_contract(recipe):
        el = find[r.kind](r.name) if r.kind in find else None
        if r.kind == "actuator":
            el = next((a for a in spec.actuators if a.name == r.name), None)
        elif r.kind == "sensor":
            el = next((s for s in spec.sensors if s.name == r.name), None)
        if el is None:
            problems.append(f"{r.kind} '{r.name}' is missing")
            continue
        if r.kind == "joint":
            if el.type != r.type:
                problems.append(f"joint '{r.name}' must be a {r.type.name[6:].lower()} joint, not {el.type.name[6:].lower()}")
            elif not _axis_matches(el.axis, r.axis):
                problems.append(f"joint '{r.name}' must move along its body's axis {r.axis}, not {tuple(el.axis)}")
            if el.parent.name != r.body:
                problems.append(f"joint '{r.name}' must belong to body '{r.body}', not '{el.parent.name}'")
        elif r.kind == "geom":
            if el.type != r.type:
                problems.append(f"geom '{r.name}' must be a {r.type.name[7:].lower()}, not a {el.type.name[7:].lower()}")
            if el.parent.name != r.body:
                problems.append(f"geom '{r.name}' must belong to body '{r.body}', not '{el.parent.name}'")
        elif r.kind == "site" and el.parent.name != r.body:
            problems.append(f"site '{r.name}' must belong to body '{r.body}', not '{el.parent.name}'")
        elif r.kind == "actuator":
            if el.target != r.target:
                problems.append(f"actuator '{r.name}' must drive joint '{r.target}', not '{el.target}'")
            elif _servo_kind(el) != r.type:
                problems.append(f"actuator '{r.name}' must be a {r.type} servo (<{r.type}> in MJCF)")
        elif r.kind == "sensor":
            if el.type != r.type or el.objname != r.target:
                problems.append(f"sensor '{r.name}' must be a {r.type.name[8:].lower()} on '{r.target}'")
    if recipe.placement is Placement.cluster and spec.joint("travel") is not None:
        problems.append("joint 'travel' is a linear track, but the recipe's placement is cluster")
    problems += [
        f"'{name}' is a name the cell gives its own parts; rename it in the model" for name in _reserved_names(spec, recipe)
    ]
    return problems


CELL_NAMES = ("floor", "key_light", "fill_light", "overview", "perspective", "floor_tex", "floor_mat", "glass_mat")


def _reserved_names(spec: mujoco.MjSpec, recipe: Recipe) -> list[str]:
    """Names in the robot model that the compiler adds for the cell (glass, welds, stations, lights)."""
    stations = tuple(c.name for c in recipe.chambers)
    kinds = ("bodies", "joints", "geoms", "sites", "actuators", "sensors", "cameras", "lights", "materials", "meshes")
    found = []
    for kind in kinds:
        for el in getattr(spec, kind):
            n = el.name
            if not n:
                continue
            if n in CELL_NAMES or re.fullmatch(r"glass\d+(_\w+)?|grip\d+_hand\d+", n) or n in stations:
                found.append(n)
            elif n.startswith(tuple(f"{st}_" for st in stations)):
                found.append(n)
    return sorted(set(found))


def _checked_robot(recipe: Recipe) -> tuple[mujoco.MjSpec, list[str]]:
    """The recipe's robot model and its problems, each naming the file and the element."""
    path = robot_model_path(recipe)
    spec = load_model(path, "robot")  # a file that cannot be read or parsed raises here
    return spec, [f"{path}: {p}" for p in robot_contract_problems(spec, recipe)]


def load_robot(recipe: Recipe) -> mujoco.MjSpec:
    """The recipe's robot model, checked against the contract; problems are one RecipeError."""
    spec, problems = _checked_robot(recipe)
    if problems:
        raise RecipeError([f"robot.model: {p}" for p in problems])
    return spec


def robot_model_problems(recipe: Recipe) -> list[str]:
    """What ``glasstwin validate`` reports about the robot model (empty when it meets the contract)."""
    try:
        return _checked_robot(recipe)[1]
    except RecipeError as exc:
        return exc.lines()


def yaw_quat(yaw_rad: float) -> list[float]:
    return [math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)]
