"""biped5afc: the planar 5-link biped of "Active Force Control of a 5-Link Biped Robot" in MuJoCo.

``import biped_env`` registers the Gymnasium environments ``Biped5AFC-v0`` (pinned stance foot,
the paper's experiment) and ``Biped5Walk-v0`` (walking on a floor, the RABBIT gait)::

    import gymnasium as gym
    env = gym.make("biped_env:Biped5AFC-v0")
    walker = gym.make("biped_env:Biped5Walk-v0")
"""

from __future__ import annotations

import os
import sys

# Offscreen rendering on a machine without a display: EGL (Mesa's software rasteriser works
# without a GPU). It must be chosen before MuJoCo is imported; an explicit MUJOCO_GL wins.
if sys.platform.startswith("linux") and not os.environ.get("DISPLAY") and "MUJOCO_GL" not in os.environ:
    os.environ["MUJOCO_GL"] = "egl"

import gymnasium  # noqa: E402

from biped_env.model.params import RABBIT, BipedParams, LinkParams  # noqa: E402
from biped_env.model.plant import PlantConstants, plant_constants  # noqa: E402
from biped_env.pinned.env import Biped5AFCEnv  # noqa: E402
from biped_env.walking.env import Biped5WalkEnv  # noqa: E402

__all__ = ["Biped5AFCEnv", "Biped5WalkEnv", "BipedParams", "LinkParams", "PlantConstants", "RABBIT",
           "plant_constants"]
__version__ = "0.1.0"

# Time limits in simulated seconds (biped_env.registration): the entry points limit each env to
# ⌈episode_duration/dt⌉ steps, so the limit follows control_period; registered without a step
# count (gymnasium.make's TimeLimit counts steps). The step counts at the default 1 kHz:
EPISODE_STEPS = 2000  # 2.0 s: the paper's simulation period (section 4)
WALK_EPISODE_STEPS = 10_000  # 10 s: ≈ 20 steps of the RABBIT gait

if "Biped5AFC-v0" not in gymnasium.registry:
    gymnasium.register(
        id="Biped5AFC-v0",
        entry_point="biped_env.registration:make_pinned",
        vector_entry_point="biped_env.registration:make_pinned_vector",
        max_episode_steps=None,
    )

if "Biped5Walk-v0" not in gymnasium.registry:
    gymnasium.register(
        id="Biped5Walk-v0",
        entry_point="biped_env.registration:make_walk",
        vector_entry_point="biped_env.registration:make_walk_vector",
        max_episode_steps=None,
    )
