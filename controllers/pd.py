"""Pure PD control, eq. (2)–(4) (section 3.1): the paper's baseline."""

from __future__ import annotations

import dataclasses
import operator
from collections.abc import Mapping
from typing import Any

import numpy as np

from controllers import kernels
from controllers.base import (
    DEFAULT_BANDWIDTH,
    OUTER_LOOP_KEYS,
    Controller,
    Gain,
    OuterLoopParams,
    check_choice,
)

__all__ = ["PDController", "PDParams", "PD_MODES"]

# "inertia": T = diag(H)·a (default); "direct": T = (1 kg·m²)·a, the gains read as N·m/rad, N·m·s/rad.
PD_MODES = ("inertia", "direct")


@dataclasses.dataclass(frozen=True)
class PDParams(OuterLoopParams):
    """PD parameters.

    Attributes:
      bandwidth: λ (1/s), Kp = λ² (eq. 4), Kd = 2λ (eq. 3); 30/s in section 4.
      kp, kd: explicit overrides of Kp (1/s²) and Kd (1/s).
      mode: how the auxiliary acceleration a (rad/s²) of eq. (2) becomes an axis torque (N·m);
        the paper does not say (section 3.1), so both readings are offered:

        * ``"inertia"`` (default): T = diag(H)·a with the model's constant inertia diagonal
          [H]_diag (kg·m², ``plant.inertia_diag``) — exactly the outer loop of AFC-CA (Figure 2)
          without its AFC loop, so the comparison isolates what the AFC loop adds;
        * ``"direct"``: T = Kp(θ̄ − θ) + Kd(θ̇̄ − θ̇) + θ̈̄·1 kg·m², i.e. the numbers of eq. (2)
          taken as torques, Kp = 900 N·m/rad, Kd = 60 N·m·s/rad (a unit inertia on every axis).
    """

    bandwidth: Gain = DEFAULT_BANDWIDTH
    kp: Gain | None = None
    kd: Gain | None = None
    mode: str = "inertia"

    def __post_init__(self) -> None:
        super().__post_init__()
        check_choice("mode", self.mode, PD_MODES)


class PDController(Controller):
    """PD control on the paper's axes θ1…θ5, eq. (2)–(4).

    ::

        a = θ̈̄ + Kd(θ̇̄ − θ̇) + Kp(θ̄ − θ)          (2), Kd = 2λ (3), Kp = λ² (4)
        T = diag(H)·a        (mode "inertia")   or   T = (1 kg·m²)·a   (mode "direct")
        u = Aᵀ·T                                    joint torques = the env action (N·m)

    Stateless. Batch-native: obs arrays (N, 5) and gains (N,) give actions (N, n_actions).
    """

    params_type = PDParams

    def __init__(self, plant, params: PDParams | None = None) -> None:
        super().__init__(plant, params)
        # kg·m² per axis: diag(H) (eq. 10 with K_in = 1) or a unit inertia for the direct reading.
        self._inertia = (np.array(plant.inertia_diag, dtype=np.float64) if self.params.mode == "inertia"
                         else np.ones(self.n))

    def axis_torque(self, obs: Mapping[str, Any]) -> np.ndarray:
        """T (N·m on the axes), shape (..., 5)."""
        return self._inertia * self.auxiliary_acceleration(obs)

    _compiled_axis_torque = axis_torque  # (the law of _compiled_call)

    def _compiled_call(self, obs: Mapping[str, Any]) -> np.ndarray | None:
        """The action in one compiled call, eq. (2)–(4); None for what the kernel does not take."""
        try:
            values = _VALUES(obs)
            one = len(values[0].shape) == 1
        except (KeyError, TypeError, IndexError, AttributeError):
            return None
        gains = self.packed_gains(1 if one else values[0].shape[0])
        if gains is None:
            return None
        action = np.empty(len(self._actuated) if one else (values[0].shape[0], len(self._actuated)))
        law = kernels.pd_step_one if one else kernels.pd_step
        try:
            status = law(*values, gains, self._inertia, self._actuated, action)  # eq. (2)–(4)
        except TypeError:  # numba: no signature for these types
            return None
        return action if status == kernels.OK else None


_VALUES = operator.itemgetter(*OUTER_LOOP_KEYS)
