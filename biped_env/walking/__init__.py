"""The walking world, ``Biped5Walk-v0``: the same five links on a floating base over a floor.

* :mod:`~biped_env.walking.model`: the floor model's MJCF build;
* :mod:`~biped_env.walking.row`: the observation row as a linear map of MjData's readings;
* :mod:`~biped_env.walking.kernels`: the compiled step around ``mj_step``;
* :mod:`~biped_env.walking.core`: :class:`~biped_env.walking.core.WalkSim`;
* :mod:`~biped_env.walking.task`: the reward and the termination, one method per term;
* :mod:`~biped_env.walking.env`, :mod:`~biped_env.walking.vector`: the Gymnasium envs;
* :mod:`~biped_env.walking.video`: the walking comparison video.
"""
