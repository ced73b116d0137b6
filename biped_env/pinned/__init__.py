"""The pinned world, ``Biped5AFC-v0``: the paper's biped with its stance foot held by the ground.

* :mod:`~biped_env.pinned.model`: the MJCF build (names, addresses, the axes map);
* :mod:`~biped_env.pinned.core`: :class:`~biped_env.pinned.core.BipedSim`, N copies stepped
  together on the loop or ``mujoco.rollout`` backend;
* :mod:`~biped_env.pinned.task`: the reward and the termination, one method per term;
* :mod:`~biped_env.pinned.env`, :mod:`~biped_env.pinned.vector`: the Gymnasium env and its
  batched vector env.
"""
