"""What both worlds' simulation cores share (one job per module); the cores themselves live in
their worlds (:class:`biped_env.pinned.core.BipedSim`, :class:`biped_env.walking.core.WalkSim`).

* :mod:`~biped_env.sim.config`: checked settings (:func:`make_sim_config`, :class:`SimConfig`);
* :mod:`~biped_env.sim.layout`: the observation buffer's layout and the prepared views;
* :mod:`~biped_env.sim.backends`: stepping strategies ("loop": ``mj_step`` per copy;
  "rollout": one ``mujoco.rollout`` call);
* :mod:`~biped_env.sim.measure`: encoders, accelerometer pairs → θ̈, currents, ground truth;
* :mod:`~biped_env.sim.forces`: disturbance application (axis torques, torso pushes);
* :mod:`~biped_env.sim.base`: :class:`~biped_env.sim.base.SimCore`, the contract both cores
  implement (times, clock, reset, step, check_actions, divergence, pickling);
* :mod:`~biped_env.sim.sensors`: the sensor chain (noise, quantisation, filters);
* :mod:`~biped_env.sim.kernels`: the compiled per-copy loops;
* :mod:`~biped_env.sim.task`: what both worlds' tasks (reward and termination) share: the base
  class, the array namespaces of a batch and of one copy, the control cost.
"""

from biped_env.sim.backends import BACKENDS, ROLLOUT_MIN_BATCH, ROLLOUT_THREADED_BATCH
from biped_env.sim.config import (
    DEFAULT_TORQUE_LIMIT,
    PAPER_DISTURBANCE,
    SimConfig,
    as_disturbance,
    copies,
    make_sim_config,
)
from biped_env.sim.layout import ALIGNMENT, N_ACCEL, OBS_LAYOUT, OBS_SIZE, OBS_SLICES, aligned

__all__ = [
    "ALIGNMENT",
    "BACKENDS",
    "DEFAULT_TORQUE_LIMIT",
    "N_ACCEL",
    "OBS_LAYOUT",
    "OBS_SIZE",
    "OBS_SLICES",
    "PAPER_DISTURBANCE",
    "ROLLOUT_MIN_BATCH",
    "ROLLOUT_THREADED_BATCH",
    "SimConfig",
    "aligned",
    "as_disturbance",
    "copies",
    "make_sim_config",
]
