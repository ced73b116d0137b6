"""The registered entry points: each env with a time limit in **simulated seconds**.

``gymnasium.make`` puts a ``TimeLimit`` of the spec's ``max_episode_steps`` on every env: a step
count, blind to ``control_period``. Registered that way, ``Biped5Walk-v0`` with
``control_period=0.01`` ran 10,000 steps = 100 s of simulated time instead of 10 s. So the envs
are registered with ``max_episode_steps=None`` and these factories as entry points; each builds
the env and limits it to ``episode_duration`` seconds:

    max_episode_steps = ⌈episode_duration / dt⌉,   dt = control_period (the env's ``dt``, s)

``episode_duration`` (s) is a keyword of ``gymnasium.make`` like any env argument: 2.0 s for
``Biped5AFC-v0`` (the paper's simulation period; 2,000 steps at the default 1 kHz), 10.0 s for
``Biped5Walk-v0`` (≈ 20 steps of the RABBIT gait; 10,000 steps at 1 kHz, 1,000 at 10 ms); None:
no limit. ``env.spec.max_episode_steps`` is the resulting step count. ``gymnasium.make``'s own
``max_episode_steps=`` still adds Gymnasium's ``TimeLimit`` over it, so it can shorten an
episode but not lengthen it: to lengthen, give ``episode_duration``. The vector entry points do
the same for ``gymnasium.make_vec``: their ``max_episode_steps`` follows ``episode_duration``
unless given.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym

from biped_env.sim.config import checked_number

__all__ = ["PINNED_EPISODE_SECONDS", "WALK_EPISODE_SECONDS", "episode_steps", "make_pinned",
           "make_pinned_vector", "make_walk", "make_walk_vector"]

PINNED_EPISODE_SECONDS = 2.0  # s: the paper's simulation period (section 4)
WALK_EPISODE_SECONDS = 10.0  # s: ≈ 20 steps of the RABBIT gait (0.482 s each)

_UNSET: Any = object()


def episode_steps(episode_duration: float | None, dt: float) -> int | None:
    """The number of control steps of ``dt`` s that cover ``episode_duration`` s:
    ⌈episode_duration/dt⌉ (a relative 1e-9 absorbs the rounding of e.g. 2.0/0.001); None: None.
    A ValueError names ``episode_duration`` unless it is a finite number > 0."""
    if episode_duration is None:
        return None
    duration = checked_number("episode_duration", episode_duration, strict=True)
    return max(1, math.ceil(duration / dt * (1.0 - 1e-9)))


def _limited(env: gym.Env, episode_duration: float | None) -> gym.Env:
    steps = episode_steps(episode_duration, env.unwrapped.dt)
    return env if steps is None else gym.wrappers.TimeLimit(env, steps)


def make_pinned(episode_duration: float | None = PINNED_EPISODE_SECONDS, **kwargs: Any) -> gym.Env:
    """``Biped5AFC-v0``: :class:`biped_env.pinned.env.Biped5AFCEnv` (``kwargs``) limited to
    ``episode_duration`` s (⌈episode_duration/dt⌉ steps; None: no limit)."""
    from biped_env.pinned.env import Biped5AFCEnv

    return _limited(Biped5AFCEnv(**kwargs), episode_duration)


def make_walk(episode_duration: float | None = WALK_EPISODE_SECONDS, **kwargs: Any) -> gym.Env:
    """``Biped5Walk-v0``: :class:`biped_env.walking.env.Biped5WalkEnv` (``kwargs``) limited to
    ``episode_duration`` s (⌈episode_duration/dt⌉ steps; None: no limit)."""
    from biped_env.walking.env import Biped5WalkEnv

    return _limited(Biped5WalkEnv(**kwargs), episode_duration)


def _vector(cls: type, num_envs: int, max_episode_steps: Any, episode_duration: float | None,
            kwargs: dict[str, Any]) -> Any:
    if max_episode_steps is not _UNSET:  # given (by the user through make_vec's keywords)
        return cls(num_envs, max_episode_steps=max_episode_steps, **kwargs)
    steps = episode_steps(episode_duration, 1.0)  # checks episode_duration before any work
    envs = cls(num_envs, max_episode_steps=None, **kwargs)
    envs.max_episode_steps = None if steps is None else episode_steps(episode_duration, envs.dt)
    return envs


def make_pinned_vector(num_envs: int = 1, *, max_episode_steps: int | None = _UNSET,
                       episode_duration: float | None = PINNED_EPISODE_SECONDS, **kwargs: Any) -> Any:
    """``gymnasium.make_vec("Biped5AFC-v0")``: :class:`biped_env.pinned.vector.Biped5AFCVectorEnv`
    truncating at ``max_episode_steps`` if given, else at ⌈episode_duration/dt⌉ steps."""
    from biped_env.pinned.vector import Biped5AFCVectorEnv

    return _vector(Biped5AFCVectorEnv, num_envs, max_episode_steps, episode_duration, kwargs)


def make_walk_vector(num_envs: int = 1, *, max_episode_steps: int | None = _UNSET,
                     episode_duration: float | None = WALK_EPISODE_SECONDS, **kwargs: Any) -> Any:
    """``gymnasium.make_vec("Biped5Walk-v0")``: :class:`biped_env.walking.vector.Biped5WalkVectorEnv`
    truncating at ``max_episode_steps`` if given, else at ⌈episode_duration/dt⌉ steps."""
    from biped_env.walking.vector import Biped5WalkVectorEnv

    return _vector(Biped5WalkVectorEnv, num_envs, max_episode_steps, episode_duration, kwargs)
