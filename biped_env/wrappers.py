"""Wrappers for RL libraries that want a flat ``Box`` observation."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from biped_env.sim import OBS_LAYOUT, OBS_SLICES

__all__ = ["FlattenObservation", "flat_layout"]


def flat_layout() -> dict[str, slice]:
    """Index range of each observation key in the flat vector (order of ``OBS_LAYOUT``)."""
    return dict(OBS_SLICES)


class FlattenObservation(gym.ObservationWrapper):
    """The Dict observation as one float64 vector of length 65, keys in ``OBS_LAYOUT`` order:
    theta 0:5, theta_dot 5:10, theta_ddot_meas 10:15, theta_ref 15:20, theta_dot_ref 20:25,
    theta_ddot_ref 25:30, accelerometer 30:60 (link, end, xyz), current 60:65.

    Unlike ``gymnasium.wrappers.FlattenObservation`` (alphabetical key order) the order is the
    documented one above, and ``layout`` gives the slices.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.layout = flat_layout()
        size = max(s.stop for s in self.layout.values())
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float64)

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([np.ravel(observation[key]) for key in OBS_LAYOUT])
