"""Deprecated path: the module moved to :mod:`biped_env.model.params`
(this alias goes in the next release)."""

from biped_env._alias import alias

alias(__name__, "biped_env.model.params", deprecated=True)
