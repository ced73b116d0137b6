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

**Residual RL.** :func:`make_walk_residual_env` is the same configuration with
:class:`ResidualAction` in place of the normalised action: the policy's a ∈ [−1, 1]⁴ corrects
AFC-CA's torques by at most :data:`RESIDUAL_FRACTION` of the motor limit (τ = τ_AFC-CA + 0.2 · 150 N·m
· a, :func:`residual_torque`); :class:`RandomTorsoImpulse` draws a torso push per episode from the
env's seeded generator; :class:`WalkPolicyActor` and :class:`ResidualPolicyActor` run trained
policies on the Dict env (``benchmarks/rl/walk_baselines.py``, docs/rl.md).
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import RecordConstructorArgs

from biped_env import metrics
from biped_env.walking.env import WALK_REWARD_KWARGS
from biped_env.walking.rl_task import WalkRLTask
from biped_env.world.disturbances import TorsoImpulse
from biped_env.wrappers import RL_KEYS, FlattenObservation, NormalizedAction, ScaleObservation

__all__ = ["RL_ENV_KWARGS", "make_rl_env", "evaluate", "FlatPolicyActor", "WALK_RL_KEYS",
           "WALK_RL_CONTROL_PERIOD", "WALK_RL_RESET_NOISE", "WALK_OBS_CLIP", "walk_rl_env_kwargs",
           "make_walk_rl_env", "walk_obs_scales", "walk_flat_layout", "evaluate_walk", "RESIDUAL_FRACTION",
           "ResidualAction", "residual_torque", "make_walk_residual_env", "RandomTorsoImpulse",
           "stack_observation", "WalkPolicyActor", "ResidualPolicyActor"]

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

# 5 ms (200 Hz): with SB3's γ = 0.99 the horizon 1/(1 − γ) = 100 steps is 0.5 s, one gait step
# (0.482 s); at 1 kHz it was 0.1 s. AFC-CA, PD and CT walk the 10 s at 1, 2, 5 and 10 ms on the
# default contact (foot_pad="switch"; on the old rigid one AFC-CA fell at 10 ms, its force estimate
# lagging a touchdown by a whole period), so 5 ms keeps a margin for AFC-CA's estimate. Measured by
# ``python -m benchmarks.rl.walk_rl`` (docs/results/walk_rl.json).
WALK_RL_CONTROL_PERIOD = 0.005  # s
# Uniform start noise on the joint angles (rad) and rates (rad/s) around the orbit's fixed point:
# AFC-CA, PD and CT walk from 20 of 20 seeds at 0.01 and at 0.02 (docs/results/walk_rl.json).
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
    touchdown the ground force reaches 70× its 99th percentile, θ̈ 177×: docs/results/walk_rl.json)
    stay bounded;
    ``normalize_obs`` adds ``gymnasium.wrappers.NormalizeObservation`` (running statistics, so not
    for ``check_env``'s determinism test).

    ``keys`` that leave out any of :data:`WALK_RL_KEYS` warn (a UserWarning naming them): the
    pinned env's :data:`~biped_env.wrappers.RL_KEYS` drop phase, stance and the base state, and a
    policy without them cannot tell where in the step it is.

    The episode is 10 s of simulated time (``episode_duration``, ``biped_env.registration``):
    ⌈10 s / control_period⌉ = 2,000 steps at 5 ms.
    """
    keys = _walk_keys(keys)
    env = gym.make("Biped5Walk-v0", **walk_rl_env_kwargs(**overrides))
    return _walk_observation(NormalizedAction(env), keys, scale_obs, normalize_obs)


def _walk_keys(keys: Sequence[str]) -> tuple[str, ...]:
    keys = tuple(keys)
    dropped = [key for key in WALK_RL_KEYS if key not in keys]
    if dropped:
        warnings.warn(f"keys: the walking observation without {dropped}; a walking policy needs them "
                      f"(biped_env.rl.WALK_RL_KEYS)", UserWarning, stacklevel=3)
    return keys


def _walk_observation(env: gym.Env, keys: tuple[str, ...], scale_obs: bool, normalize_obs: bool) -> gym.Env:
    """The observation half of the walking stacks: flatten ``keys``, scale and clip, normalise."""
    env = FlattenObservation(env, keys=keys)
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


# ------------------------------------------------------------------ residual RL and policy actors
# The residual's bound, a fraction of the motor limit: |Δτ| ≤ 0.2 · 150 N·m = 30 N·m per motor.
RESIDUAL_FRACTION = 0.2


def residual_torque(base: np.ndarray, action: np.ndarray, bound: np.ndarray) -> np.ndarray:
    """τ = τ_base + bound · clip(a, −1, 1) (N·m): the base controller's torques plus a correction of at
    most ``bound`` N·m per motor; a = 0 gives the base controller's torques bit for bit."""
    return base + bound * np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)


