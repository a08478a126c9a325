"""The compiled MJCF scene as Rerun entities: every body with its visible geoms, and a status tile per chamber.

Each body is logged at ``cell/bodies/<body>``: a body that never moves gets its pose once (static), a
moving one gets its pose on the timeline from the recorder (:mod:`glasstwin.review.recorder`). Its
geoms are drawn solid in their material colours, the meshes with vertex normals so they shade. The
glass bodies get no static geometry: their sheets are drawn on the timeline in their state's colour.
Each chamber gets a tile on its stage (``cell/status/<chamber>``) whose colour and label the recorder
sets as the chamber's state changes.
"""

from __future__ import annotations

import mujoco
import numpy as np
import rerun as rr

from glasstwin.scene.compiler import PIN_LENGTH_M, CompiledScene

HIDDEN_GROUP = 3  # geoms in this group and above are not drawn (MuJoCo's viewer hides them too)
TILE_HALF_HEIGHT_M = 0.006


def hex_rgba(color: str, alpha: int = 255) -> tuple[int, int, int, int]:
    """``#rrggbb`` as an RGBA tuple of 0-255 channels."""
    return int(color[1:3], 16), int(color[3:5], 16), int(color[5:7], 16), alpha


def _rgba(rgba: np.ndarray) -> tuple[int, int, int, int]:
    return tuple(int(round(255 * float(x))) for x in rgba)  # type: ignore[return-value]


def moving_bodies(model: mujoco.MjModel) -> list[int]:
    """The bodies that move: those with a joint on them or on any body above them."""

    def moves(b: int) -> bool:
        while b > 0:
            if model.body_jntnum[b] > 0:
                return True
            b = model.body_parentid[b]
        return False

    return [b for b in range(1, model.nbody) if moves(b)]


def geom_colors(model: mujoco.MjModel, gs: list[int]) -> list[tuple[int, int, int, int]]:
    """A geom's colour is its material's where it has one (MuJoCo keeps the default in geom_rgba)."""
    m = model
    return [_rgba(m.mat_rgba[m.geom_matid[g]] if m.geom_matid[g] >= 0 else m.geom_rgba[g]) for g in gs]


def mesh_entity(model: mujoco.MjModel, g: int) -> rr.Mesh3D:
    """A mesh geom, solid in its material's colour, its vertices in its body's frame."""
    m = model
    mid = m.geom_dataid[g]
    v0, nv = m.mesh_vertadr[mid], m.mesh_vertnum[mid]
    f0, nf = m.mesh_faceadr[mid], m.mesh_facenum[mid]
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, m.geom_quat[g])
    verts = m.mesh_vert[v0 : v0 + nv] @ R.reshape(3, 3).T + m.geom_pos[g]
    faces = m.mesh_face[f0 : f0 + nf]
    normals = np.zeros_like(verts)  # per vertex, the area-weighted mean of its faces' normals
    face_n = np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]])
    for k in range(3):
        np.add.at(normals, faces[:, k], face_n)
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    return rr.Mesh3D(
        vertex_positions=verts,
        triangle_indices=faces,
        vertex_normals=normals,
        albedo_factor=geom_colors(model, [g])[0],
    )


