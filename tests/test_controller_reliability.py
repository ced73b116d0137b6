"""Reliability of the controllers (issue 6): invalid parameters raise ValueError, observations with
missing keys raise KeyError/ValueError naming the key, controllers deepcopy and pickle with their
state, and AFC-CA far outside its stable K_in range ends the episode as unstable, never raising.

Interface-level only (``X.from_env(env, **params)``, ``reset()``, ``__call__(obs) -> action``) with
the parameter names the controllers define (``k_in``, ``kp``, ``filter_tau``): a renamed or missing
parameter fails these tests instead of skipping them.
"""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest

import controllers
from biped_env.pinned.env import Biped5AFCEnv
from biped_env.sim.sensors import REALISTIC_NOISE
from tests._reliability import assert_same_step

ALL = ("PDController", "AFCCAController", "ComputedTorqueController")
# The AFC-CA inertia-estimate factor is K_in in the paper (IN = K_in·diag(H), eq. 10).
K_IN = "k_in"
PD_GAIN = "kp"


def controller_class(name: str):
    return getattr(controllers, name)  # AttributeError (a failure) if it is gone


def make_env(**kwargs) -> Biped5AFCEnv:
    kwargs.setdefault("sensor_noise", REALISTIC_NOISE)
    return Biped5AFCEnv(**kwargs)


def rollout(env, ctrl, obs, steps: int) -> tuple[list, list, dict]:
    actions, results = [], []
    for _ in range(steps):
        action = ctrl(obs)
        assert np.all(np.isfinite(action)), f"{type(ctrl).__name__} gave a non-finite action {action}"
        actions.append(np.array(action, dtype=np.float64))
        result = env.step(action)
        results.append(result)
        obs = result[0]
        if result[2]:
            break
    return actions, results, obs


# ---------------------------------------------------------------------------------- parameters
@pytest.mark.parametrize("bad", [-1.0, -1e-3, math.nan, math.inf, -math.inf])
def test_afcca_invalid_k_in_raises_value_error(bad):
    cls = controller_class("AFCCAController")
    env = make_env()
    with pytest.raises(ValueError, match=K_IN):
        cls.from_env(env, **{K_IN: bad})


@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf])
@pytest.mark.parametrize("cls_name", ["PDController", "ComputedTorqueController"])
def test_pd_gain_invalid_raises_value_error(cls_name, bad):
    cls = controller_class(cls_name)
    env = make_env()
    cls.from_env(env, **{PD_GAIN: 900.0})  # the name exists (a TypeError here fails the test)
    with pytest.raises(ValueError, match=PD_GAIN):
        cls.from_env(env, **{PD_GAIN: bad})


@pytest.mark.parametrize("cls_name", ALL)
def test_unknown_parameter_raises_type_error(cls_name):
    cls = controller_class(cls_name)
    with pytest.raises(TypeError, match="no_such_gain"):
        cls.from_env(make_env(), no_such_gain=1.0)


@pytest.mark.parametrize("cls_name", ALL)
def test_parameters_are_frozen(cls_name):
    ctrl = controller_class(cls_name).from_env(make_env())
    params = ctrl.params
    field = next(iter(params.__dataclass_fields__))
    with pytest.raises((AttributeError, TypeError)):
        setattr(params, field, 0.0)


# ---------------------------------------------------------------------------------- observations
@pytest.mark.parametrize(("cls_name", "key"), [
    ("AFCCAController", "current"),
    ("AFCCAController", "theta_ddot_meas"),
    ("PDController", "theta"),
    ("PDController", "theta_dot"),
    ("AFCCAController", "theta"),
    ("ComputedTorqueController", "theta"),
])
def test_observation_missing_a_key_raises_naming_it(cls_name, key):
    env = make_env()
    ctrl = controller_class(cls_name).from_env(env)
    ctrl.reset()
    obs, _ = env.reset(seed=0)
    ctrl(obs)  # a full observation works
    broken = {k: v for k, v in obs.items() if k != key}
    with pytest.raises((KeyError, ValueError)) as info:
        ctrl(broken)
    assert key in str(info.value)


# ---------------------------------------------------------------------------------- copies
def _copy_pickle(obj):
    return pickle.loads(pickle.dumps(obj))


