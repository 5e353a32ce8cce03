"""Offscreen camera frames: RGB and a per-pixel object-id segmentation.

Needs an OpenGL backend; set MUJOCO_GL=egl (GPU or Mesa) or osmesa before mujoco is imported.
Every scene is a new MjModel, so every scene needs new render contexts. Creating a GL context
costs ~0.5 s on a software GL, so one GL context serves the whole process
(:class:`SharedContextRenderer`) and only the cheap per-model MuJoCo context is made per
scene and image size: ~15 ms.
"""

from __future__ import annotations

import contextlib
import threading

import mujoco
import numpy as np
from mujoco import gl_context

from sim_host.sim import HAND_OWNER, Sim
from sim_host.world import CAMERAS, OFFSCREEN_SIZE

BACKGROUND_SEGMENT = 0  # table, floor and empty space
GRIPPER_SEGMENT = -1  # palm and fingers
MAX_GEOM = 10_000  # mujoco.Renderer's default scene capacity

_shared_context = None
_shared_lock = threading.Lock()


def shared_gl_context():
    """The process's one GL context, made on first use (None without a GL backend class)."""
    global _shared_context
    with _shared_lock:
        if _shared_context is None and gl_context.GLContext is not None:
            _shared_context = gl_context.GLContext(*OFFSCREEN_SIZE)
        return _shared_context


class SharedContextRenderer(mujoco.Renderer):
    """mujoco.Renderer on the shared GL context: only the model's MjrContext (and scene) are
    its own, and closing frees only those. The attributes set here are the ones
    mujoco.Renderer.__init__ sets (mujoco 3.x), so render() and update_scene() work as-is."""

    def __init__(self, model: mujoco.MjModel, height: int, width: int) -> None:
        self._gl_context = None
        self._mjr_context = None
        visual = model.vis.global_  # offscreen buffers of exactly this size: cheaper
        visual.offwidth, visual.offheight = width, height
        self._width, self._height, self._model = width, height, model
        self._scene = mujoco.MjvScene(model=model, maxgeom=MAX_GEOM)
        self._scene_option = mujoco.MjvOption()
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._gl_context = shared_gl_context()
        if self._gl_context is not None:
            self._gl_context.make_current()
        self._mjr_context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_50.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._mjr_context)
        self._mjr_context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._depth_rendering = False
        self._segmentation_rendering = False

    def close(self) -> None:
        if self._mjr_context is not None:
            if self._gl_context is not None:
                self._gl_context.make_current()
            self._mjr_context.free()
        self._mjr_context = None
        self._gl_context = None  # shared: never freed here

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # at exit the EGL display may be gone already
            self.close()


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
            self._renderers[key] = SharedContextRenderer(self.sim.model, height, width)
        return self._renderers[key]

    def render(
        self, width: int = 320, height: int = 240, camera: str = "top", segmentation: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """(H, W, 3) uint8 RGB and (H, W) int32 object ids (0 background, -1 gripper), or
        None for the ids when ``segmentation`` is off (half the cost)."""
        if camera not in CAMERAS:
            raise ValueError(f"unknown camera {camera!r} (known: {', '.join(CAMERAS)})")
        max_w, max_h = OFFSCREEN_SIZE
        if not (1 <= width <= max_w and 1 <= height <= max_h):
            raise ValueError(f"image size {width}x{height} outside 1x1..{max_w}x{max_h}")
        renderer = self._renderer(width, height)
        renderer.update_scene(self.sim.data, camera=camera)
        rgb = renderer.render().copy()
        if not segmentation:
            return rgb, None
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
