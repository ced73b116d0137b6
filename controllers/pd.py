"""Pure PD control, eq. (2)–(4) (section 3.1): the paper's baseline."""

from __future__ import annotations

import dataclasses
import functools
import operator
from collections.abc import Mapping
from typing import Any

import numpy as np

from biped_env import accel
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

    def __call__(self, obs: Mapping[str, Any]) -> np.ndarray:
        """The action u = Aᵀ·T (N·m, (..., n_actions)) for ``obs``."""
        return self._law(obs)[1]

    def axis_torque(self, obs: Mapping[str, Any]) -> np.ndarray:
        """T (N·m on the axes), shape (..., 5)."""
        return self._law(obs)[0]

    def _law(self, obs: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        """(T, u) of the law :func:`controllers.kernels.pd_step`, eq. (2)–(4). Compiled, the
        observation arrays go to it as they come (numba checks dtype and rank, the law the
        shapes); what it does not take is validated and converted (:meth:`law_inputs`) first."""
        if _AS_THEY_COME:
            try:
                values = _VALUES(obs)
                result = self._run(values, values[0].shape)
                if result is not None:
                    return result
            except (KeyError, TypeError, IndexError, AttributeError):
                pass
        values, shape = self.law_inputs(obs, OUTER_LOOP_KEYS)
        result = self._run(values, shape)
        if result is None:
            raise ValueError(f"{type(self).__name__}: observations of batch shape {shape} do not fit the "
                             "law")
        return result

    def _run(self, values: tuple[np.ndarray, ...] | list[np.ndarray],
             shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray] | None:
        """The law on ``values`` ((n,) each, or rows (rows, n)) of batch ``shape``: (T, u) of that
        shape, or None (nothing computed) where the arrays do not fit the law or one another."""
        plan = self._plans.get(shape)
        if plan is None:
            plan = self._plans[shape] = self._plan(shape)
        if not plan:
            return None
        one, gains, torque_shape, action_shape = plan
        torque, action = np.empty(torque_shape), np.empty(action_shape)
        law = kernels.pd_step_one if one else kernels.pd_step
        if law(*values, gains, self._inertia, self._maps, self._actuated, torque, action) != kernels.OK:
            return None
        if len(shape) > 2:  # rows back to the batch shape
            return torque.reshape(shape), action.reshape(shape[:-1] + action.shape[-1:])
        return torque, action

    @functools.cached_property
    def _plans(self) -> dict:
        """Per observation batch shape, :meth:`_plan`'s."""
        return {}

    def _plan(self, shape: tuple[int, ...]) -> tuple | bool:
        """Whether ``shape`` is one observation, the packed gains and the output shapes (rows);
        False where the gains do not broadcast to ``shape``."""
        if len(shape) < 1 or shape[-1] != self.n:
            return False
        try:
            gains = self.packed_gains(shape)
        except ValueError:  # gains of another batch size
            return False
        one = len(shape) == 1
        rows = gains.shape[1]
        nu = len(self._actuated)
        return one, gains, (self.n,) if one else (rows, self.n), nu if one else (rows, nu)


_VALUES = operator.itemgetter(*OUTER_LOOP_KEYS)
# Compiled laws take float64 arrays as they come (numba's dispatcher refuses other types); the
# interpreted ones get validated, converted arrays only.
_AS_THEY_COME = accel.enabled()
