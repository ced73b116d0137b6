"""Controllers for the 5-link biped: pure PD, AFC-CA (the paper's two schemes) and computed torque.

Each is a policy built from the env's published constants::

    ctrl = AFCCAController.from_env(env, k_in=1.0)
    ctrl.reset()
    action = ctrl(obs)
"""

from controllers.afc import DEFAULT_FILTER_TAU, DEFAULT_K_IN, AFCCAController, AFCCAParams
from controllers.base import Controller, OuterLoopParams
from controllers.computed_torque import ComputedTorqueController, ComputedTorqueParams
from controllers.pd import PD_MODES, PDController, PDParams

__all__ = [
    "AFCCAController",
    "AFCCAParams",
    "ComputedTorqueController",
    "ComputedTorqueParams",
    "Controller",
    "DEFAULT_FILTER_TAU",
    "DEFAULT_K_IN",
    "OuterLoopParams",
    "PDController",
    "PDParams",
    "PD_MODES",
]
