"""Deprecated path: the foot moved to :mod:`biped_env.model.foot` (the sole) and
:mod:`biped_env.sim.foot_reaction` (its ground reaction); this module goes in the next release."""

import warnings

from biped_env.model.foot import DEFAULT_FOOT, FootParams, as_foot
from biped_env.sim.foot_reaction import ground_reaction, reaction_rows

warnings.warn("biped_env.foot moved to biped_env.model.foot and biped_env.sim.foot_reaction; the old path "
              "is removed in the next release", DeprecationWarning, stacklevel=2)

__all__ = ["DEFAULT_FOOT", "FootParams", "as_foot", "ground_reaction", "reaction_rows"]
