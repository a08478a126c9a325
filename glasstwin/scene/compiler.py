"""The layout compiler: recipe -> robot and chamber models of ``assets/`` composed with MjSpec -> MJCF.

The robot is an MJCF model (``assets/robots/``, or the user's own file named by ``robot.model``: see
:mod:`glasstwin.scene.assets` for the contract it must meet) and each station is one copy of a
chamber model (``assets/chambers/``). The compiler starts from the robot's spec, attaches one chamber
per station, and adds what belongs to the cell rather than to any equipment: the floor, lights and
cameras, the pool of free glass bodies parked in the air under full gravity compensation (so a
parked glass costs no contacts and no solver time), the grip welds and the glass contact sensors.
What the recipe decides is set on the models' named elements: the hands' yaw and height, the
fork's home, tine length, pad and guide pin places (glass size, pin clearance), joint and control
ranges (stroke, stage height), each stage's size and heading. Everything else (masses, inertias,
armature, damping, servo gains, shapes, meshes, colours) is the model's. docs/architecture.md says
why MjSpec rather than dm_control's ``mjcf``.

Glass rests on the hand on sphere pads between guide pins. With ``physics.grip: stick_slip`` (the
default) each glass also has one inactive weld per hand, ``grip{g}_hand{h}``: the physics engine
switches it on once the glass rests on the pads and off at the substep the force the glass needs
exceeds friction (see :mod:`glasstwin.engines.physics`), so a hand driven too hard still lets it
slip, hit a pin and break, or fall.

Collision filtering: glass has ``contype=1 conaffinity=1``, every hard part ``contype=2
conaffinity=1``; hard parts therefore touch glass but never each other, and glass touches glass.
Every geom of a model that collides at all is given the cell's contact parameters (friction from
``glass.friction``), so a model cannot make glass stickier than the recipe says.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import mujoco

from glasstwin.errors import RecipeError
from glasstwin.recipe import Placement, Recipe, Role
from glasstwin.scene.assets import chamber_model_path, default_robot, load_model, load_robot, robot_joints, yaw_quat
from glasstwin.scene.geometry import (
    GUIDE_PIN_HEIGHT_M,
    GUIDE_PIN_RADIUS_M,
    HOUSING_MARGIN_M,
    PAD_RADIUS_M,
    PIN_RADIUS_M,
    TINE_HALF_THICKNESS_M,
    CellGeometry,
    StationGeometry,
    compute_geometry,
    fork_pads_xy_m,
    fork_tines_y_m,
    stage_pins_xy_m,
)

PARK_HEIGHT_M = 3.0
PIN_LENGTH_M = 0.12  # stage support pins: from the pedestal top to the stage height
HOUSING_ABOVE_STAGE_M = 0.4
HARD_CONTYPE, HARD_CONAFFINITY, GLASS_CONTYPE = 2, 1, 1
SOLREF = (0.01, 1.0)
SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)


@dataclass(frozen=True)
class SceneNames:
    """The names the cell logic looks up once, at start, to find its ids."""

    joints: tuple[str, ...]
    actuators: tuple[str, ...]
    glass_bodies: tuple[str, ...]
    chamber_sensors: tuple[str, ...]
    hand_sensors: tuple[str, ...]
    contact_sensors: tuple[str, ...]


def pool_size(recipe: Recipe) -> int:
    """Enough glass for every place a glass can be at once: every stage and every hand."""
    return len(recipe.chambers) + recipe.robot.arms


def grip_name(g: int, h: int) -> str:
    """The weld that holds glass ``g`` on hand ``h`` while friction can (``physics.grip: stick_slip``)."""
    return f"grip{g}_hand{h}"


def park_position(geo: CellGeometry, g: int) -> tuple[float, float, float]:
    """Where pool glass ``g`` floats, out of reach and out of sight of the cell."""
    far = geo.chamber_radius_m + geo.glass_l_m + 4.0
    return (-far, (g - 2) * (geo.glass_w_m + 0.3), PARK_HEIGHT_M)


def scene_names(recipe: Recipe) -> SceneNames:
    joints = robot_joints(recipe)
    return SceneNames(
        joints=tuple(joints),
        actuators=tuple(joints) + tuple(f"{j}_vel" for j in joints),
        glass_bodies=tuple(f"glass{g}" for g in range(pool_size(recipe))),
        chamber_sensors=tuple(f"{c.name}_presence" for c in recipe.chambers),
        hand_sensors=tuple(f"hand{h}_presence" for h in range(recipe.robot.arms)),
        contact_sensors=tuple(f"glass{g}_contact" for g in range(pool_size(recipe))),
    )


def compose(recipe: Recipe, geo: CellGeometry | None = None) -> mujoco.MjSpec:
    """The scene for ``recipe`` as a spec: the robot model, one chamber model per station, the cell."""
    geo = geo or compute_geometry(recipe)
    spec = load_robot(recipe)
    spec.modelname = f"glasstwin_{recipe.name}"  # the model's compiler settings (angle unit, ...) stay its own
    _set_options(spec, recipe)
    _drop_unused_hands(spec, recipe)
    _fit_robot(spec, recipe, geo)
    for index, st in enumerate(geo.stations):
        _add_station(spec, recipe, index, st, geo)
    for geom in spec.geoms:  # the robot's and the chambers' geoms: hard parts, with the cell's contact
        if geom.contype or geom.conaffinity:
            geom.contype, geom.conaffinity = HARD_CONTYPE, HARD_CONAFFINITY
        _contact(geom, recipe)
    _add_cell(spec, recipe, geo)
    return spec


def _contact(geom, recipe: Recipe) -> None:
    """The cell's contact parameters: friction from the recipe's glass, one soft-contact setting."""
    geom.condim = 3
    geom.friction = [recipe.glass.friction, 0.005, 0.0001]
    geom.solref, geom.solimp = list(SOLREF), list(SOLIMP)


def _set_options(spec: mujoco.MjSpec, recipe: Recipe) -> None:
    ph, opt = recipe.physics, spec.option
    opt.timestep = ph.timestep_s
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    opt.solver = getattr(mujoco.mjtSolver, f"mjSOL_{ph.solver.upper()}")
    opt.iterations = ph.iterations
    opt.cone = getattr(mujoco.mjtCone, f"mjCONE_{ph.cone.upper()}")
    opt.impratio = ph.impratio
    opt.noslip_iterations = ph.noslip_iterations
    # Autoreset off: a diverged simulation must show in the warning counters, not restart silently.
    opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
    sleep = mujoco.mjtEnableBit.mjENBL_SLEEP
    opt.enableflags = (opt.enableflags | sleep) if ph.sleep else (opt.enableflags & ~sleep)
    spec.memory = 8 * 1024 * 1024
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 960
    spec.visual.quality.shadowsize = 4096


def _drop_unused_hands(spec: mujoco.MjSpec, recipe: Recipe) -> None:
    """A model with more hands than the recipe uses (an inline one-hand cell) loses the others."""
    h = recipe.robot.arms
    while (body := spec.body(f"hand{h}")) is not None:
        prefix = f"hand{h}_"
        for el in [*spec.actuators, *spec.sensors]:
            if el.name.startswith(prefix):
                spec.delete(el)
        for eq in list(spec.equalities):
            if eq.name1.startswith(prefix) or eq.name2.startswith(prefix):
                spec.delete(eq)
        spec.delete(body)
        h += 1


def _fit_robot(spec: mujoco.MjSpec, recipe: Recipe, geo: CellGeometry) -> None:
    """Set what the recipe decides on the robot's named elements."""
    lo, hi = geo.lift_range_m
    stroke = (-0.02, geo.max_stroke_m + 0.05)
    ctrl = {}
    if recipe.placement is Placement.inline:
        travel = (-0.2, geo.track_length_m + 0.2)
        _limit(spec.joint("travel"), travel)
        ctrl["travel"] = travel
        if (track := spec.geom("track")) is not None:  # the rail, drawn 0.6 m past both ends
            mesh = spec.mesh(track.meshname) if track.type == mujoco.mjtGeom.mjGEOM_MESH else None
            if mesh is not None:
                mesh.scale = [geo.track_length_m + 1.2, mesh.scale[1], mesh.scale[2]]
            track.pos = [geo.track_length_m / 2, 0.0, track.pos[2]]
    turret_z = _height_above_world(spec.body("turret"))
    gw, gl = geo.glass_w_m, geo.glass_l_m
    tine_l = 0.9 * gl
    tines_y, pads = fork_tines_y_m(recipe), fork_pads_xy_m(recipe)
    outer_y = max(abs(y) for y in tines_y)
    clear = recipe.robot.guide_pin_clearance_mm * 1e-3
    for h in range(geo.n_hands):
        p = f"hand{h}"
        mount = spec.body(p)  # on the turret's axis, turned to the hand's direction
        mount.pos = [0.0, 0.0, mount.pos[2]]
        _orient(mount, geo.hand_yaw_rad[h])
        lifter = spec.body(f"{p}_lifter")
        lifter.pos = [lifter.pos[0], lifter.pos[1], geo.hand_base_z_m[h] - turret_z - mount.pos[2]]
        _limit(spec.joint(f"{p}_lift"), (lo, hi))
        ctrl[f"{p}_lift"] = (lo, hi)
        # The fork's origin is the glass centre: r_home from the turret axis, wherever the lifter sits.
        spec.body(f"{p}_fork").pos = [geo.r_home_m - lifter.pos[0], -lifter.pos[1], 0.0]
        _limit(spec.joint(f"{p}_extend"), stroke)
        ctrl[f"{p}_extend"] = stroke
        tine_z = -2 * PAD_RADIUS_M
        for s, y in enumerate(tines_y):  # the model's two tines, and copies of the first for more
            tine = spec.geom(f"{p}_tine{s}") or _copy_geom(spec.geom(f"{p}_tine0"), f"{p}_tine{s}")
            tine.size = [tine_l / 2, tine.size[1], TINE_HALF_THICKNESS_M]
            tine.pos = [0.0, y, tine_z]
            shell = spec.geom(f"{p}_tine{s}_shell")  # the tine's visual mesh, if any
            if shell is None and s >= 2 and (first := spec.geom(f"{p}_tine0_shell")) is not None:
                shell = _copy_geom(first, f"{p}_tine{s}_shell")
            if shell is not None:
                shell.pos = [0.0, y, tine_z]
                mesh = spec.mesh(shell.meshname)  # drawn at unit length along x
                mesh.scale = [tine_l, mesh.scale[1], mesh.scale[2]]
        bridge = spec.geom(f"{p}_bridge")
        bridge.size = [bridge.size[0], outer_y + 0.03, bridge.size[2]]
        bridge.pos = [-tine_l / 2, 0.0, tine_z]
        for k, (x, y) in enumerate(pads):
            pad = spec.geom(f"{p}_pad{k}") or _copy_geom(spec.geom(f"{p}_pad0"), f"{p}_pad{k}")
            pad.size = [PAD_RADIUS_M, 0.0, 0.0]
            pad.pos = [x, y, -PAD_RADIUS_M]
        guide = [(sx * (gl / 2 + clear + GUIDE_PIN_RADIUS_M), sy * outer_y) for sx in (-1, 1) for sy in (-1, 1)]
        guide += [(sx * 0.3 * gl, sy * (gw / 2 + clear + GUIDE_PIN_RADIUS_M)) for sx in (-1, 1) for sy in (-1, 1)]
        for k, (x, y) in enumerate(guide):
            pin = spec.geom(f"{p}_guide{k}")
            pin.size = [GUIDE_PIN_RADIUS_M, 0.0, 0.0]
            pin.fromto = [x, y, -0.012, x, y, GUIDE_PIN_HEIGHT_M]
    for act in spec.actuators:
        if act.target in ctrl and act.name == act.target:  # position servos; velocity servos are unlimited
            act.ctrlrange, act.ctrllimited = list(ctrl[act.target]), mujoco.mjtLimited.mjLIMITED_TRUE


