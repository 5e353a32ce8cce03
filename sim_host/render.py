"""Offscreen camera frames: RGB and a per-pixel object-id segmentation.

Needs an OpenGL backend; set MUJOCO_GL=egl (GPU or Mesa) or osmesa before mujoco is imported.
Renderers are cached per image size because creating a GL context is slow.
"""

from __future__ import annotations

import mujoco
import numpy as np

from sim_host.sim import HAND_OWNER, Sim
from sim_host.world import CAMERAS, OFFSCREEN_SIZE

BACKGROUND_SEGMENT = 0  # table, floor and empty space
GRIPPER_SEGMENT = -1  # palm and fingers


class Camera:
    """Renders one :class:`Sim` from its named cameras."""

    def __init__(self, sim: Sim) -> None:
        self.sim = sim
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        owner = sim.geom_owner
        self._segment = np.where(owner >= 1, owner, BACKGROUND_SEGMENT)
        self._segment = np.where(owner == HAND_OWNER, GRIPPER_SEGMENT, self._segment)

    def _renderer(self, width: int, height: int) -> mujoco.Renderer:
        key = (width, height)
        if key not in self._renderers:
            self._renderers[key] = mujoco.Renderer(self.sim.model, height=height, width=width)
        return self._renderers[key]

    def render(
        self, width: int = 320, height: int = 240, camera: str = "top"
    ) -> tuple[np.ndarray, np.ndarray]:
        """(H, W, 3) uint8 RGB and (H, W) int32 object ids (0 background, -1 gripper)."""
        if camera not in CAMERAS:
            raise ValueError(f"unknown camera {camera!r} (known: {', '.join(CAMERAS)})")
        max_w, max_h = OFFSCREEN_SIZE
        if not (1 <= width <= max_w and 1 <= height <= max_h):
            raise ValueError(f"image size {width}x{height} outside 1x1..{max_w}x{max_h}")
        renderer = self._renderer(width, height)
        renderer.update_scene(self.sim.data, camera=camera)
        rgb = renderer.render().copy()
        renderer.enable_segmentation_rendering()
        try:
            renderer.update_scene(self.sim.data, camera=camera)
            raw = renderer.render()
        finally:
            renderer.disable_segmentation_rendering()
        ids, types = raw[..., 0], raw[..., 1]
        is_geom = (types == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0)
        seg = np.full(ids.shape, BACKGROUND_SEGMENT, dtype=np.int32)
        seg[is_geom] = self._segment[ids[is_geom]]
        return rgb, seg

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()
