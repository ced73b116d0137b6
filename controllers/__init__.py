"""Controllers for the 5-link biped: pure PD, AFC-CA (the paper's two schemes), computed torque,
and the comparators a control researcher asks for: sliding mode (SMC), a disturbance observer
(DOB), linear ADRC and time-delay control (TDC, AFC-CA without its filter).

Each is a policy built from the env's published constants::

    ctrl = AFCCAController.from_env(env, k_in=1.0)
    ctrl.reset()
    action = ctrl(obs)
"""

from controllers.adrc import ADRCController, ADRCParams
from controllers.afc import DEFAULT_FILTER_TAU, DEFAULT_K_IN, AFCCAController, AFCCAParams
from controllers.base import Controller, OuterLoopParams
from controllers.computed_torque import ComputedTorqueController, ComputedTorqueParams
from controllers.dob import DOBController, DOBParams
from controllers.foot_placement import FootPlacement, FootPlacementParams
from controllers.pd import PD_MODES, PDController, PDParams
from controllers.smc import SlidingModeController, SlidingModeParams
from controllers.tdc import TimeDelayController, TimeDelayParams

# Controller kind → class: the one table that sweeps, benchmarks and the CLI look kinds up in
# (``biped_env.experiments``). A new controller is one line here.
REGISTRY: dict[str, type[Controller]] = {
    "pd": PDController,
    "afc": AFCCAController,
    "ct": ComputedTorqueController,
    "smc": SlidingModeController,
    "dob": DOBController,
    "adrc": ADRCController,
    "tdc": TimeDelayController,
}

# Layers that wrap a registered controller (not plain kinds: they are built around one):
# ``WRAPPERS["fp"].from_env(env, inner="afc")``.
WRAPPERS = {"fp": FootPlacement}


def controller_class(kind: str) -> type[Controller]:
    """The controller class registered as ``kind``; ValueError naming ``kind`` otherwise."""
    try:
        return REGISTRY[kind]
    except (KeyError, TypeError):
        raise ValueError(f"kind must be one of {sorted(REGISTRY)}, got {kind!r}") from None

__all__ = [
    "ADRCController",
    "ADRCParams",
    "AFCCAController",
    "AFCCAParams",
    "ComputedTorqueController",
    "ComputedTorqueParams",
    "Controller",
    "DEFAULT_FILTER_TAU",
    "DEFAULT_K_IN",
    "DOBController",
    "DOBParams",
    "FootPlacement",
    "FootPlacementParams",
    "OuterLoopParams",
    "PDController",
    "PDParams",
    "PD_MODES",
    "REGISTRY",
    "WRAPPERS",
    "controller_class",
    "SlidingModeController",
    "SlidingModeParams",
    "TimeDelayController",
    "TimeDelayParams",
]