# What a copy of a geom takes from its template (every attribute that says what it is and how it touches).
_GEOM_ATTRIBUTES = (
    "type", "size", "pos", "quat", "fromto", "rgba", "material", "meshname", "contype", "conaffinity", "condim",
    "friction", "solref", "solimp", "solmix", "margin", "gap", "priority", "group", "mass", "density", "typeinertia",
)  # fmt: skip


def _copy_geom(template, name: str):
    """A geom like ``template`` in the same body, named ``name`` (a model's two tines or four pins, extended)."""
    geom = template.parent.add_geom(name=name)
    for attribute in _GEOM_ATTRIBUTES:
        setattr(geom, attribute, getattr(template, attribute))
    return geom


def _orient(body, yaw_rad: float) -> None:
    """Turn a body about z; an orientation the model wrote otherwise (euler, axisangle) would win at compile."""
    body.quat = yaw_quat(yaw_rad)
    body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT


def _limit(joint, bounds: tuple[float, float]) -> None:
    """A joint range from the recipe, limited whatever the model's ``autolimits``."""
    joint.range, joint.limited = list(bounds), mujoco.mjtLimited.mjLIMITED_TRUE


def _height_above_world(body) -> float:
    """World height of a body's frame, for a chain of bodies that only translate in z-up frames."""
    z = 0.0
    while body is not None and body.name != "world":
        z += body.pos[2]
        body = body.parent
    return z


