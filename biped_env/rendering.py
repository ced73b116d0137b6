"""Offscreen rendering, created lazily so that an env that never renders opens no GL context.

On Linux without a display, ``import biped_env`` sets ``MUJOCO_GL=egl`` (unless already set) before
MuJoCo is imported; EGL with Mesa's software rasteriser works on machines without a GPU.
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["RenderSettings", "OffscreenRenderer", "FAST_SCENE_FLAGS"]

# Scene flags switched off by the "fast" preset: under software rendering shadows and
# reflections dominate the frame time (NOTES.md §5).
FAST_SCENE_FLAGS = (
    mujoco.mjtRndFlag.mjRND_SHADOW,
    mujoco.mjtRndFlag.mjRND_REFLECTION,
    mujoco.mjtRndFlag.mjRND_SKYBOX,
)


class RenderSettings:
    """Validated render options.

    Args:
      width, height: image size, pixels.
      camera: camera name or id in the scene (default "side", the sagittal view); -1 = free.
      fast: switch shadows, reflections and skybox off.
    """

    def __init__(self, width: int = 640, height: int = 480, camera: str | int = "side",
                 fast: bool = False) -> None:
        for name, value in (("width", width), ("height", height)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if not isinstance(camera, (str, int, np.integer)) or isinstance(camera, bool):
            raise TypeError(f"camera must be a camera name or id, got {camera!r}")
        if not isinstance(fast, bool):
            raise TypeError(f"fast must be a bool, got {fast!r}")
        self.width, self.height, self.camera, self.fast = int(width), int(height), camera, fast


class OffscreenRenderer:
    """Wraps ``mujoco.Renderer``; the GL context is created on the first :meth:`render`."""

    def __init__(self, model: mujoco.MjModel, settings: RenderSettings) -> None:
        self.model = model
        self.settings = settings
        self._renderer: mujoco.Renderer | None = None
        if isinstance(settings.camera, str):
            camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, settings.camera)
            if camera_id < 0:
                raise ValueError(f"camera: the scene has no camera named '{settings.camera}'")
        else:
            camera_id = int(settings.camera)
            if not -1 <= camera_id < model.ncam:
                raise ValueError(f"camera: id {camera_id} out of range [-1, {model.ncam})")
        self.camera_id = camera_id
        if settings.width > model.vis.global_.offwidth or settings.height > model.vis.global_.offheight:
            raise ValueError(
                f"width/height {settings.width}x{settings.height} exceed the scene's offscreen "
                f"buffer {model.vis.global_.offwidth}x{model.vis.global_.offheight}"
            )

    @property
    def is_open(self) -> bool:
        """Whether a GL context exists."""
        return self._renderer is not None

    def _ensure(self) -> mujoco.Renderer:
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, self.settings.height, self.settings.width)
            if self.settings.fast:
                for flag in FAST_SCENE_FLAGS:
                    self._renderer.scene.flags[flag] = 0
        return self._renderer

    @property
    def renderer(self) -> mujoco.Renderer:
        """The underlying ``mujoco.Renderer`` (created if needed)."""
        return self._ensure()

    def render(self, data: mujoco.MjData, depth: bool = False) -> np.ndarray:
        """An (H, W, 3) uint8 image, or an (H, W) float32 depth map in metres."""
        renderer = self._ensure()
        if depth:
            renderer.enable_depth_rendering()
        else:
            renderer.disable_depth_rendering()
        renderer.update_scene(data, camera=self.camera_id)
        if self.settings.fast:
            for flag in FAST_SCENE_FLAGS:
                renderer.scene.flags[flag] = 0
        return renderer.render()

    def close(self) -> None:
        """Free the GL context (idempotent)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict:
        # GL contexts do not pickle (Gymnasium #1161): drop it; a copy re-creates its own.
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state

    def __deepcopy__(self, memo: dict) -> OffscreenRenderer:
        clone = OffscreenRenderer.__new__(OffscreenRenderer)
        memo[id(self)] = clone
        clone.__dict__.update(self.__getstate__())
        clone.model = memo.get(id(self.model), self.model)
        return clone
