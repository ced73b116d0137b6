"""What acts on the robot from outside its body: the references it tracks
(:mod:`~biped_env.world.references`), the walking gait (:mod:`~biped_env.world.gait`) and the
disturbances (:mod:`~biped_env.world.disturbances`).

``biped_env.references`` and ``biped_env.disturbances`` are the public names of the first and
the last; they re-export these modules.
"""
