"""The layout compiler: recipe -> MJCF scene (written with lxml) -> a MuJoCo model that loads.

The scene holds the transfer robot (turret rotation ``theta``, a linear ``travel`` axis for inline
cells, and per hand an ``extend`` and a ``lift`` axis, each driven by a position actuator), the
stages with support pins and presence sensors, and a pool of free glass bodies parked in the air
under full gravity compensation, so that a parked glass costs no contacts and no solver time.

Glass rests on the hand on sphere pads between guide pins. With ``physics.grip: stick_slip`` (the
default) each glass also has one inactive weld per hand, ``grip{g}_hand{h}``: the physics engine
switches it on once the glass rests on the pads and off at the substep the force the glass needs
exceeds friction (see :mod:`glasstwin.twin.engines.physics`), so a hand driven too hard still lets it
slip, hit a pin and break, or fall.

Collision filtering: glass has ``contype=1 conaffinity=1``, every hard part ``contype=2
conaffinity=1``; hard parts therefore touch glass but never each other, and glass touches glass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
from lxml import etree

from glasstwin.recipe import Placement, Recipe, Role
from glasstwin.scene.geometry import (
    GUIDE_PIN_HEIGHT_M,
    GUIDE_PIN_RADIUS_M,
    PAD_RADIUS_M,
    PIN_RADIUS_M,
    TURRET_RADIUS_M,
    CellGeometry,
    compute_geometry,
)

# Neutral greys: the state colours (recording, timetable) are the only colours that mean something.
ROLE_RGBA = {Role.loader: "0.62 0.62 0.6 1", Role.process: "0.5 0.5 0.52 1", Role.unloader: "0.62 0.62 0.6 1"}
GLASS_CONTYPE = 'contype="1" conaffinity="1"'
PARK_HEIGHT_M = 3.0


def _f(x: float) -> str:
    """Stable number formatting so that the same recipe always gives the same bytes."""
    s = f"{x:.6f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _v(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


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
    joints = (["travel"] if recipe.placement is Placement.inline else []) + ["theta"]
    for h in range(recipe.robot.arms):
        joints += [f"hand{h}_lift", f"hand{h}_extend"]
    return SceneNames(
        joints=tuple(joints),
        actuators=tuple(joints) + tuple(f"{j}_vel" for j in joints),
        glass_bodies=tuple(f"glass{g}" for g in range(pool_size(recipe))),
        chamber_sensors=tuple(f"{c.name}_presence" for c in recipe.chambers),
        hand_sensors=tuple(f"hand{h}_presence" for h in range(recipe.robot.arms)),
        contact_sensors=tuple(f"glass{g}_contact" for g in range(pool_size(recipe))),
    )


def build_mjcf(recipe: Recipe, geo: CellGeometry | None = None) -> str:
    """Write the scene for ``recipe`` as MJCF text (deterministic)."""
    geo = geo or compute_geometry(recipe)
    E = etree.SubElement
    root = etree.Element("mujoco", model=f"glasstwin_{recipe.name}")
    E(root, "compiler", angle="radian", autolimits="true")
    ph = recipe.physics
    opt = E(
        root,
        "option",
        timestep=_f(ph.timestep_s),
        integrator="implicitfast",
        solver=ph.solver,
        iterations=str(ph.iterations),
        cone=ph.cone,
        impratio=_f(ph.impratio),
        noslip_iterations=str(ph.noslip_iterations),
    )
    # Autoreset off: a diverged simulation must show in the warning counters, not restart silently.
    E(opt, "flag", autoreset="disable", sleep="enable" if ph.sleep else "disable")
    size_tag = E(root, "size")
    size_tag.set("memory", "8M")
    visual = E(root, "visual")
    E(visual, "global", offwidth="1280", offheight="960")
    E(visual, "quality", shadowsize="4096")
    asset = E(root, "asset")
    E(
        asset,
        "texture",
        name="floor_tex",
        type="2d",
        builtin="checker",
        rgb1="0.82 0.82 0.84",
        rgb2="0.74 0.74 0.77",
        width="512",
        height="512",
    )
    E(asset, "material", name="floor_mat", texture="floor_tex", texrepeat="8 8", reflectance="0.05")
    E(asset, "material", name="glass_mat", rgba="0.55 0.8 0.95 0.55", specular="0.9", shininess="0.9")
    E(asset, "material", name="robot_mat", rgba="0.78 0.78 0.8 1")
    E(asset, "material", name="pad_mat", rgba="0.15 0.15 0.15 1")
    E(asset, "material", name="pin_mat", rgba="0.9 0.3 0.2 1")

    default = E(root, "default")
    E(
        default,
        "geom",
        contype="2",
        conaffinity="1",
        condim="3",
        friction=_v(recipe.glass.friction, 0.005, 0.0001),
        solref="0.01 1",
        solimp="0.95 0.99 0.001",
    )
    E(default, "joint", damping="0")

    world = E(root, "worldbody")
    extent = geo.chamber_radius_m + geo.track_length_m + 3.0
    E(world, "geom", name="floor", type="plane", size=_v(extent, extent, 0.1), material="floor_mat")
    E(
        world,
        "light",
        name="key_light",
        pos=_v(0, 0, 8),
        dir="0 0 -1",
        directional="true",
        castshadow="true",
        diffuse="0.55 0.55 0.55",
        specular="0.1 0.1 0.1",
    )
    E(
        world,
        "light",
        name="fill_light",
        pos=_v(extent, -extent, 6),
        dir=_v(-1, 1, -1),
        castshadow="false",
        diffuse="0.4 0.4 0.4",
    )
    cx = geo.track_length_m / 2
    top_h = 2.2 * (geo.chamber_radius_m + geo.glass_l_m) + geo.track_length_m
    E(world, "camera", name="overview", pos=_v(cx, 0, top_h), xyaxes="1 0 0 0 1 0", fovy="60")
    dist = geo.chamber_radius_m * 2.4 + geo.track_length_m
    E(
        world,
        "camera",
        name="perspective",
        mode="targetbody",
        target="robot_base",
        pos=_v(cx + dist * 0.7, -dist * 0.7, dist * 0.55),
    )

    _add_stations(world, recipe, geo)
    _add_robot(world, recipe, geo)
    _add_glass_pool(world, recipe, geo)
    if recipe.physics.grip == "stick_slip":
        equality = E(root, "equality")
        # The stiffest weld MuJoCo keeps stable: a time constant of two substeps, critically damped.
        for g in range(pool_size(recipe)):
            for h in range(geo.n_hands):
                E(
                    equality,
                    "weld",
                    name=grip_name(g, h),
                    body1=f"hand{h}_fork",
                    body2=f"glass{g}",
                    active="false",
                    solref=_v(2 * ph.timestep_s, 1),
                    solimp="0.95 0.99 0.001",
                )

    actuators = E(root, "actuator")
    names = scene_names(recipe)
    lo, hi = geo.lift_range_m
    # Each joint has a position servo (stiffness) and a velocity servo (damping against the planned
    # velocity): force = kp (q_ref - q) + kv (qd_ref - qd), so the joints follow their profiles
    # without the lag a plain damped position servo has at cruise speed.
    gains = {"theta": (60000, 3000), "travel": (60000, 3000)}
    ranges = {"travel": (-0.2, geo.track_length_m + 0.2)}
    for joint in names.joints:
        kp, _ = gains.get(joint, (40000, 2000))
        attrs = {"name": joint, "joint": joint, "kp": str(kp)}
        if joint.endswith("_lift"):
            attrs["ctrlrange"] = _v(lo, hi)
        elif joint.endswith("_extend"):
            attrs["ctrlrange"] = _v(-0.02, geo.max_stroke_m + 0.05)
        elif joint in ranges:
            attrs["ctrlrange"] = _v(*ranges[joint])
        E(actuators, "position", **attrs)
    for joint in names.joints:
        _, kv = gains.get(joint, (40000, 2000))
        E(actuators, "velocity", name=f"{joint}_vel", joint=joint, kv=str(kv))

    sensors = E(root, "sensor")
    for c, sname in zip(recipe.chambers, names.chamber_sensors, strict=True):
        E(sensors, "rangefinder", name=sname, site=f"{c.name}_presence_site", cutoff="0.1")
    for h, sname in enumerate(names.hand_sensors):
        E(sensors, "rangefinder", name=sname, site=f"hand{h}_presence_site", cutoff="0.1")
    for joint in names.joints:
        E(sensors, "jointpos", name=f"{joint}_pos", joint=joint)
        E(sensors, "jointvel", name=f"{joint}_vel", joint=joint)
    for g, sname in enumerate(names.contact_sensors):
        E(sensors, "contact", name=sname, body1=f"glass{g}", reduce="maxforce", data="found force", num="1")

    return etree.tostring(root, pretty_print=True, encoding="unicode")


def _add_stations(world: etree._Element, recipe: Recipe, geo: CellGeometry) -> None:
    E = etree.SubElement
    z = geo.stage_z_m
    pin_len = 0.12
    for st in geo.stations:
        body = E(world, "body", name=st.name, pos=_v(st.x_m, st.y_m, 0), euler=_v(0, 0, st.heading_rad))
        # Pedestal: visual only, so the glass touches nothing but the pins.
        E(
            body,
            "geom",
            name=f"{st.name}_pedestal",
            type="box",
            contype="0",
            conaffinity="0",
            size=_v(st.stage_l_m / 2, st.stage_w_m / 2, (z - pin_len) / 2),
            pos=_v(0, 0, (z - pin_len) / 2),
            rgba=ROLE_RGBA[st.role],
        )
        px, py = 0.38 * geo.glass_l_m, 0.4 * geo.glass_w_m
        k = 0
        for sx in (-1, 1):
            for sy in (-1, 1):
                E(
                    body,
                    "geom",
                    name=f"{st.name}_pin{k}",
                    type="capsule",
                    material="pin_mat",
                    fromto=_v(sx * px, sy * py, z - pin_len, sx * px, sy * py, z - PIN_RADIUS_M),
                    size=_f(PIN_RADIUS_M),
                )
                k += 1
        E(body, "site", name=f"{st.name}_presence_site", pos=_v(0, 0, z - 0.03), size="0.02", rgba="1 1 0 0.6")
        E(body, "site", name=f"{st.name}_label", pos=_v(0, 0, z + 0.02), size="0.01", rgba="0 0 0 0")


def _add_robot(world: etree._Element, recipe: Recipe, geo: CellGeometry) -> None:
    E = etree.SubElement
    base = E(world, "body", name="robot_base", pos="0 0 0", gravcomp="1")
    E(
        base,
        "geom",
        name="robot_plinth",
        type="cylinder",
        size=_v(TURRET_RADIUS_M + 0.05, 0.2),
        pos=_v(0, 0, 0.2),
        material="robot_mat",
        contype="0",
        conaffinity="0",
    )
    parent = base
    if recipe.placement is Placement.inline:
        E(
            world,
            "geom",
            name="track",
            type="box",
            contype="0",
            conaffinity="0",
            rgba="0.4 0.4 0.45 1",
            size=_v(geo.track_length_m / 2 + 0.6, 0.25, 0.02),
            pos=_v(geo.track_length_m / 2, 0, 0.02),
        )
        parent = E(base, "body", name="carriage", gravcomp="1")
        E(
            parent,
            "joint",
            name="travel",
            type="slide",
            axis="1 0 0",
            armature="60",
            damping="50",
            range=_v(-0.2, geo.track_length_m + 0.2),
        )
        E(
            parent,
            "geom",
            name="carriage_box",
            type="box",
            size="0.45 0.45 0.05",
            pos="0 0 0.45",
            mass="80",
            material="robot_mat",
            contype="0",
            conaffinity="0",
        )
    turret = E(parent, "body", name="turret", pos=_v(0, 0, 0.4), gravcomp="1")
    E(turret, "joint", name="theta", type="hinge", axis="0 0 1", armature="40", damping="50")
    E(
        turret,
        "geom",
        name="turret_column",
        type="cylinder",
        size=_v(TURRET_RADIUS_M, 0.25),
        pos="0 0 0.25",
        mass="60",
        material="robot_mat",
        contype="0",
        conaffinity="0",
    )
    gw, gl = geo.glass_w_m, geo.glass_l_m
    tine_y = 0.2 * gw
    clear = recipe.robot.guide_pin_clearance_mm * 1e-3
    lo, hi = geo.lift_range_m
    for h in range(geo.n_hands):
        yaw = geo.hand_yaw_rad[h]
        mount = E(turret, "body", name=f"hand{h}", euler=_v(0, 0, yaw), gravcomp="1")
        lift = E(mount, "body", name=f"hand{h}_lifter", pos=_v(0, 0, geo.hand_base_z_m[h] - 0.4), gravcomp="1")
        E(
            lift,
            "joint",
            name=f"hand{h}_lift",
            type="slide",
            axis="0 0 1",
            armature="20",
            damping="20",
            range=_v(lo, hi),
        )
        E(
            lift,
            "geom",
            name=f"hand{h}_shoulder",
            type="box",
            size="0.12 0.12 0.02",
            pos=_v(TURRET_RADIUS_M, 0, -0.04),
            mass="8",
            material="robot_mat",
            contype="0",
            conaffinity="0",
        )
        fork = E(lift, "body", name=f"hand{h}_fork", pos=_v(geo.r_home_m, 0, 0), gravcomp="1")
        E(
            fork,
            "joint",
            name=f"hand{h}_extend",
            type="slide",
            axis="1 0 0",
            armature="20",
            damping="20",
            range=_v(-0.02, geo.max_stroke_m + 0.05),
        )
        tine_l = 0.9 * gl
        for s, sy in enumerate((-1, 1)):
            E(
                fork,
                "geom",
                name=f"hand{h}_tine{s}",
                type="box",
                material="robot_mat",
                mass="3",
                size=_v(tine_l / 2, 0.03, 0.005),
                pos=_v(0, sy * tine_y, -2 * PAD_RADIUS_M),
            )
        E(
            fork,
            "geom",
            name=f"hand{h}_bridge",
            type="box",
            material="robot_mat",
            mass="2",
            contype="0",
            conaffinity="0",
            size=_v(0.03, tine_y + 0.03, 0.005),
            pos=_v(-tine_l / 2, 0, -2 * PAD_RADIUS_M),
        )
        k = 0
        for sx in (-1, 1):
            for sy in (-1, 1):
                E(
                    fork,
                    "geom",
                    name=f"hand{h}_pad{k}",
                    type="sphere",
                    material="pad_mat",
                    mass="0.05",
                    size=_f(PAD_RADIUS_M),
                    pos=_v(sx * 0.35 * gl, sy * tine_y, -PAD_RADIUS_M),
                )
                k += 1
        guide = [(sx * (gl / 2 + clear + GUIDE_PIN_RADIUS_M), sy * tine_y) for sx in (-1, 1) for sy in (-1, 1)]
        guide += [(sx * 0.3 * gl, sy * (gw / 2 + clear + GUIDE_PIN_RADIUS_M)) for sx in (-1, 1) for sy in (-1, 1)]
        for k, (x, y) in enumerate(guide):
            E(
                fork,
                "geom",
                name=f"hand{h}_guide{k}",
                type="capsule",
                material="pin_mat",
                mass="0.02",
                fromto=_v(x, y, -0.012, x, y, GUIDE_PIN_HEIGHT_M),
                size=_f(GUIDE_PIN_RADIUS_M),
            )
        E(fork, "site", name=f"hand{h}_presence_site", pos=_v(0, 0, -0.02), size="0.02", rgba="1 1 0 0.6")
        E(fork, "site", name=f"hand{h}_center", pos="0 0 0", size="0.01", rgba="0 0 0 0")


def _add_glass_pool(world: etree._Element, recipe: Recipe, geo: CellGeometry) -> None:
    E = etree.SubElement
    for g in range(pool_size(recipe)):
        body = E(world, "body", name=f"glass{g}", pos=_v(*park_position(geo, g)), gravcomp="1")
        E(body, "freejoint", name=f"glass{g}_joint")
        E(
            body,
            "geom",
            name=f"glass{g}_sheet",
            type="box",
            material="glass_mat",
            contype="1",
            conaffinity="1",
            size=_v(geo.glass_l_m / 2, geo.glass_w_m / 2, geo.glass_t_m / 2),
            mass=_f(recipe.glass.mass_kg),
        )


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
    xml = build_mjcf(recipe, geo)
    model = mujoco.MjModel.from_xml_string(xml)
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
