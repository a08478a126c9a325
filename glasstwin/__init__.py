"""glasstwin: a physical digital twin of display-glass transfer robots.

Importing the package picks an offscreen OpenGL backend when no display is set (so that a server
or CI machine does not print GLFW errors when dm_control or MuJoCo's renderer loads) and registers
the Gymnasium environment ``glasstwin/Cell-v0``.
"""

from __future__ import annotations

import os

if "MUJOCO_GL" not in os.environ and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ["MUJOCO_GL"] = "egl"
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


GYM_ENV_ID = "glasstwin/Cell-v0"


def _register_gymnasium() -> None:
    try:
        import gymnasium
    except ImportError:  # gymnasium missing: the rest of the package still works
        return
    if GYM_ENV_ID not in gymnasium.registry:
        gymnasium.register(id=GYM_ENV_ID, entry_point="glasstwin.envs.gym_env:GlassTwinGymEnv")


_register_gymnasium()
