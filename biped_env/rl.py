"""The RL-ready configuration of ``Biped5AFC-v0`` and a torch-free evaluation of any policy.

The configuration (:data:`RL_ENV_KWARGS`, built by :func:`make_rl_env`) is the paper's task (step
reference θ̄, 50 N·m pulses, 2 s at 1 kHz) on realistic motors:

* ``actuators="rabbit"``: RABBIT-class geared motors (N = 50, reflected rotor inertia 0.83 kg·m²,
  gearbox friction, a 0.5 ms current loop) whose peak current gives **150 N·m** per joint
  (``biped_env.model.actuators``). The paper's direct drives accept 1e4 N·m, where 1 % of the action
  range is already 100 N·m and a random policy slams the robot over at once.
* the default reward (``reward_survive`` + ``reward_tracking``): 1 per step up, minus the
  tracking error in rad, so holding the pose beats falling.

:func:`make_rl_env` wraps it for a learner: :class:`biped_env.wrappers.NormalizedAction`
(a ∈ [−1, 1]⁵ → τ = 150·a N·m) and :class:`biped_env.wrappers.FlattenObservation` with
:data:`biped_env.wrappers.RL_KEYS` (35 floats: θ, θ̇, θ̈ measured, θ̄, θ̇̄, θ̈̄, currents; no raw
accelerometers). The observation's scales differ by orders of magnitude (docs/rl.md), so
normalise it: ``gymnasium.wrappers.NormalizeObservation`` or SB3's
``VecNormalize`` (what ``benchmarks/rl/baseline.py`` uses).

:func:`evaluate` runs any actor (a controller of ``controllers/`` or a trained policy through an
adapter) on the same configuration, with and without the disturbance, and reports the ATE
(:func:`biped_env.metrics.ate`, rad), the disturbance-induced error (``biped_env.metrics``), the
return, and whether and when it fell.

**Walking.** :func:`make_walk_rl_env` is the same for ``Biped5Walk-v0``: 5 ms control
(:data:`WALK_RL_CONTROL_PERIOD`), 10 s episodes (2,000 steps), a start noise of ±0.01 rad, rad/s
(:data:`WALK_RL_RESET_NOISE`), the reward of :class:`biped_env.walking.rl_task.WalkRLTask` (walking
beats every way of falling), actions in [−1, 1] (τ = 150 N·m · a), and a flat 46-float
observation (:data:`WALK_RL_KEYS`) divided by measured scales and clipped to ±5
(:func:`walk_obs_scales`). :func:`evaluate_walk` runs any actor on it.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from biped_env import metrics
from biped_env.walking.env import WALK_REWARD_KWARGS
from biped_env.walking.rl_task import WalkRLTask
from biped_env.wrappers import RL_KEYS, FlattenObservation, NormalizedAction, ScaleObservation

__all__ = ["RL_ENV_KWARGS", "make_rl_env", "evaluate", "FlatPolicyActor", "WALK_RL_KEYS",
           "WALK_RL_CONTROL_PERIOD", "WALK_RL_RESET_NOISE", "WALK_OBS_CLIP", "walk_rl_env_kwargs",
           "make_walk_rl_env", "walk_obs_scales", "walk_flat_layout", "evaluate_walk"]

RL_ENV_KWARGS: dict[str, Any] = {"actuators": "rabbit"}


def make_rl_env(normalize_obs: bool = False, **overrides: Any) -> gym.Env:
    """``Biped5AFC-v0`` with :data:`RL_ENV_KWARGS` (``overrides`` win), actions in [−1, 1],
    a flat 35-float observation; ``normalize_obs`` adds ``gymnasium.wrappers.NormalizeObservation``
    (running statistics, so not for ``check_env``'s determinism test)."""
    env = gym.make("Biped5AFC-v0", **{**RL_ENV_KWARGS, **overrides})
    env = FlattenObservation(NormalizedAction(env), keys=RL_KEYS)
    return gym.wrappers.NormalizeObservation(env) if normalize_obs else env


class FlatPolicyActor:
    """Turns a policy on the RL stack's flat, normalised observation and [−1, 1] actions into an
    actor on the Dict env (N·m), for :func:`evaluate`.

    Args:
      predict: flat observation (35,) → action in [−1, 1] (5,), e.g. a trained SB3 model's
        ``lambda o: model.predict(normalize(o), deterministic=True)[0]``.
      scale: N·m per unit action (the env's torque limit, ``NormalizedAction.scale``).
    """

    def __init__(self, predict: Callable[[np.ndarray], np.ndarray], scale: np.ndarray) -> None:
        self.predict = predict
        self.scale = np.asarray(scale, dtype=np.float64)

    def reset(self) -> None:
        """Stateless."""

    def __call__(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        flat = np.concatenate([np.ravel(obs[key]) for key in RL_KEYS])
        return np.clip(np.asarray(self.predict(flat), dtype=np.float64), -1.0, 1.0) * self.scale


def _episode(actor: Callable, seed: int, env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    env = gym.make("Biped5AFC-v0", **env_kwargs)
    obs, _ = env.reset(seed=seed)
    if hasattr(actor, "reset"):
        actor.reset()
    total, errors, theta, reason = 0.0, [], [], None
    while True:
        obs, reward, terminated, truncated, info = env.step(actor(obs))
        total += reward
        errors.append(info["tracking_error"])
        theta.append(env.unwrapped.true_state()[0])
        if terminated or truncated:
            reason = info["termination_reason"]
            break
    env.close()
    return {"return": float(total), "steps": len(errors), "fell": bool(terminated),
            "termination_reason": reason, "ate": metrics.ate(errors), "theta": np.array(theta),
            "dt": env.unwrapped.dt}


def evaluate(actor: Callable, seed: int = 0, **overrides: Any) -> dict[str, Any]:
    """One episode of ``actor`` (Dict observation → joint torques, N·m; ``reset()`` if it has one)
    on the RL-ready configuration (``overrides`` win), and one without the disturbance.

    Returns a JSON-ready dict: ``return``, ``steps``, ``fell``, ``time_up_s`` (time before the
    episode ended, s), ``termination_reason``, ``ate_rad`` (−mean reward_tracking over the episode),
    ``disturbance_induced_error_rad`` (mean |θ_dist − θ_undist| over the samples both runs have,
    ``biped_env.metrics.disturbance_induced_error``), ``undisturbed_fell``.
    """
    kwargs = {**RL_ENV_KWARGS, **overrides}
    disturbed = _episode(actor, seed, kwargs)
    undisturbed = _episode(actor, seed, {**kwargs, "disturbance": None})
    n = min(disturbed["steps"], undisturbed["steps"])
    die = metrics.disturbance_induced_error(disturbed["theta"][:n], undisturbed["theta"][:n])
    return {
        "return": disturbed["return"],
        "steps": disturbed["steps"],
        "fell": disturbed["fell"],
        "time_up_s": disturbed["steps"] * disturbed["dt"],
        "termination_reason": disturbed["termination_reason"],
        "ate_rad": disturbed["ate"],
        "disturbance_induced_error_rad": float(die),
        "undisturbed_fell": undisturbed["fell"],
    }


# ------------------------------------------------------------------ walking
# The walking observation a policy needs, in this order (46 floats): the pinned env's 35 (θ, θ̇,
# θ̈ measured, θ̄, θ̇̄, θ̈̄, currents) and the walking keys: stance, phase, time_in_step,
# base_velocity (ẋ, ż), hip_height, foot_contact (stance, swing), ground_force (Fx, Fz),
# speed_command (the commanded speed, m/s; the gait's without a command). No raw
# accelerometer block: SB3 takes the (5, 2, 3) array for an image, and theta_ddot_meas is the
# angular acceleration it gives.
WALK_RL_KEYS: tuple[str, ...] = RL_KEYS + ("stance", "phase", "time_in_step", "base_velocity", "hip_height",
                                           "foot_contact", "ground_force", "speed_command")

# 5 ms (200 Hz): AFC-CA, PD and CT walk the 10 s at 1, 2 and 5 ms; at 10 ms PD and CT still walk
# but AFC-CA falls after 5.87 s (its force estimate lags a touchdown by a whole period). With
# SB3's γ = 0.99 the horizon 1/(1 − γ) = 100 steps is 0.5 s, one gait step (0.482 s); at 1 kHz it
# was 0.1 s. Measured by ``python -m benchmarks.rl.walk_rl`` (docs/results/walk_rl.json).
WALK_RL_CONTROL_PERIOD = 0.005  # s
# Uniform start noise on the joint angles (rad) and rates (rad/s) around the orbit's fixed point:
# AFC-CA, PD and CT walk from 20 of 20 seeds at 0.01; at 0.02 all three fall from seed 1.
WALK_RL_RESET_NOISE = 0.01
WALK_OBS_CLIP = 5.0  # the scaled observation's bound: 5× the key's 99th percentile |x|

_SCALES_FILE = Path(__file__).parent / "walking" / "rl_obs_scales.json"


def walk_rl_env_kwargs(**overrides: Any) -> dict[str, Any]:
    """The RL-ready walking configuration as ``Biped5Walk-v0`` keyword arguments:
    ``control_period`` = :data:`WALK_RL_CONTROL_PERIOD`, ``reset_noise_scale`` =
    :data:`WALK_RL_RESET_NOISE` and ``task`` = a :class:`WalkRLTask` (``overrides`` win; reward
    keywords such as ``fall_pitch=`` go into the task instead, unless ``task`` is given)."""
    rewards = {key: overrides.pop(key) for key in WALK_REWARD_KWARGS if key in overrides}
    if "task" not in overrides:
        overrides["task"] = WalkRLTask(**rewards)
    elif rewards:
        raise ValueError(f"task= and {', '.join(f'{key}=' for key in rewards)} were both given: set the "
                         f"reward through the task alone")
    return {"control_period": WALK_RL_CONTROL_PERIOD, "reset_noise_scale": WALK_RL_RESET_NOISE, **overrides}


def walk_obs_scales(keys: Sequence[str] = WALK_RL_KEYS) -> np.ndarray:
    """The flat scale vector of ``keys`` (each key's entries share one scale, in its unit): the
    99th percentile of |x| over AFC-CA's walks on the RL-ready configuration (5 seeds × 10 s,
    ``biped_env/walking/rl_obs_scales.json``, written by ``python -m benchmarks.rl.walk_rl``);
    1 where that is 0."""
    table = json.loads(_SCALES_FILE.read_text())["scales"]
    from biped_env.walking.core import WALK_OBS_LAYOUT

    unknown = [key for key in keys if key not in table]
    if unknown:
        raise ValueError(f"keys: no measured scale for {unknown}; known: {list(table)}")
    return np.concatenate([np.full(int(np.prod(WALK_OBS_LAYOUT[key][0])), table[key] or 1.0) for key in keys])


def walk_flat_layout(keys: Sequence[str] = WALK_RL_KEYS) -> dict[str, slice]:
    """Index range of each key in :func:`make_walk_rl_env`'s flat observation with ``keys``."""
    from biped_env.walking.core import WALK_OBS_LAYOUT

    layout, start = {}, 0
    for key in keys:
        size = int(np.prod(WALK_OBS_LAYOUT[key][0]))
        layout[key] = slice(start, start + size)
        start += size
    return layout


def make_walk_rl_env(normalize_obs: bool = False, keys: Sequence[str] = WALK_RL_KEYS,
                     scale_obs: bool = True, **overrides: Any) -> gym.Env:
    """``Biped5Walk-v0`` with :func:`walk_rl_env_kwargs` (``overrides`` win) for a learner.

    The stack: :class:`~biped_env.wrappers.NormalizedAction` (a ∈ [−1, 1]⁴ → τ = 150 N·m · a),
    :class:`~biped_env.wrappers.FlattenObservation` with ``keys`` (:data:`WALK_RL_KEYS`: 46 floats;
    :func:`walk_flat_layout` gives the slices), and unless ``scale_obs`` is False
    :class:`~biped_env.wrappers.ScaleObservation`: each key divided by its measured scale
    (:func:`walk_obs_scales`) and clipped to ±:data:`WALK_OBS_CLIP`, so the impact spikes (at a
    touchdown the ground force reaches 77× its 99th percentile, θ̈ 152×: docs/results/walk_rl.json)
    stay bounded;
    ``normalize_obs`` adds ``gymnasium.wrappers.NormalizeObservation`` (running statistics, so not
    for ``check_env``'s determinism test).

    ``keys`` that leave out any of :data:`WALK_RL_KEYS` warn (a UserWarning naming them): the
    pinned env's :data:`~biped_env.wrappers.RL_KEYS` drop phase, stance and the base state, and a
    policy without them cannot tell where in the step it is.

    The episode is 10 s of simulated time (``episode_duration``, ``biped_env.registration``):
    ⌈10 s / control_period⌉ = 2,000 steps at 5 ms.
    """
    keys = tuple(keys)
    dropped = [key for key in WALK_RL_KEYS if key not in keys]
    if dropped:
        warnings.warn(f"keys: the walking observation without {dropped}; a walking policy needs them "
                      f"(biped_env.rl.WALK_RL_KEYS)", UserWarning, stacklevel=2)
    env = gym.make("Biped5Walk-v0", **walk_rl_env_kwargs(**overrides))
    env = FlattenObservation(NormalizedAction(env), keys=keys)
    if env.observation_space.shape != (sum(s.stop - s.start for s in walk_flat_layout(keys).values()),):
        raise ValueError(f"keys: the flat observation {env.observation_space.shape} does not match the keys")
    if scale_obs:
        env = ScaleObservation(env, walk_obs_scales(keys), clip=WALK_OBS_CLIP)
    return gym.wrappers.NormalizeObservation(env) if normalize_obs else env


def evaluate_walk(actor: Callable, seed: int = 0, **overrides: Any) -> dict[str, Any]:
    """One episode of ``actor`` (Dict observation → the four joint torques, N·m; ``reset()`` if it
    has one) on the RL-ready walking configuration (:func:`walk_rl_env_kwargs`, ``overrides``
    win). Returns ``return``, ``steps``, ``return_per_step``, ``fell``, ``time_up_s`` (s),
    ``distance_m`` (the hip's x travel, m), ``termination_reason`` and the sum of each reward
    term (``terms``)."""
    env = gym.make("Biped5Walk-v0", **walk_rl_env_kwargs(**overrides))
    obs, _ = env.reset(seed=seed)
    if hasattr(actor, "reset"):
        actor.reset()
    names = env.unwrapped.task.reward_terms
    total, steps, terms = 0.0, 0, dict.fromkeys(names, 0.0)
    x0 = float(env.unwrapped.data.qpos[0])
    while True:
        obs, reward, terminated, truncated, info = env.step(actor(obs))
        total += reward
        steps += 1
        for name in names:
            terms[name] += float(info[name])
        if terminated or truncated:
            break
    distance = float(env.unwrapped.data.qpos[0]) - x0
    env.close()
    return {"return": float(total), "steps": steps, "return_per_step": float(total) / steps,
            "fell": bool(terminated), "time_up_s": float(info["time"]), "distance_m": distance,
            "termination_reason": info["termination_reason"], "terms": terms}