def capsule_half(model: mujoco.MjModel, g: int) -> np.ndarray:
    """Capsules3D starts at its translation and runs along its local z; MuJoCo's are centred."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, model.geom_quat[g])
    return R.reshape(3, 3)[:, 2] * model.geom_size[g][1]


def log_scene(
    rec: rr.RecordingStream,
    scene: CompiledScene,
    data: mujoco.MjData,
    moving: list[int],
    body_names: list[str],
    glass_body_ids: list[int],
) -> None:
    """Log the bodies, their geoms and the chambers' status tiles as static entities.

    ``data`` is set to the model's initial pose (``mj_forward``): the poses of the bodies that never move.
    """
    m = scene.model
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    mujoco.mj_forward(m, data)
    T = mujoco.mjtGeom
    glass = set(glass_body_ids)
    for b in range(1, m.nbody):
        path = f"cell/bodies/{body_names[b]}"
        if b not in moving:
            pose = rr.Transform3D(translation=data.xpos[b], quaternion=np.roll(data.xquat[b], -1))
            rec.log(path, pose, static=True)
        if b in glass:
            continue  # drawn on the timeline, in its state's colour (RerunRecorder.on_step)
        by_type: dict[int, list[int]] = {}
        for g in range(m.ngeom):
            # Groups 0-2 are what MuJoCo's viewer shows by default; the models keep the primitives
            # that only carry mass or collide under a visual mesh in group 3.
            if m.geom_bodyid[g] == b and m.geom_group[g] < HIDDEN_GROUP:
                by_type.setdefault(int(m.geom_type[g]), []).append(g)
        for g in by_type.get(int(T.mjGEOM_MESH), []):
            rec.log(f"{path}/meshes/{m.geom(g).name or g}", mesh_entity(m, g), static=True)
        q = lambda gs: [np.roll(m.geom_quat[g], -1) for g in gs]  # noqa: E731  wxyz -> xyzw
        if gs := by_type.get(int(T.mjGEOM_BOX)):
            rec.log(
                f"{path}/boxes",
                rr.Boxes3D(
                    half_sizes=[m.geom_size[g] for g in gs],
                    centers=[m.geom_pos[g] for g in gs],
                    quaternions=q(gs),
                    colors=geom_colors(m, gs),
                    fill_mode="solid",
                ),
                static=True,
            )
        if gs := by_type.get(int(T.mjGEOM_SPHERE)):
            rec.log(
                f"{path}/spheres",
                rr.Ellipsoids3D(
                    half_sizes=[[m.geom_size[g][0]] * 3 for g in gs],
                    centers=[m.geom_pos[g] for g in gs],
                    colors=geom_colors(m, gs),
                    fill_mode="solid",
                ),
                static=True,
            )
        if gs := by_type.get(int(T.mjGEOM_CYLINDER)):
            rec.log(
                f"{path}/cylinders",
                rr.Cylinders3D(
                    lengths=[2 * m.geom_size[g][1] for g in gs],
                    radii=[m.geom_size[g][0] for g in gs],
                    centers=[m.geom_pos[g] for g in gs],
                    quaternions=q(gs),
                    colors=geom_colors(m, gs),
                    fill_mode="solid",
                ),
                static=True,
            )
        if gs := by_type.get(int(T.mjGEOM_CAPSULE)):
            rec.log(
                f"{path}/capsules",
                rr.Capsules3D(
                    lengths=[2 * m.geom_size[g][1] for g in gs],
                    radii=[m.geom_size[g][0] for g in gs],
                    translations=[m.geom_pos[g] - capsule_half(m, g) for g in gs],
                    quaternions=q(gs),
                    colors=geom_colors(m, gs),
                    fill_mode="solid",
                ),
                static=True,
            )
    log_status_tiles(rec, scene)


def log_status_tiles(rec: rr.RecordingStream, scene: CompiledScene) -> None:
    """A tile on each chamber's stage, on the pedestal under the pins; its colour and label come with its state."""
    top_z = scene.geometry.stage_z_m - PIN_LENGTH_M + TILE_HALF_HEIGHT_M + 0.001
    for k, st in enumerate(scene.geometry.stations):
        rec.log(
            f"cell/status/{scene.recipe.chambers[k].name}",
            rr.Boxes3D.from_fields(
                centers=[[st.x_m, st.y_m, top_z]],
                half_sizes=[[st.stage_l_m / 2, st.stage_w_m / 2, TILE_HALF_HEIGHT_M]],
                quaternions=[[0.0, 0.0, np.sin(st.heading_rad / 2), np.cos(st.heading_rad / 2)]],
                fill_mode="solid",
                show_labels=True,
            ),
            static=True,
        )


def glass_box(scene: CompiledScene, color: tuple[int, int, int, int]) -> rr.Boxes3D:
    """A glass sheet of the recipe's size, solid in ``color``, in its body's frame."""
    geo = scene.geometry
    return rr.Boxes3D(half_sizes=[[geo.glass_l_m / 2, geo.glass_w_m / 2, geo.glass_t_m / 2]], colors=[color], fill_mode="solid")


SHEET_NODES = 16  # a bent sheet's mesh in a recording: at most this many nodes a side


def sheet_mesh(x_m, y_m, w_m: np.ndarray, of_strength: np.ndarray, thickness_m: float) -> rr.Mesh3D:
    """A bent sheet as a mesh in its body's frame: x along the hand, y across, z its deflection (its underside at
    the supports on the rigid box's underside), on at most :data:`SHEET_NODES` of the model's nodes a side, each
    vertex coloured by its stress as a fraction of the strength: green at 0, yellow at a half, red from 1."""
    i = np.unique(np.linspace(0, len(x_m) - 1, min(SHEET_NODES, len(x_m))).round().astype(int))
    j = np.unique(np.linspace(0, len(y_m) - 1, min(SHEET_NODES, len(y_m))).round().astype(int))
    across, along = np.asarray(x_m)[i], np.asarray(y_m)[j]
    xx, yy = np.meshgrid(across, along, indexing="ij")
    w = w_m[np.ix_(i, j)]
    vertices = np.stack([yy.ravel(), xx.ravel(), w.ravel() - thickness_m / 2], axis=1)
    f = np.clip(of_strength[np.ix_(i, j)].ravel(), 0.0, 1.0)
    red = np.clip(2.0 * f, 0.0, 1.0)
    green = np.clip(2.0 * (1.0 - f), 0.0, 1.0)
    colors = (255 * np.stack([red, green, np.zeros_like(f), np.ones_like(f)], axis=1)).astype(np.uint8)
    ni, nj = len(i), len(j)
    idx = np.arange(ni * nj).reshape(ni, nj)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    triangles = np.concatenate([np.stack([a, b, c], axis=1), np.stack([a, c, d], axis=1)])
    return rr.Mesh3D(vertex_positions=vertices, triangle_indices=triangles, vertex_colors=colors)
