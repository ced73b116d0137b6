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
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from biped_env import metrics
from biped_env.wrappers import RL_KEYS, FlattenObservation, NormalizedAction

__all__ = ["RL_ENV_KWARGS", "make_rl_env", "evaluate", "FlatPolicyActor"]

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
