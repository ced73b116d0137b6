"""What an RL user meets first: Gymnasium's checks on wrapped stacks, the action wrapper,
key selection, the action-shape message, render_mode="human" without a display."""

import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import biped_env  # noqa: F401  (registers the env)
from biped_env.wrappers import RL_KEYS, FlattenObservation, NormalizedAction, flat_layout

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _stack(**kwargs):
    env = gym.make("Biped5AFC-v0", torque_limit=150.0, **kwargs)
    env = NormalizedAction(env)
    return FlattenObservation(env, keys=RL_KEYS)


@pytest.mark.filterwarnings("ignore:.*is different from the unwrapped version")
def test_check_env_passes_on_the_wrapped_stack_and_spec_rebuilds_it():
    check_env(_stack(), skip_render_check=True)
    check_env(FlattenObservation(gym.make("Biped5AFC-v0")), skip_render_check=True)
    # NormalizeObservation keeps running statistics, so check_env's determinism test is not for
    # it; the spec still rebuilds the whole stack.
    env = gym.wrappers.NormalizeObservation(_stack())
    rebuilt = gym.make(env.spec)
    assert rebuilt.observation_space == env.observation_space == gym.spaces.Box(-np.inf, np.inf, (35,))
    assert rebuilt.action_space == env.action_space
    names = [spec.name for spec in env.spec.additional_wrappers]
    assert names == ["NormalizedAction", "FlattenObservation", "NormalizeObservation"]
    assert env.spec.additional_wrappers[1].kwargs == {"keys": list(RL_KEYS)}
    a = np.full(5, 0.5, np.float32)
    env.reset(seed=3)
    rebuilt.reset(seed=3)
    np.testing.assert_array_equal(env.step(a)[0], rebuilt.step(a)[0])


def test_flatten_key_selection():
    env = FlattenObservation(gym.make("Biped5AFC-v0"), keys=["current", "theta"])
    obs, _ = env.reset(seed=0)
    assert obs.shape == (10,) and env.layout == {"current": slice(0, 5), "theta": slice(5, 10)}
    dict_obs = env.unwrapped._observation()
    np.testing.assert_array_equal(obs[5:10], dict_obs["theta"])
    full = FlattenObservation(gym.make("Biped5AFC-v0"))
    assert full.observation_space.shape == (65,) and full.layout == flat_layout()
    assert "accelerometer" not in RL_KEYS and len(RL_KEYS) == 7
    for bad in (["theta", "nope"], ["theta", "theta"], []):
        with pytest.raises(ValueError, match="keys"):
            FlattenObservation(gym.make("Biped5AFC-v0"), keys=bad)
    with pytest.raises(TypeError, match="keys"):
        FlattenObservation(gym.make("Biped5AFC-v0"), keys="theta")


def test_normalized_action_scales_to_the_torque_limit():
    limits = (150.0, 150.0, 120.0, 150.0, 100.0)
    env = NormalizedAction(gym.make("Biped5AFC-v0", torque_limit=limits, disturbance=None))
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (5,), np.float32)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1.0, -1.0, 0.5, 2.0, -0.25], np.float32))
    np.testing.assert_allclose(info["joint_torque"], [150.0, -150.0, 60.0, 150.0, -25.0], rtol=1e-12)
    np.testing.assert_allclose(env.reverse_action(np.array(limits)), 1.0)
    with pytest.raises(ValueError, match="Action dimension mismatch"):
        env.step(np.zeros(4, np.float32))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full(5, np.nan, np.float32))
    with pytest.raises(ValueError, match="torque_limit"):
        NormalizedAction(gym.make("Biped5AFC-v0", torque_limit=np.inf))


@pytest.mark.parametrize("batched", [False, True])
def test_wrong_action_shape_says_action_dimension_mismatch(batched):
    env = gym.make_vec("Biped5AFC-v0", num_envs=2) if batched else gym.make("Biped5AFC-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="Action dimension mismatch") as err:
        env.step(np.zeros(4, np.float32))
    assert "shape" in str(err.value)  # our own message is still there


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["Biped5AFC-v0", "Biped5Walk-v0"])
def test_human_render_without_display_raises_instead_of_aborting(env_id):
    """GLFW aborts the interpreter without a display: run it in a child process, which must
    exit normally having caught a RuntimeError that says why (both bases share the check)."""
    code = ("import gymnasium as gym, biped_env\n"
            f"try:\n    gym.make({env_id!r}, render_mode='human')\n"
            "except RuntimeError as err:\n    print('RAISED', err)\n")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL")}
    env["PYTHONPATH"] = ROOT
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "RAISED" in out.stdout and "display" in out.stdout


@pytest.mark.slow
def test_subsampled_record_video_writes_a_real_time_clip(tmp_path):
    pytest.importorskip("moviepy")
    import imageio.v3 as iio

    from biped_env.wrappers import SubsampledRecordVideo

    env = gym.make("Biped5AFC-v0", render_mode="rgb_array", render_fast=True, width=64, height=48,
                   max_episode_steps=200)
    env = SubsampledRecordVideo(env, str(tmp_path / "videos"), fps=50, name_prefix="clip")
    assert env.steps_per_frame == 20
    env.reset(seed=0)
    for _ in range(200):
        *_, truncated, _ = env.step(np.zeros(5, np.float32))
    assert truncated
    assert len(env.recorded_frames) == 11  # t = 0, 0.02, ..., 0.2 s: the 0.2 s episode in real time
    env.close()
    path = tmp_path / "videos" / "clip-episode-0.mp4"
    frames = list(iio.imiter(path))
    assert len(frames) in (10, 11)  # (moviepy may drop the last frame when it writes)
    assert iio.immeta(path)["fps"] == 50.0 and frames[0].shape == (48, 64, 3)
    for bad in (30, 0, 2.5):
        with pytest.raises(ValueError, match="fps"):
            SubsampledRecordVideo(gym.make("Biped5AFC-v0", render_mode="rgb_array"), str(tmp_path), fps=bad)


def test_flatten_works_on_the_walking_env_too():
    env = FlattenObservation(gym.make("Biped5Walk-v0"))
    obs, _ = env.reset(seed=0)
    raw = env.unwrapped._observation() if hasattr(env.unwrapped, "_observation") else None
    total = sum(int(np.prod(s.shape)) for s in env.unwrapped.observation_space.values())
    assert obs.shape == (total,) and list(env.layout)[:8] == [
        "theta", "theta_dot", "theta_ddot_meas", "theta_ref", "theta_dot_ref", "theta_ddot_ref",
        "accelerometer", "current"]
    if raw is not None:
        for key, sl in env.layout.items():
            np.testing.assert_array_equal(obs[sl], np.ravel(raw[key]))
    small = FlattenObservation(gym.make("Biped5Walk-v0"), keys=["phase", "theta"])
    assert small.reset(seed=0)[0].shape == (6,)
    with pytest.raises(ValueError, match="keys"):
        FlattenObservation(gym.make("Biped5AFC-v0"), keys=["phase"])
    with pytest.raises(TypeError, match="Dict"):
        FlattenObservation(FlattenObservation(gym.make("Biped5AFC-v0")))