def _add_station(spec: mujoco.MjSpec, recipe: Recipe, index: int, st: StationGeometry, geo: CellGeometry) -> None:
    """One copy of the station's chamber model, named after it, facing the robot, sized to its stage."""
    path = chamber_model_path(st.role)
    chamber = load_model(path, "chamber")
    z = geo.stage_z_m
    foot = z - PIN_LENGTH_M
    for geom in chamber.geoms:
        if geom.type != mujoco.mjtGeom.mjGEOM_MESH:
            continue
        mesh = chamber.mesh(geom.meshname)
        if geom.name == "pedestal":
            mesh.scale = [st.stage_l_m, st.stage_w_m, foot]
        else:  # the housing or cassette frame around the stage
            m = 2 * HOUSING_MARGIN_M
            mesh.scale = [st.stage_l_m + m, st.stage_w_m + m, z + HOUSING_ABOVE_STAGE_M]
    for k, (x, y) in enumerate(stage_pins_xy_m(recipe, index)):
        pin = chamber.geom(f"pin{k}") or _copy_geom(chamber.geom("pin0"), f"pin{k}")
        pin.size = [PIN_RADIUS_M, 0.0, 0.0]
        pin.fromto = [x, y, foot, x, y, z - PIN_RADIUS_M]
    chamber.site("presence_site").pos = [0.0, 0.0, z - 0.03]
    chamber.site("label").pos = [0.0, 0.0, z + 0.02]
    frame = spec.worldbody.add_frame()
    body = frame.attach_body(chamber.body("stage"), f"{st.name}_", "")
    body.name = st.name
    body.pos = [st.x_m, st.y_m, 0.0]
    _orient(body, st.heading_rad)