@pytest.mark.parametrize("copier", [copy.deepcopy, _copy_pickle], ids=["deepcopy", "pickle"])
@pytest.mark.parametrize("cls_name", ALL)
def test_controller_copy_mid_run_continues_identically(cls_name, copier):
    cls = controller_class(cls_name)
    env = make_env()
    ctrl = cls.from_env(env)
    ctrl.reset()
    obs, _ = env.reset(seed=8)
    _, results, obs = rollout(env, ctrl, obs, 150)
    assert not results[-1][2]
    env2, ctrl2 = copier(env), copier(ctrl)
    obs2 = obs
    for k in range(150):
        a, a2 = ctrl(obs), ctrl2(obs2)
        np.testing.assert_array_equal(a, a2, err_msg=f"action differs at {k}")
        r, r2 = env.step(a), env2.step(a2)
        assert_same_step(r, r2, k)
        obs, obs2 = r[0], r2[0]


@pytest.mark.parametrize("cls_name", ALL)
def test_controller_reset_forgets_the_previous_episode(cls_name):
    cls = controller_class(cls_name)
    env = make_env()
    used = cls.from_env(env)
    used.reset()
    obs, _ = env.reset(seed=1)
    rollout(env, used, obs, 120)
    used.reset()
    fresh = cls.from_env(env)
    fresh.reset()
    obs, _ = env.reset(seed=2)
    for k in range(60):
        a, b = used(obs), fresh(obs)
        np.testing.assert_array_equal(a, b, err_msg=f"step {k}")
        obs = env.step(a)[0]


# ---------------------------------------------------------------------------------- faults
def _afcca(env, k_in: float, bare: bool):
    cls = controller_class("AFCCAController")
    params = {K_IN: k_in}
    if bare:  # no low-pass on the estimate: the bare loop of docs/model.md (stable for K_in < ~0.2)
        params["filter_tau"] = None
    ctrl = cls.from_env(env, **params)
    ctrl.reset()
    return cls, ctrl


def _check_contract(results) -> None:
    for obs_k, reward, terminated, _, info in results:
        finite = all(np.isfinite(v).all() for v in obs_k.values())
        assert finite or info["unstable"], "non-finite observation passed off as fine"
        assert math.isfinite(reward) and terminated == info["unstable"]


def _clean_episode_after(env, cls) -> None:
    """After the fault: reset gives an episode, with a sane controller, equal to a fresh env's."""
    sane, fresh_ctrl = cls.from_env(env), cls.from_env(env)
    sane.reset()
    fresh_ctrl.reset()
    fresh_env = make_env()
    obs, info = env.reset(seed=4)
    obs_f, _ = fresh_env.reset(seed=4)
    assert info["unstable"] is False
    _, r1, _ = rollout(env, sane, obs, 200)
    _, r2, _ = rollout(fresh_env, fresh_ctrl, obs_f, 200)
    for k, (a, b) in enumerate(zip(r1, r2, strict=True)):
        assert_same_step(a, b, k)
    assert not r1[-1][2]


@pytest.mark.parametrize("k_in", [3.0, 50.0, 1e4])
def test_bare_afcca_far_outside_the_stable_range_ends_as_unstable(k_in):
    """docs/model.md: the unfiltered loop is stable only for small K_in; far beyond it the robot is
    thrown out of the sane range: terminated=True, info['unstable'], never an exception."""
    env = make_env()
    cls, ctrl = _afcca(env, k_in, bare=True)
    obs, _ = env.reset(seed=0)
    _, results, _ = rollout(env, ctrl, obs, 2000)
    _check_contract(results)
    assert results[-1][2] and results[-1][4]["unstable"], f"K_in = {k_in} did not diverge in 2 s"
    # Staying terminated until reset, without raising.
    assert env.step(ctrl(results[-1][0]))[2]
    _clean_episode_after(env, cls)


@pytest.mark.parametrize("k_in", [50.0, 1e4])
def test_filtered_afcca_far_outside_the_stable_range_keeps_the_contract(k_in):
    """With the default estimate filter an absurd K_in drives the motors into a torque-limit cycle
    (measured: every action clipped, |θ| up to ~1.4 rad) that may stay inside theta_limit; the env
    must still never raise, never return non-finite values as fine, and reset cleanly."""
    env = make_env()
    cls, ctrl = _afcca(env, k_in, bare=False)
    obs, _ = env.reset(seed=0)
    _, results, _ = rollout(env, ctrl, obs, 2000)
    _check_contract(results)
    live = [r for r in results if not r[2]]
    assert np.mean([r[4]["action_clipped"] for r in live]) > 0.5  # it is saturated, not tracking
    _clean_episode_after(env, cls)
