"""Offscreen rendering, created lazily so that an env that never renders opens no GL context.

On Linux without a display, ``import biped_env`` sets ``MUJOCO_GL=egl`` (unless already set) before
MuJoCo is imported; EGL with Mesa's software rasteriser works on machines without a GPU.

:class:`OffscreenRenderer` draws one MjData from a named camera, optionally with a translucent
"ghost" of a second pose added to the scene (:class:`PoseGhost`: e.g. the reference pose θ̄, so
that a viewer sees the tracking error). The "fast" preset switches shadows, reflections and the
skybox off; under software rendering that is about 4× faster (``benchmarks/render_speed.py``).
"""

from __future__ import annotations

import os
import sys
from typing import Any

import mujoco
import numpy as np

__all__ = ["RenderSettings", "OffscreenRenderer", "PoseGhost", "FAST_SCENE_FLAGS", "GHOST_RGBA",
           "require_display"]

# Scene flags switched off by the "fast" preset: under software rendering shadows and
# reflections dominate the frame time (docs/video.md).
FAST_SCENE_FLAGS = (
    mujoco.mjtRndFlag.mjRND_SHADOW,
    mujoco.mjtRndFlag.mjRND_REFLECTION,
    mujoco.mjtRndFlag.mjRND_SKYBOX,
)


def require_display() -> None:
    """Raise RuntimeError (saying why) where a ``render_mode="human"`` window cannot open.

    MuJoCo's viewer needs GLFW and a display; without one GLFW aborts the whole interpreter (a C
    assertion, not an exception), so the env checks first: on Linux, ``DISPLAY`` or
    ``WAYLAND_DISPLAY`` must be set.
    """
    if not sys.platform.startswith("linux"):
        return
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise RuntimeError(
            'render_mode="human" needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set); '
            'use render_mode="rgb_array" on a headless machine')


# Colour of the reference-pose ghost (RGBA, 0..1): pale and mostly transparent.
GHOST_RGBA = (0.95, 0.95, 0.95, 0.3)


class PoseGhost:
    """A second copy of the robot's pose, drawn translucent by :meth:`OffscreenRenderer.render`.

    Holds its own ``MjData`` (only its kinematics are ever computed). :meth:`set_theta` poses it
    at link angles θ (rad, the paper's axes) through q = A⁻¹·θ (docs/model.md).

    Args:
      model: the env's MjModel.
      index: the env's model index (:class:`biped_env.pinned.model.ModelIndex` or the walking
        model's): ``qpos_adr`` (joint addresses) and ``axis_from_joint`` (the axis map A).
      rgba: colour and opacity of the ghost, each in [0, 1].
    """

    def __init__(self, model: mujoco.MjModel, index: Any,
                 rgba: tuple[float, float, float, float] = GHOST_RGBA) -> None:
        rgba_arr = np.asarray(rgba, dtype=np.float32)
        if rgba_arr.shape != (4,) or not np.all((rgba_arr >= 0) & (rgba_arr <= 1)):
            raise ValueError(f"rgba must be 4 numbers in [0, 1], got {rgba!r}")
        self.model = model
        self.data = mujoco.MjData(model)
        self.rgba = rgba_arr
        self._qpos_adr = np.asarray(index.qpos_adr)
        self._joint_from_axis = np.linalg.inv(np.asarray(index.axis_from_joint, dtype=np.float64))
        mujoco.mj_kinematics(model, self.data)

    def set_theta(self, theta: np.ndarray) -> None:
        """Pose the ghost at link angles ``theta`` (rad, shape (5,))."""
        theta = np.asarray(theta, dtype=np.float64)
        if theta.shape != (self._joint_from_axis.shape[0],) or not np.all(np.isfinite(theta)):
            raise ValueError(f"theta must be {self._joint_from_axis.shape[0]} finite angles, got {theta!r}")
        self.data.qpos[self._qpos_adr] = self._joint_from_axis @ theta  # q = A⁻¹·θ
        mujoco.mj_kinematics(self.model, self.data)

    def add_to(self, scene: mujoco.MjvScene, option: mujoco.MjvOption) -> None:
        """Append the robot's moving geoms at the ghost pose to ``scene``, translucent."""
        first = scene.ngeom
        mujoco.mjv_addGeoms(self.model, self.data, option, mujoco.MjvPerturb(),
                            mujoco.mjtCatBit.mjCAT_DYNAMIC, scene)
        for i in range(first, scene.ngeom):
            geom = scene.geoms[i]
            geom.rgba[:] = self.rgba
            geom.transparent = 1
            geom.castshadow = 0
            geom.reflectance = 0.0
            geom.matid = -1
            geom.category = mujoco.mjtCatBit.mjCAT_DECOR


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
        self._option = mujoco.MjvOption()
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

    def render(self, data: mujoco.MjData, depth: bool = False, *, ghost: PoseGhost | None = None,
               scene_option: mujoco.MjvOption | None = None, out: np.ndarray | None = None) -> np.ndarray:
        """An (H, W, 3) uint8 image, or an (H, W) float32 depth map in metres.

        Args:
          data: the state to draw (of this renderer's model, or of an identical one).
          depth: a depth map instead of colour.
          ghost: a translucent second pose added to the scene (e.g. the reference pose).
          scene_option: MuJoCo visualisation options (geom groups shown, ...); None = default.
          out: a preallocated array to render into (shape and dtype of the result).
        """
        renderer = self._ensure()
        if depth:
            renderer.enable_depth_rendering()
        else:
            renderer.disable_depth_rendering()
        option = scene_option if scene_option is not None else self._option
        renderer.update_scene(data, camera=self.camera_id, scene_option=option)
        if self.settings.fast:
            for flag in FAST_SCENE_FLAGS:
                renderer.scene.flags[flag] = 0
        if ghost is not None:
            ghost.add_to(renderer.scene, option)
        return renderer.render(out=out)

    def close(self) -> None:
        """Free the GL context (idempotent)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict:
        # GL contexts do not pickle (Gymnasium #1161): drop it; a copy re-creates its own.
        state = self.__dict__.copy()
        state["_renderer"] = None
        state.pop("_option", None)  # MjvOption does not pickle; this one is always the default
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._option = mujoco.MjvOption()

    def __deepcopy__(self, memo: dict) -> OffscreenRenderer:
        clone = OffscreenRenderer.__new__(OffscreenRenderer)
        memo[id(self)] = clone
        clone.__setstate__(self.__getstate__())
        clone.model = memo.get(id(self.model), self.model)
        return clone
