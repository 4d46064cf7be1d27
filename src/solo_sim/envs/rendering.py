"""Frames for ``render_mode="rgb_array"``: a Trace row's pose, from the scene's ``track`` camera.

Uses the project's offscreen renderer (``solo_sim.render``: the same camera and GL context, and
the same ``RenderUnavailable`` message when there is no OpenGL). MuJoCo picks its GL backend at
import: set ``MUJOCO_GL=egl`` (or ``osmesa``) first, or call
``solo_sim.render.select_gl_backend()`` before anything imports ``mujoco``.
"""

import mujoco
import numpy as np

from .. import render
from ..trace import I_POS, I_QUAT


class FrameRenderer:
    """Renders poses on its own MjData (the run's MjData is never touched)."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.renderer = render._renderer(model, width, height)

    def frame(self, row: np.ndarray) -> np.ndarray:
        """An (H, W, 3) uint8 image of the pose recorded in ``row``."""
        self.data.qpos[0:3] = row[I_POS : I_POS + 3]
        self.data.qpos[3:7] = row[I_QUAT : I_QUAT + 4]
        mujoco.mj_forward(self.model, self.data)  # the trackcom camera needs the subtree CoM
        self.renderer.update_scene(self.data, camera=render.CAMERA)
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()
