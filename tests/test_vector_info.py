"""The vector env's ``info_level``: the reduced levels give the same values as the full info for
the keys they keep, with Gymnasium's masks, through partial autoresets in every mode."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import biped_env  # noqa: F401  (registers the env)
from biped_env.pinned.vector import Biped5AFCVectorEnv
from tests.helpers import inline_pd

N = 4
METRICS_KEYS = {"joint_torque", "tracking_error", "termination_reason", "action_clipped", "foot_tipping",
                "foot_slipping"}


def _actions(plant, obs, k):
    """PD; copy 1 slammed to the limit now and then so that it falls and autoresets alone."""
    a = inline_pd(plant, obs)
    if k % 41 >= 15:
        a[1] = 1e4
    return a


def _lockstep(level, mode, steps=120):
    kwargs = {"max_episode_steps": 50, "autoreset_mode": mode}
    full = Biped5AFCVectorEnv(N, **kwargs)
    reduced = Biped5AFCVectorEnv(N, info_level=level, **kwargs)
    obs_f, info_f = full.reset(seed=3)
    obs_r, info_r = reduced.reset(seed=3)
    assert info_r.keys() == info_f.keys()  # reset info is always complete
    for k in range(steps):
        action = _actions(full.plant, obs_f, k)
        obs_f, rew_f, term_f, trunc_f, info_f = full.step(action)
        obs_r, rew_r, term_r, trunc_r, info_r = reduced.step(action)
        for key in obs_f:
            np.testing.assert_array_equal(obs_r[key], obs_f[key])
        np.testing.assert_array_equal(rew_r, rew_f)
        np.testing.assert_array_equal(term_r, term_f)
        np.testing.assert_array_equal(trunc_r, trunc_f)
        yield k, info_f, info_r


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_metrics_level_keeps_the_metric_keys_with_the_full_values(mode):
    seen_reset = False
    for k, info_f, info_r in _lockstep("metrics", mode):
        step_keys = {key for key in info_r
                     if not key.startswith("_") and key not in ("final_obs", "final_info")}
        reset_keys = {"time", "unstable"}  # reset info of copies autoreset in this step
        assert step_keys - reset_keys <= METRICS_KEYS, f"step {k}: {sorted(step_keys)}"
        seen_reset |= bool(step_keys & reset_keys)
        for key in step_keys & METRICS_KEYS:
            np.testing.assert_array_equal(info_r[f"_{key}"], info_f[f"_{key}"], err_msg=f"{key} at {k}")
            if info_f[key].dtype == object:
                assert list(info_r[key]) == list(info_f[key]), f"{key} at {k}"
            else:
                np.testing.assert_array_equal(info_r[key], info_f[key], err_msg=f"{key} at {k}")
        for key in step_keys & reset_keys:  # only the copies being reset carry these
            mask = info_r[f"_{key}"]
            assert mask.any() and not mask.all()
            np.testing.assert_array_equal(info_r[key][mask], info_f[key][mask], err_msg=f"{key} at {k}")
        if mode is AutoresetMode.SAME_STEP and "final_obs" in info_f:
            assert "final_obs" in info_r
            np.testing.assert_array_equal(info_r["_final_obs"], info_f["_final_obs"])
    assert seen_reset  # the run did exercise a partial autoreset


def test_metrics_level_without_foot_drops_the_foot_keys():
    envs = Biped5AFCVectorEnv(2, info_level="metrics", foot=None)
    obs, _ = envs.reset(seed=0)
    _, _, _, _, info = envs.step(inline_pd(envs.plant, obs))
    assert set(info) == {"joint_torque", "tracking_error", "termination_reason", "action_clipped",
                         "_joint_torque", "_tracking_error", "_termination_reason", "_action_clipped"}


def test_none_level_has_only_autoreset_info():
    for k, info_f, info_r in _lockstep("none", AutoresetMode.NEXT_STEP):
        if "time" in info_r:  # copies reset this step: their reset info, masked
            assert set(info_r) == {"time", "_time", "tracking_error", "_tracking_error", "unstable",
                                   "_unstable"}
            np.testing.assert_array_equal(info_r["_time"], info_f["_time"] & ~info_f["_joint_torque"])
        else:
            assert info_r == {}, f"step {k}"


def test_info_masks_are_separate_arrays():
    envs = Biped5AFCVectorEnv(3)
    obs, _ = envs.reset(seed=0)
    _, _, _, _, info = envs.step(inline_pd(envs.plant, obs))
    info["_time"][0] = False  # a user edits one mask
    assert info["_tracking_error"].all() and info["_joint_torque"].all()


def test_bad_info_level_is_rejected_by_name():
    with pytest.raises(ValueError, match="info_level"):
        Biped5AFCVectorEnv(2, info_level="lean")
    with pytest.raises(ValueError, match="info_level"):
        gym.make_vec("Biped5AFC-v0", num_envs=2, info_level=None)