def _add_cell(spec: mujoco.MjSpec, recipe: Recipe, geo: CellGeometry) -> None:
    """The floor, lights, cameras, glass pool, grip welds, glass contact sensors: the cell's own parts."""
    spec.add_texture(
        name="floor_tex",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.82, 0.82, 0.84],
        rgb2=[0.74, 0.74, 0.77],
        width=512,
        height=512,
    )
    floor_mat = spec.add_material(name="floor_mat", texrepeat=[8, 8], reflectance=0.05)
    floor_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor_tex"
    spec.add_material(name="glass_mat", rgba=[0.55, 0.8, 0.95, 0.55], specular=0.9, shininess=0.9)
    world = spec.worldbody
    extent = geo.chamber_radius_m + geo.track_length_m + 3.0
    floor = world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[extent, extent, 0.1], material="floor_mat")
    floor.contype, floor.conaffinity = HARD_CONTYPE, HARD_CONAFFINITY
    _contact(floor, recipe)
    world.add_light(
        name="key_light",
        pos=[0, 0, 8],
        dir=[0, 0, -1],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        castshadow=True,
        diffuse=[0.55, 0.55, 0.55],
        specular=[0.1, 0.1, 0.1],
    )
    world.add_light(name="fill_light", pos=[extent, -extent, 6], dir=[-1, 1, -1], castshadow=False, diffuse=[0.4, 0.4, 0.4])
    cx = geo.track_length_m / 2
    top_h = 2.2 * (geo.chamber_radius_m + geo.glass_l_m) + geo.track_length_m
    world.add_camera(name="overview", pos=[cx, 0, top_h], fovy=60)
    dist = geo.chamber_radius_m * 2.4 + geo.track_length_m
    world.add_camera(
        name="perspective",
        mode=mujoco.mjtCamLight.mjCAMLIGHT_TARGETBODY,
        targetbody="robot_base",
        pos=[cx + dist * 0.7, -dist * 0.7, dist * 0.55],
    )
    for g in range(pool_size(recipe)):
        body = world.add_body(name=f"glass{g}", pos=list(park_position(geo, g)), gravcomp=1)
        body.add_freejoint(name=f"glass{g}_joint")
        body.add_geom(
            name=f"glass{g}_sheet",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            material="glass_mat",
            contype=GLASS_CONTYPE,
            conaffinity=GLASS_CONTYPE,
            size=[geo.glass_l_m / 2, geo.glass_w_m / 2, geo.glass_t_m / 2],
            mass=recipe.glass.mass_kg,
        )
        _contact(body.geoms[0], recipe)
    if recipe.physics.grip == "stick_slip":
        # The stiffest weld MuJoCo keeps stable: a time constant of two substeps, critically damped.
        for g in range(pool_size(recipe)):
            for h in range(geo.n_hands):
                spec.add_equality(
                    name=grip_name(g, h),
                    type=mujoco.mjtEq.mjEQ_WELD,
                    objtype=mujoco.mjtObj.mjOBJ_BODY,
                    name1=f"hand{h}_fork",
                    name2=f"glass{g}",
                    active=False,
                    # anchor 0 0 0; relpose "0 1 0 0 0 0 0" (MJCF's default: the compiler takes the pose
                    # at qpos0, the engine writes the held pose at each grip); torquescale 1
                    data=[0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
                    solref=[2 * recipe.physics.timestep_s, 1.0],
                    solimp=list(SOLIMP),
                )
    for g, sname in enumerate(scene_names(recipe).contact_sensors):
        spec.add_sensor(
            name=sname,
            type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_BODY,
            objname=f"glass{g}",
            intprm=[1 | 2, 2, 1],  # data = found | force, reduce = maxforce, num = 1
        )


def compile_spec(spec: mujoco.MjSpec, recipe: Recipe) -> tuple[mujoco.MjModel, str]:
    """The MuJoCo model and its MJCF text (self-contained, deterministic).

    The model comes from the spec itself: MuJoCo writes MJCF numbers with six significant digits, which
    would move a stage 12 m down an inline track by 0.04 mm; the text is for the viewer, the hash of the
    calibration cache and the user.
    """
    try:
        model = spec.compile()
    except ValueError as exc:
        where = recipe.robot.model or "the shipped robot model"
        raise RecipeError(f"robot.model: the scene built with {where} does not compile: {exc}") from None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return model, spec.to_xml()


@dataclass
class CompiledScene:
    """A compiled cell: the MJCF text, the MuJoCo model, the geometry and the names."""

    recipe: Recipe
    geometry: CellGeometry
    xml: str
    model: mujoco.MjModel
    names: SceneNames


def compile_recipe(recipe: Recipe) -> CompiledScene:
    """Compile a (validated) recipe and prove the scene loads in MuJoCo."""
    geo = compute_geometry(recipe)
    model, xml = compile_spec(compose(recipe, geo), recipe)
    return CompiledScene(recipe, geo, xml, model, scene_names(recipe))


def summary(scene: CompiledScene) -> dict:
    """What build-layout prints: chambers, hands, reach, pool, element counts."""
    geo, m, r = scene.geometry, scene.model, scene.recipe
    chambers = []
    for st in geo.stations:
        item = {
            "name": st.name,
            "role": st.role.value,
            "step": st.step,
            "radius_mm": round(geo.chamber_radius_m * 1e3, 1),
        }
        if geo.placement is Placement.cluster:
            item["angle_deg"] = round(math.degrees(st.heading_rad), 2)
        else:
            item["track_position_mm"] = round(st.track_m * 1e3, 1)
            item["side"] = "left" if st.y_m > 0 else "right"
        if st.role is Role.process:
            item["process_time_s"] = st.process_time_s
        chambers.append(item)
    return {
        "name": r.name,
        "placement": r.placement.value,
        "chambers": chambers,
        "robot_model": r.robot.model or default_robot(r),
        "hands": r.robot.arms,
        "hand_layout": r.robot.hands.value if r.robot.arms == 2 else "single",
        "reach_mm": r.robot.reach_mm,
        "stroke_mm": round(geo.max_stroke_m * 1e3, 1),
        "glass_on_hand_radius_mm": round(geo.r_home_m * 1e3, 1),
        "swept_radius_mm": round(geo.sweep_radius_m * 1e3, 1),
        "glass_pool": pool_size(r),
        "bodies": m.nbody,
        "joints": m.njnt,
        "actuators": m.nu,
        "sensors": m.nsensor,
        "cameras": m.ncam,
        "timestep_s": m.opt.timestep,
    }
