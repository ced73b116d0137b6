"""Offscreen rendering: env.render() in rgb_array and depth_array, the lazy GL context, the fast
preset, the reference-pose ghost, RenderCollection, and the numpy text overlay."""

from __future__ import annotations

import copy

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.wrappers import RenderCollection

import biped_env  # noqa: F401  (registers the env, selects EGL)
from biped_env import overlay
from biped_env.pinned.env import Biped5AFCEnv
from biped_env.rendering import FAST_SCENE_FLAGS, OffscreenRenderer, PoseGhost, RenderSettings

W, H = 160, 120
# Distance (m) along the side camera's view axis (+y) from the camera to the sagittal plane y = 0.
SIDE_CAMERA_DISTANCE = 2.6
# Half-thickness (m) in y of the thickest robot geom (torso capsule radius 0.045).
ROBOT_HALF_DEPTH = 0.045
# Geom group of the robot's visual geoms (assets/biped5.xml, class "visual").
ROBOT_GROUP = 2


def _env(mode: str = "rgb_array", **kwargs) -> Biped5AFCEnv:
    env = Biped5AFCEnv(mode, width=W, height=H, render_fast=True, **kwargs)
    env.reset(seed=0)
    return env


def _without_robot() -> mujoco.MjvOption:
    option = mujoco.MjvOption()
    option.geomgroup[ROBOT_GROUP] = 0
    return option


def test_rgb_array_shows_the_robot():
    env = _env()
    image = env.render()
    assert image.shape == (H, W, 3) and image.dtype == np.uint8
    assert image.std() > 5.0  # not a blank frame
    empty = env.renderer.render(env.data, scene_option=_without_robot())
    robot = np.abs(image.astype(int) - empty.astype(int)).sum(axis=2) > 30
    # The robot (1.4 m tall, upright at x = 0) covers a tall, thin region near the middle.
    rows, cols = np.nonzero(robot)
    assert robot.sum() > 100
    assert rows.max() - rows.min() > 0.5 * H
    assert cols.max() - cols.min() < 0.3 * W
    env.close()


def test_depth_array_is_metres_along_the_view_axis():
    env = _env("depth_array")
    depth = env.render()
    assert depth.shape == (H, W) and depth.dtype == np.float32
    assert np.all(np.isfinite(depth)) and depth.min() > 0
    empty = env.renderer.render(env.data, depth=True, scene_option=_without_robot())
    robot = depth < empty - 1e-3
    assert robot.sum() > 50
    # The side camera looks along +y from y = -2.6 m: robot pixels are at the sagittal plane's
    # distance, within the geoms' half-thickness (silhouette pixels graze the far side), and the
    # visible surfaces face the camera, so most are in front of the plane.
    assert np.all(np.abs(depth[robot] - SIDE_CAMERA_DISTANCE) < ROBOT_HALF_DEPTH + 0.005)
    assert SIDE_CAMERA_DISTANCE - ROBOT_HALF_DEPTH < np.median(depth[robot]) < SIDE_CAMERA_DISTANCE
    env.close()


def test_renderer_is_lazy_and_survives_close_cycles():
    env = _env()
    assert env._renderer is None or not env._renderer.is_open  # no GL context before render
    first = env.render()
    assert env.renderer.is_open
    clone = copy.deepcopy(env)  # an open context is not copied: the clone makes its own
    assert not clone.renderer.is_open
    np.testing.assert_array_equal(clone.render(), first)
    clone.close()
    for _ in range(3):
        env.close()
        assert env._renderer is None or not env._renderer.is_open
        np.testing.assert_array_equal(env.render(), first)
    env.close()
    env.close()  # idempotent


def test_render_changes_with_the_state():
    env = _env()
    before = env.render()
    env.step(env.plant.action_from_axis_torque(np.full(5, 400.0)))
    for _ in range(150):
        env.step(np.zeros(5))
    after = env.render()
    assert np.abs(after.astype(int) - before.astype(int)).mean() > 1.0
    env.close()


def test_fast_preset_switches_scene_effects_off():
    default = Biped5AFCEnv("rgb_array", width=W, height=H, render_fast=False)
    fast = _env()
    default.reset(seed=0)
    a, b = default.render(), fast.render()
    # Without the skybox the sky is the black clear colour; with it, a blue gradient.
    assert b[:10].mean() < 5.0 < a[:10].mean()
    flags = mujoco.mjtRndFlag
    assert set(FAST_SCENE_FLAGS) == {flags.mjRND_SHADOW, flags.mjRND_REFLECTION, flags.mjRND_SKYBOX}
    for flag in FAST_SCENE_FLAGS:
        assert fast.renderer.renderer.scene.flags[flag] == 0
        assert default.renderer.renderer.scene.flags[flag] == 1
    default.close()
    fast.close()


