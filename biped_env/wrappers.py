"""Wrappers for RL libraries: a flat ``Box`` observation (with key selection), actions in [−1, 1],
and Gymnasium's ``RecordVideo`` at a normal frame rate.

All record their constructor arguments (``gymnasium.utils.RecordConstructorArgs``), so
``gymnasium.make(env.spec)`` rebuilds a wrapped stack and Gymnasium's ``check_env`` accepts it.
A typical learner's stack (what :func:`biped_env.rl.make_rl_env` builds)::

    env = gym.make("Biped5AFC-v0", torque_limit=150.0)
    env = NormalizedAction(env)                   # a ∈ [−1, 1]⁵ → τ = a·torque_limit (N·m)
    env = FlattenObservation(env, keys=RL_KEYS)   # 35 floats, without the raw accelerometers
    env = gym.wrappers.NormalizeObservation(env)  # running mean/variance (the scales differ by 1e4)
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import RecordConstructorArgs

from biped_env.sim import OBS_LAYOUT, OBS_SLICES

__all__ = ["FlattenObservation", "NormalizedAction", "RL_KEYS", "ScaleObservation", "SubsampledRecordVideo",
           "flat_layout"]

# The observation keys a learner usually wants: everything but the raw (5, 2, 3) accelerometer
# block (SB3 calls it "image-like"; ``theta_ddot_meas`` already is the angular acceleration it gives).
RL_KEYS: tuple[str, ...] = tuple(key for key in OBS_LAYOUT if key != "accelerometer")


def _keys(keys: Sequence[str] | None, known: Sequence[str] = tuple(OBS_LAYOUT)) -> tuple[str, ...]:
    if keys is None:
        return tuple(known)
    if isinstance(keys, str) or not isinstance(keys, Sequence):
        raise TypeError(f"keys must be a sequence of observation keys, got {keys!r}")
    chosen = tuple(keys)
    unknown = [key for key in chosen if key not in known]
    if unknown:
        raise ValueError(f"keys: unknown observation keys {unknown}; known: {list(known)}")
    if len(set(chosen)) != len(chosen):
        raise ValueError(f"keys: each key once, got {list(chosen)}")
    if not chosen:
        raise ValueError("keys: at least one observation key")
    return chosen


def _layout(chosen: Sequence[str], sizes: dict[str, int]) -> dict[str, slice]:
    layout, start = {}, 0
    for key in chosen:
        layout[key] = slice(start, start + sizes[key])
        start += sizes[key]
    return layout


def flat_layout(keys: Sequence[str] | None = None) -> dict[str, slice]:
    """Index range of each key in the flat vector of :class:`FlattenObservation` on
    ``Biped5AFC-v0`` with ``keys`` (None: all keys, in ``OBS_LAYOUT`` order)."""
    if keys is None:
        return dict(OBS_SLICES)
    return _layout(_keys(keys), {key: sl.stop - sl.start for key, sl in OBS_SLICES.items()})


class FlattenObservation(gym.ObservationWrapper, RecordConstructorArgs):
    """The Dict observation as one float64 vector.

    By default all 65 values, keys in ``OBS_LAYOUT`` order: theta 0:5, theta_dot 5:10,
    theta_ddot_meas 10:15, theta_ref 15:20, theta_dot_ref 20:25, theta_ddot_ref 25:30,
    accelerometer 30:60 (link, end, xyz), current 60:65.

    Args:
      env: an env with a ``Dict`` observation of Boxes (``Biped5AFC-v0``, ``Biped5Walk-v0``, ...).
      keys: the observation keys to keep, in the order given (e.g. :data:`RL_KEYS`: the 35 values
        of ``Biped5AFC-v0`` without the accelerometer block); None = all, the keys of
        ``OBS_LAYOUT`` first in its order, then the env's other keys in its space's order.

    Unlike ``gymnasium.wrappers.FlattenObservation`` (alphabetical key order) the order is the
    documented one, and ``layout`` gives the slices. Units are the Dict's (rad, rad/s, rad/s², A,
    m/s²): their scales differ by orders of magnitude, so a learner wants
    ``gymnasium.wrappers.NormalizeObservation`` (or SB3's ``VecNormalize``) after this wrapper.
    """

    def __init__(self, env: gym.Env, keys: Sequence[str] | None = None) -> None:
        RecordConstructorArgs.__init__(self, keys=None if keys is None else list(keys))
        gym.ObservationWrapper.__init__(self, env)
        space = env.observation_space
        subs = space.spaces if isinstance(space, spaces.Dict) else {}
        if not subs or not all(isinstance(sub, spaces.Box) for sub in subs.values()):
            raise TypeError(f"env: FlattenObservation needs a Dict observation space of Boxes, got {space}")
        known = [key for key in OBS_LAYOUT if key in subs] + [key for key in subs if key not in OBS_LAYOUT]
        self.keys = _keys(keys, known)
        extra = [key for key in known if key not in OBS_LAYOUT]  # e.g. the walking env's phase, stance
        if keys is not None and extra and not any(key in extra for key in self.keys):
            warnings.warn(f"keys: {list(self.keys)} are all Biped5AFC-v0 keys, so this env's own keys "
                          f"{extra} are dropped; for Biped5Walk-v0 use biped_env.rl.WALK_RL_KEYS "
                          f"(or biped_env.rl.make_walk_rl_env)", UserWarning, stacklevel=2)
        self.layout = _layout(self.keys, {key: int(np.prod(subs[key].shape)) for key in known})
        size = max(s.stop for s in self.layout.values())
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float64)

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([np.ravel(observation[key]) for key in self.keys])


class ScaleObservation(gym.ObservationWrapper, RecordConstructorArgs):
    """A flat observation divided by fixed scales and clipped: x′ = clip(x / scale, −clip, clip).

    Unlike a running normalisation (``gymnasium.wrappers.NormalizeObservation``, SB3's
    ``VecNormalize``) it is deterministic and stateless, so it passes ``check_env``'s determinism
    test and a policy sees the same numbers in training and evaluation; the clip bounds the rare
    impact spikes (the walking env's ground force and measured θ̈ at a touchdown) that would
    otherwise dominate a running variance. :func:`biped_env.rl.make_walk_rl_env` uses it with the
    walking env's measured scales (:func:`biped_env.rl.walk_obs_scales`).

    Args:
      env: an env with a flat ``Box`` observation (e.g. :class:`FlattenObservation`'s).
      scale: one number per observation entry (or one for all), > 0, in the entry's unit.
      clip: > 0, the bound of the scaled values (the observation space is ``Box(−clip, clip)``).
    """

    def __init__(self, env: gym.Env, scale: Sequence[float] | float, clip: float = 5.0) -> None:
        space = env.observation_space
        if not isinstance(space, spaces.Box) or len(space.shape) != 1:
            raise TypeError(f"env: ScaleObservation needs a flat Box observation space, got {space}")
        values = np.broadcast_to(np.asarray(scale, dtype=np.float64), space.shape).copy()
        if not (np.all(np.isfinite(values)) and np.all(values > 0)):
            raise ValueError(f"scale must be finite and > 0 for each of the {space.shape[0]} entries, "
                             f"got {scale!r}")
        if isinstance(clip, bool) or not isinstance(clip, (int, float)) or not 0 < clip < np.inf:
            raise ValueError(f"clip must be a finite number > 0, got {clip!r}")
        RecordConstructorArgs.__init__(self, scale=values.tolist(), clip=float(clip))
        gym.ObservationWrapper.__init__(self, env)
        self.scale, self.clip = values, float(clip)
        self._inv = 1.0 / values
        self.observation_space = spaces.Box(-self.clip, self.clip, shape=space.shape, dtype=np.float64)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(observation, dtype=np.float64) * self._inv, -self.clip, self.clip)


class NormalizedAction(gym.ActionWrapper, RecordConstructorArgs):
    """Actions in [−1, 1] per joint, scaled to the motor limit: τⱼ = aⱼ·torque_limitⱼ (N·m).

    The action space becomes ``Box(-1, 1, (nu,), float32)`` (what SB3's ``check_env`` asks for;
    a Gaussian policy starts near 0 with a spread of about 1). Values outside [−1, 1] are clipped
    to it (the env's ``info["action_clipped"]`` then stays False: the clip happens here). The
    env's torque limit must be finite; with the default 1e4 N·m, 1 % of the range is 100 N·m, so
    give the env a realistic one (``torque_limit=150.0``, or a geared actuator preset).
    """

    def __init__(self, env: gym.Env) -> None:
        RecordConstructorArgs.__init__(self)
        gym.ActionWrapper.__init__(self, env)
        space = env.action_space
        if not isinstance(space, spaces.Box):
            raise TypeError(f"env: NormalizedAction needs a Box action space, got {space}")
        high = np.asarray(space.high, dtype=np.float64)
        if not (np.all(np.isfinite(high)) and np.array_equal(-high, np.asarray(space.low, np.float64))
                and np.all(high > 0)):
            raise ValueError(f"torque_limit: NormalizedAction needs finite symmetric bounds, got {space}")
        self.scale = high  # N·m per unit action
        self.action_space = spaces.Box(-1.0, 1.0, shape=space.shape, dtype=np.float32)

    def action(self, action) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.scale.shape:
            raise ValueError(f"Action dimension mismatch: action must have shape {self.scale.shape}, "
                             f"got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite (no NaN or inf), got {a}")
        return np.clip(a, -1.0, 1.0) * self.scale

    def reverse_action(self, action) -> np.ndarray:
        """Torques (N·m) → the normalised action that produces them."""
        return np.asarray(action, dtype=np.float64) / self.scale


class SubsampledRecordVideo(gym.wrappers.RecordVideo):
    """Gymnasium's ``RecordVideo`` keeping one frame in every ``control rate / fps`` steps, written
    at ``fps``: a real-time clip at a normal frame rate, rendered ``rate / fps`` times less often.

    Plain ``RecordVideo`` renders every step and writes at ``metadata["render_fps"]``, which is the
    control rate (1000 fps at 1 ms): a 2 s episode costs 2000 renders. Here a 2 s episode at
    ``fps=25`` is 50 frames (``benchmarks/rl/recording.py`` measures both). The env needs
    ``render_mode="rgb_array"``; ``render_fast=True`` (no shadows, reflections, skybox) renders
    about 4× faster under software GL. Writing the MP4 needs moviepy (as ``RecordVideo`` does:
    ``pip install ".[video]"``).

    Args:
      env: the env (or stack) to record.
      video_folder: where the MP4 files go.
      fps: frames per second of the clip; the control rate (1/dt) must be a whole multiple of it
        (e.g. 25, 40 or 50 at 1 kHz).
      **kwargs: the other arguments of ``gymnasium.wrappers.RecordVideo`` (``episode_trigger``,
        ``step_trigger``, ``video_length`` in frames, ``name_prefix``, ...).
    """

    def __init__(self, env: gym.Env, video_folder: str, fps: int = 25, **kwargs) -> None:
        if isinstance(fps, bool) or not isinstance(fps, (int, np.integer)) or fps < 1:
            raise ValueError(f"fps must be a positive integer, got {fps!r}")
        rate = 1.0 / env.unwrapped.dt
        every = rate / fps
        if abs(every - round(every)) > 1e-9 or round(every) < 1:
            raise ValueError(f"fps: the control rate {rate:g} Hz must be a whole multiple of fps, got {fps}")
        if "fps" in kwargs:
            raise TypeError("fps is given once")
        super().__init__(env, video_folder, fps=int(fps), **kwargs)
        self.steps_per_frame = int(round(every))
        self._to_next = 0

    def start_recording(self, video_name: str) -> None:
        super().start_recording(video_name)
        self._to_next = 0  # the first frame of a clip is taken

    def _capture_frame(self) -> None:
        if self._to_next == 0:
            super()._capture_frame()
            self._to_next = self.steps_per_frame
        self._to_next -= 1
