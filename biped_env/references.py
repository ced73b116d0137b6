"""The references (public name): the module :mod:`biped_env.world.references`."""

from biped_env._alias import alias

alias(__name__, "biped_env.world.references")
