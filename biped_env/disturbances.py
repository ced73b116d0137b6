"""The disturbances (public name): the module :mod:`biped_env.world.disturbances`."""

from biped_env._alias import alias

alias(__name__, "biped_env.world.disturbances")
