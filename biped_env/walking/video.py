"""Videos of the walking env: controllers side by side, tracking camera, reference ghost, overlay.

:func:`write_walk_comparison` runs one ``Biped5Walk-v0`` per controller from ``reset(seed)``,
renders each from the ``track`` camera (which follows the hip) with a translucent ghost of the
reference pose θ̄ (the virtual constraints at the current phase, standing on the actual stance
foot), draws a label, the time, the steps and the speed (DejaVu Sans via Pillow,
:mod:`biped_env.overlay`), puts the panels side by side and writes an MP4 (and optionally a
still PNG).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from biped_env.overlay import draw_text
from biped_env.rendering import GHOST_RGBA, OffscreenRenderer, PoseGhost, RenderSettings
from biped_env.video import write_video
from biped_env.world.gait import joint_from_theta

__all__ = ["WalkGhost", "write_walk_comparison"]

# qpos indices of (pitch, hip_st, knee_st, hip_sw, knee_sw) for stance leg 0 / 1.
_QPOS_OF = ((2, 3, 4, 5, 6), (2, 5, 6, 3, 4))


class WalkGhost(PoseGhost):
    """The reference pose of the walking robot, drawn translucent: θ̄ with its stance foot on the
    robot's actual stance foot."""

    def __init__(self, env: Any, rgba: tuple[float, float, float, float] = GHOST_RGBA) -> None:
        self.model = env.model
        self.data = mujoco.MjData(env.model)
        self.rgba = np.asarray(rgba, dtype=np.float32)
        self._env = env
        mujoco.mj_kinematics(self.model, self.data)

    def pose(self, theta_ref: np.ndarray, stance: int) -> None:
        """Pose the ghost at θ̄ (rad, stance-relative) standing on the current stance foot."""
        env = self._env
        foot = env.foot_positions()[stance]  # (x, z) of the stance sphere's centre, m
        rel = joint_from_theta(theta_ref)
        q = self.data.qpos
        q[list(_QPOS_OF[stance])] = rel
        l1, l2 = (link.length for link in env.plant.params.links[:2])
        q[0] = foot[0] + l1 * math.sin(theta_ref[0]) + l2 * math.sin(theta_ref[1])
        q[1] = foot[1] + l1 * math.cos(theta_ref[0]) + l2 * math.cos(theta_ref[1])
        mujoco.mj_kinematics(self.model, self.data)


def _panel(renderer: OffscreenRenderer, env: Any, ghost: WalkGhost | None, obs: dict, label: str,
           steps: int, fell: str | None) -> np.ndarray:
    if ghost is not None:
        ghost.pose(obs["theta_ref"], int(obs["stance"][0]))
    image = renderer.render(env.data, ghost=ghost).copy()
    h = image.shape[0]
    scale = max(1, h // 180)
    t = env.data.time
    speed = (env.data.qpos[0] - env.sim.start_qpos[0]) / t if t > 0 else 0.0  # hip displacement / t
    _, label_h = draw_text(image, label, 2 * scale, 2 * scale, scale=scale + 1)
    draw_text(image, f"t = {t:5.2f} s   steps {steps}\nmean speed {speed:4.2f} m/s", 2 * scale,
              3 * scale + label_h, scale=scale)
    if fell:
        draw_text(image, f"fell: {fell}", 2 * scale, h - 12 * scale, scale=scale, colour=(255, 90, 70))
    return image


def write_walk_comparison(path: str | os.PathLike, still_path: str | os.PathLike | None = None, *,
                          controllers: Sequence[str] = ("afc", "pd"), seconds: float = 6.0,
                          fps: float = 30.0, width: int = 480, height: int = 360, seed: int = 0,
                          still_at: float = 1.6, ghost: bool = True,
                          env_kwargs: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Walk each controller (registry names, e.g. "afc", "pd", "ct") side by side into an MP4.

    Returns ``{"path", "frames", "still"}``.
    """
    from biped_env.walking.env import Biped5WalkEnv
    from controllers import controller_class

    names = {"afc": "AFC-CA", "pd": "PD", "ct": "computed torque"}
    runs = []
    for kind in controllers:
        env = Biped5WalkEnv(**dict(env_kwargs or {}))
        ctrl = controller_class(kind).from_env(env)
        obs, _ = env.reset(seed=seed)
        ctrl.reset()
        settings = RenderSettings(width, height, "track", fast=True)
        runs.append({"env": env, "ctrl": ctrl, "obs": obs, "label": names.get(kind, kind), "steps": 0,
                     "fell": None, "renderer": OffscreenRenderer(env.model, settings),
                     "ghost": WalkGhost(env) if ghost else None})
    dt = runs[0]["env"].dt
    per_frame = max(1, round(1.0 / (fps * dt)))
    n_frames = int(seconds * fps)
    still_frame = min(n_frames - 1, int(round(still_at * fps)))
    still = None

    def frames():
        nonlocal still
        for k in range(n_frames):
            panels = [_panel(r["renderer"], r["env"], r["ghost"], r["obs"], r["label"], r["steps"], r["fell"])
                      for r in runs]
            frame = np.concatenate(panels, axis=1)
            if k == still_frame:
                still = frame
            yield frame
            for r in runs:
                for _ in range(per_frame):
                    if r["fell"]:
                        break
                    r["obs"], _, terminated, _, info = r["env"].step(r["ctrl"](r["obs"]))
                    r["steps"] = info["step_count"]
                    if terminated:
                        r["fell"] = info["termination_reason"]

    count = write_video(path, frames(), fps=1.0 / (per_frame * dt))
    if still_path is not None and still is not None:
        from PIL import Image

        Path(still_path).parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(still).save(still_path)
    for r in runs:
        r["renderer"].close()
    return {"path": str(path), "frames": count, "still": None if still_path is None else str(still_path)}