class ResidualAction(gym.Wrapper, RecordConstructorArgs):
    """A residual policy's action space over a classical controller on the walking env.

    The action a ∈ [−1, 1]⁴ is a correction added to the torques of ``base`` (a controller of
    ``controllers/`` by its registry name, built with ``from_env`` on this env and fed the env's
    Dict observation as usual): τ = τ_base(obs) + fraction · torque_limit · a (N·m,
    :func:`residual_torque`), so a = 0 is the base controller alone. The env clips τ to its
    limit as it clips any action. ``info["residual_torque"]`` is the correction (N·m).

    Args:
      env: ``Biped5Walk-v0`` (Dict observation, torque action with a finite limit).
      base: the controller's registry name (``"afc"``: AFC-CA).
      fraction: in (0, 1], the correction's bound as a fraction of the torque limit.
    """

    def __init__(self, env: gym.Env, base: str = "afc", fraction: float = RESIDUAL_FRACTION) -> None:
        from controllers import controller_class

        fraction = float(fraction)
        if not (np.isfinite(fraction) and 0.0 < fraction <= 1.0):
            raise ValueError(f"fraction must be in (0, 1], got {fraction!r}")
        RecordConstructorArgs.__init__(self, base=base, fraction=fraction)
        gym.Wrapper.__init__(self, env)
        high = np.asarray(env.action_space.high, dtype=np.float64)
        if not np.all(np.isfinite(high)):
            raise ValueError(f"torque_limit: ResidualAction needs a finite limit, got {env.action_space}")
        self.base = controller_class(base).from_env(env)
        self.fraction = fraction
        self.bound = fraction * high  # N·m
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=high.shape, dtype=np.float32)
        self._obs: dict[str, np.ndarray] | None = None

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self.base.reset()
        self._obs = obs
        return obs, info

    def step(self, action):
        if self._obs is None:
            raise RuntimeError("ResidualAction: call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.bound.shape or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite with shape {self.bound.shape}, got {a!r}")
        base = np.asarray(self.base(self._obs), dtype=np.float64)
        tau = residual_torque(base, a, self.bound)
        obs, reward, terminated, truncated, info = self.env.step(tau)
        self._obs = obs
        info["residual_torque"] = tau - base
        return obs, reward, terminated, truncated, info


def make_walk_residual_env(base: str = "afc", fraction: float = RESIDUAL_FRACTION,
                           normalize_obs: bool = False, keys: Sequence[str] = WALK_RL_KEYS,
                           scale_obs: bool = True, **overrides: Any) -> gym.Env:
    """:func:`make_walk_rl_env` with :class:`ResidualAction` in place of ``NormalizedAction``: the
    policy's a ∈ [−1, 1]⁴ corrects ``base``'s torques by at most ``fraction`` of the motor limit
    (0.2: ±30 N·m); the observation is the same 46 floats (:data:`WALK_RL_KEYS`, scaled, clipped).
    ``disturbance=RandomTorsoImpulse(...)`` trains against random pushes."""
    keys = _walk_keys(keys)
    env = gym.make("Biped5Walk-v0", **walk_rl_env_kwargs(**overrides))
    env = ResidualAction(env, base=base, fraction=fraction)
    return _walk_observation(env, keys, scale_obs, normalize_obs)