def test_render_collection_wrapper():
    env = RenderCollection(gym.make("biped_env:Biped5AFC-v0", render_mode="rgb_array", width=W, height=H,
                                    render_fast=True))
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(5, dtype=np.float32))
    frames = env.render()
    assert len(frames) == 4  # reset + 3 steps
    assert all(f.shape == (H, W, 3) and f.dtype == np.uint8 for f in frames)
    assert env.render() == []  # popped
    env.close()


def test_pose_ghost_kinematics_and_drawing():
    env = _env()
    ghost = PoseGhost(env.model, env.index)
    theta = np.array([0.385, 0.370, 0.100, 0.260, 0.050])  # the paper's target (rad)
    ghost.set_theta(theta)
    # Each link body's orientation is its absolute angle θ_k about +y.
    for k, body in enumerate(env.index.link_body_ids):
        r = ghost.data.xmat[body].reshape(3, 3)
        assert np.arctan2(r[0, 2], r[0, 0]) == pytest.approx(theta[k], abs=1e-12)
    qpos = env.data.qpos.copy()
    plain = env.render()
    with_ghost = env.renderer.render(env.data, ghost=ghost)
    np.testing.assert_array_equal(env.data.qpos, qpos)  # the env's state is untouched
    diff = np.abs(with_ghost.astype(int) - plain.astype(int)).sum(axis=2) > 20
    assert diff.sum() > 50
    # The leaning ghost appears to the right (+x) of the upright robot.
    assert np.nonzero(diff)[1].mean() > W / 2
    with pytest.raises(ValueError, match="theta"):
        ghost.set_theta(np.zeros(4))
    with pytest.raises(ValueError, match="rgba"):
        PoseGhost(env.model, env.index, rgba=(1.0, 1.0, 1.0, 2.0))
    env.close()


def test_render_settings_validation():
    with pytest.raises(ValueError, match="width"):
        RenderSettings(width=0)
    with pytest.raises(TypeError, match="fast"):
        RenderSettings(fast="yes")
    env = _env()
    with pytest.raises(ValueError, match="camera"):
        OffscreenRenderer(env.model, RenderSettings(camera="nope"))
    with pytest.raises(ValueError, match="exceed"):
        OffscreenRenderer(env.model, RenderSettings(width=4000, height=3000))
    env.close()


def test_overlay_text_and_lamp():
    image = np.zeros((40, 120, 3), dtype=np.uint8)
    w, h = overlay.draw_text(image, "t = 1.25 s", 2, 2, scale=2, background=None, padding=0)
    assert (w, h) == overlay.text_size("t = 1.25 s", 2)
    assert h == 16 and 40 < w < 100  # 8·scale px per line, a proportional font
    ink = image.sum(axis=2) > 0
    assert ink[:, :w].any() and not ink[:, w + 4:].any() and not ink[h + 4:].any()
    # Clipped at the border without error.
    overlay.draw_text(image, "clipped text", 100, 30, scale=3)
    # A TrueType font (DejaVu Sans, drawn by Pillow): proportional and antialiased.
    assert overlay.font_path().name == "DejaVuSans-Bold.ttf" and overlay.font_path().is_file()
    assert overlay.text_size("iiii", 2)[0] < overlay.text_size("WWWW", 2)[0]
    coverage = overlay.text_coverage("AFC-CA", 3)
    assert ((coverage > 0.05) & (coverage < 0.95)).any()
    assert not np.array_equal(overlay.text_mask("PD"), overlay.text_mask("AFC"))
    lamp = np.zeros((21, 21, 3), dtype=np.uint8)
    overlay.draw_lamp(lamp, 10, 10, 6, True)
    assert tuple(lamp[10, 10]) == (255, 60, 40)
    overlay.draw_lamp(lamp, 10, 10, 6, False)
    assert tuple(lamp[10, 10]) == (70, 70, 70)
    with pytest.raises(ValueError, match="scale"):
        overlay.text_mask("x", scale=0)
    with pytest.raises(TypeError, match="image"):
        overlay.draw_text(np.zeros((4, 4)), "x", 0, 0)


def test_overlay_trace_joins_points_and_clips():
    image = np.zeros((20, 10, 3), dtype=np.uint8)
    values = np.array([0.0, 1.0, np.nan, 0.5, 0.5, 2.0, -1.0, 0.0, 0.0, 1.0])
    overlay.draw_trace(image, 0, 0, 10, 11, values, 0.0, 1.0, colour=(255, 255, 255))
    ink = image[..., 0] > 0
    assert ink[10, 0] and ink[0, 1]  # low → bottom row of the box, high → top row
    assert not ink[:, 2].any()  # NaN: no point
    assert ink[5, 3] and ink[5, 4] and ink[0, 5] and ink[10, 6]  # mid; clipped above and below
    assert ink[0:11, 6].all()  # a jump is drawn as a vertical run, no gap
    assert not ink[11:].any()  # nothing outside the box
    with pytest.raises(ValueError, match="values"):
        overlay.draw_trace(image, 0, 0, 5, 5, values, 0.0, 1.0)
