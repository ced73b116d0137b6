"""The terrains (public name): the module :mod:`biped_env.world.terrain`."""

from biped_env._alias import alias

alias(__name__, "biped_env.world.terrain")
