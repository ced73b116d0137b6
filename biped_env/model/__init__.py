"""The robot: its parameter table, the axes map, the closed-form dynamics, the plant constants a
controller may know, the motors and gearboxes, the stance foot, and the MJCF plumbing both worlds
build their models with (:mod:`~biped_env.model.mjcf`).

Nothing here steps a simulation; the worlds (:mod:`biped_env.pinned`, :mod:`biped_env.walking`)
build on it.
"""
