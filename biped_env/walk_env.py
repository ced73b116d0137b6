"""Deprecated path: the module moved to :mod:`biped_env.walking.env`
(this alias goes in the next release)."""

from biped_env._alias import alias

alias(__name__, "biped_env.walking.env", deprecated=True)