class RandomTorsoImpulse(TorsoImpulse):
    """A torso push drawn anew at each reset from the env's seeded generator: impulse uniform in
    [−max_impulse, max_impulse] N·s (+ forward), phase uniform in [0, 1], in a step drawn uniformly
    from ``steps`` (touchdowns after the reset), over ``duration`` s (:class:`TorsoImpulse`).

    Args:
      max_impulse: N·s (> 0).
      steps: the steps a push may come in (non-negative integers).
      duration: s (> 0).
    """

    def __init__(self, max_impulse: float = 30.0, steps: Sequence[int] = (1, 2, 3, 4, 5, 6),
                 duration: float = 0.02) -> None:
        from biped_env.model.checks import finite_number

        max_impulse = finite_number("max_impulse", max_impulse, positive=True)
        steps = tuple(steps)
        if not steps or any(isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0
                            for k in steps):
            raise ValueError(f"steps must be non-negative integers, got {steps!r}")
        super().__init__(impulse=max_impulse, duration=duration, phase=0.5, step=int(steps[0]))
        self.max_impulse, self.steps = max_impulse, tuple(int(k) for k in steps)

    def reset(self, rng: np.random.Generator, dt: float) -> None:
        self.impulse = float(rng.uniform(-self.max_impulse, self.max_impulse))  # N·s
        self.phase = float(rng.uniform(0.0, 1.0))
        self.step = self.steps[int(rng.integers(len(self.steps)))]
        super().reset(rng, dt)


def stack_observation(stack: gym.Env, obs: Mapping[str, np.ndarray]) -> np.ndarray:
    """The observation ``stack`` (a wrapped env) gives for the raw env's Dict observation ``obs``:
    the stack's observation wrappers applied innermost first (flatten, scale and clip, …)."""
    wrappers, env = [], stack
    while isinstance(env, gym.Wrapper):
        if isinstance(env, gym.ObservationWrapper):
            wrappers.append(env)
        env = env.env
    out: Any = obs
    for wrapper in reversed(wrappers):
        out = wrapper.observation(out)
    return out


class WalkPolicyActor:
    """A policy on :func:`make_walk_rl_env`'s flat observation and [−1, 1] actions as an actor on the
    walking env's Dict observation (N·m), for :func:`evaluate_walk` and the walking benchmark.

    Args:
      predict: flat observation (46,) → action in [−1, 1] (4,), e.g. a trained SB3 model's
        ``lambda o: model.predict(vecnormalize.normalize_obs(o), deterministic=True)[0]``.
      stack: the RL stack the policy was trained on (its observation wrappers give the flat vector).
      scale: N·m per unit action (the torque limit).
    """

    def __init__(self, predict: Callable[[np.ndarray], np.ndarray], stack: gym.Env,
                 scale: np.ndarray) -> None:
        self.predict, self.stack = predict, stack
        self.scale = np.asarray(scale, dtype=np.float64)

    def reset(self) -> None:
        """Stateless."""

    def __call__(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        a = np.asarray(self.predict(stack_observation(self.stack, obs)), dtype=np.float64)
        return np.clip(a, -1.0, 1.0) * self.scale


class ResidualPolicyActor:
    """A residual policy over a controller (:class:`ResidualAction`) as one actor on the Dict
    observation: τ = τ_base(obs) + bound · a, a = ``predict`` (the stack's flat observation); with
    ``predict`` None, the base controller alone.

    Args:
      base: the controller (``from_env`` on the env it runs on; reset with the actor).
      predict: flat observation → a ∈ [−1, 1]⁴, or None.
      stack: the residual RL stack (:func:`make_walk_residual_env`) the policy was trained on.
      bound: N·m, the correction's bound per motor (``ResidualAction.bound``).
    """

    def __init__(self, base: Any, predict: Callable[[np.ndarray], np.ndarray] | None, stack: gym.Env | None,
                 bound: np.ndarray) -> None:
        self.base, self.predict, self.stack = base, predict, stack
        self.bound = np.asarray(bound, dtype=np.float64)

    def reset(self) -> None:
        self.base.reset()

    def __call__(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        tau = np.asarray(self.base(obs), dtype=np.float64)
        if self.predict is None:
            return tau
        return residual_torque(tau, self.predict(stack_observation(self.stack, obs)), self.bound)
