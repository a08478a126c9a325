"""Offscreen pictures of a compiled scene (MuJoCo with ``MUJOCO_GL=egl`` works on a CPU machine)."""

from __future__ import annotations

import math
import os
from pathlib import Path

from glasstwin.scene.compiler import CompiledScene


def render_png(scene: CompiledScene, path: str | Path, width: int = 1280, height: int = 960) -> Path:
    """Render the overview and perspective cameras side by side, one glass on the loader for scale."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import mujoco
    import numpy as np

    m = scene.model
    d = mujoco.MjData(m)
    st = scene.geometry.stations[scene.recipe.loader_index]
    adr = m.jnt_qposadr[m.joint("glass0_joint").id]
    d.qpos[adr : adr + 3] = (st.x_m, st.y_m, scene.geometry.glass_rest_z_m)
    d.qpos[adr + 3 : adr + 7] = (math.cos(st.heading_rad / 2), 0, 0, math.sin(st.heading_rad / 2))
    d.qpos[m.jnt_qposadr[m.joint("theta").id]] = st.heading_rad
    mujoco.mj_forward(m, d)
    w, h = min(width, m.vis.global_.offwidth), min(height, m.vis.global_.offheight)
    images = []
    with mujoco.Renderer(m, h, w) as renderer:
        for cam in ("overview", "perspective"):
            renderer.update_scene(d, camera=cam)
            images.append(renderer.render().copy())
    fig, axes = plt.subplots(1, 2, figsize=(2 * w / 100, h / 100), dpi=100)
    for ax, img, title in zip(axes, images, ("overview (top)", "perspective"), strict=True):
        ax.imshow(img)
        ax.set_title(f"{scene.recipe.name}: {title}")
        ax.axis("off")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    assert np.asarray(images[0]).std() > 0, "blank render"
    return path
