"""Disturbance observer (DOB) with nominal inertia diag(H) and a first-order Q-filter.

Sources: K. Ohnishi, "A new servo method in mechatronics", Trans. Japanese Society of Electrical
Engineers 107-D, 1987, pp. 83–86 (the observer); K. Ohnishi, M. Shibata and T. Murakami, "Motion
control for advanced mechatronics", IEEE/ASME Trans. Mechatronics 1(1), 1996, pp. 56–67 (its
disturbance-observer section and block diagram): the plant J·θ̈ = K_t·I_ref − τ_dis, the estimate
τ̂_dis = g/(s + g)·(K_tn·I_ref − J_n·s·θ̇) (a first-order Q-filter of bandwidth g around the
nominal model J_n, K_tn) and the robust command I_ref = I_ref^cmd + τ̂_dis/K_tn. Equation
numbers are not given: we could not check them against the papers here; the lines below name the
construct, and tests check the estimate on a toy plant and the identity with AFC-CA.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from controllers.base import (
    DEFAULT_BANDWIDTH,
    Controller,
    Gain,
    OuterLoopParams,
    applied_axis_torque,
    as_gain,
    column,
    get_obs,
    time_constant_factor,
)

__all__ = ["DOBController", "DOBParams", "DEFAULT_CUTOFF"]

# Q-filter bandwidth g (rad/s) picked by benchmarks/tuning/experiment.py (docs/results/tuning.json, "dob"):
# the lowest ATE on the nominal robot in the paper's scenario among the g of a grid that stay
# stable, without a torque-limit cycle, on the nominal robot and on robots 20 % lighter and
# heavier. tests/test_comparators.py checks that this constant equals the file's choice.
DEFAULT_CUTOFF = 76.06  # rad/s (a 13.1 ms filter time constant)


@dataclasses.dataclass(frozen=True)
class DOBParams(OuterLoopParams):
    """Disturbance-observer parameters.

    Attributes:
      cutoff: g (rad/s), the bandwidth of the first-order Q-filter g/(s + g), > 0; a number or
        an array (N,). The filter time constant is 1/g (g = 50 rad/s ↔ 20 ms, AFC-CA's default).
      inertia_scale: J_n = inertia_scale · diag(H) (kg·m²), the nominal inertia (1 = the model's
        diagonal; AFC-CA's K_in plays the same part), > 0; a number or (N,).
      bandwidth, kp, kd: the PD outer loop of eq. (2)–(4), λ = 30/s.
    """

    cutoff: Gain = DEFAULT_CUTOFF
    inertia_scale: Gain = 1.0
    bandwidth: Gain = DEFAULT_BANDWIDTH
    kp: Gain | None = None
    kd: Gain | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "cutoff", as_gain("cutoff", self.cutoff))
        object.__setattr__(self, "inertia_scale", as_gain("inertia_scale", self.inertia_scale))


class DOBController(Controller):
    r"""Ohnishi's disturbance observer on each of the paper's axes, inside the PD outer loop.

    **Sensors: encoders only.** The acceleration comes from the encoder rates θ̇ (their backward
    difference over one control period, the discrete form of Ohnishi's pseudo-derivative
    g·s/(s + g) applied to θ̇), and the torque from the controller's own previous command (the
    current *reference*, as in Ohnishi's block diagram), not from a current sensor or accelerometers.

    With the sign of the paper's eq. (6), H θ̈ = T + Q (so Q = −τ_dis):

    ==============================================  ===============================================
    line                                             source
    ==============================================  ===============================================
    J_n = inertia_scale · diag(H)                    nominal inertia J_n (Ohnishi et al. 1996)
    θ̈'_k = (θ̇_k − θ̇_{k−1}) / Δt                      pseudo-derivative of the encoder rate (s·θ̇)
    Q'_k = J_n θ̈'_k − T_{k−1}                         raw estimate J_n s θ̇ − K_tn I_ref (Q = −τ_dis)
    Q̂_k = Q̂_{k−1} + β (Q'_k − Q̂_{k−1})              Q-filter g/(s + g), exact at Δt:
                                                     β = 1 − e^(−g Δt)
    a = θ̈̄ + Kd(θ̇̄ − θ̇) + Kp(θ̄ − θ)                  outer loop, the paper's eq. (2)–(4)
    T_k = J_n·a − Q̂_k                                robust command I_ref = J_n a/K_tn + τ̂_dis/K_tn
    u = Aᵀ·T_k, then T_k ← A⁻ᵀ·clip(u)               the torque the motors can apply (the action
                                                     bounds, ``plant.torque_limit``; 0 on a
                                                     passive joint): what T_{k−1} means next call
    ==============================================  ===============================================

    **Relation to AFC-CA.** Both estimate Q from IN·θ̈ − T and subtract a first-order low-pass
    of it from IN·a: with ``inertia_scale = K_in`` and ``cutoff = 1/filter_tau`` the two laws
    are the same equation. They differ in their inputs: AFC-CA reads θ̈ from the accelerometers
    and T from the current sensors (eq. 7–9, the torque the motors actually applied), the DOB
    differentiates the encoder rates and trusts its own command. With ideal sensors and no
    current dynamics the two give the same torques to rounding; with a current-loop lag, a
    current limit or sensor noise they differ (tests/test_comparators.py and
    benchmarks/tuning/experiment.py measure by how much).

    State: θ̇_{k−1}, T_{k−1} and Q̂ (shape (..., 5)). The first call after ``reset()`` primes them
    as at rest under zero torque (θ̇_{k−1} = θ̇_k, T_{k−1} = 0, Q̂ = Q'_k), the way AFC-CA primes its
    filter; ``reset(mask)`` re-primes only the batch members where ``mask``. Batch-native:
    obs (N, 5), ``cutoff``/``inertia_scale``/gains (N,).

    Attributes (after a call, for analysis):
      disturbance_estimate: Q̂ of the last call (N·m on the axes).
    """

    params_type = DOBParams

    def __init__(self, plant, params: DOBParams | None = None) -> None:
        super().__init__(plant, params)
        p = self.params
        self.inertia_estimate = column(p.inertia_scale) * np.array(plant.inertia_diag, dtype=np.float64)
        self._beta = column(time_constant_factor(plant.dt, 1.0 / p.cutoff))  # β = 1 − e^(−gΔt)

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Clear the observer (all of it, or only the batch members where ``mask``)."""
        if mask is None or getattr(self, "_q_hat", None) is None:
            self._rate_prev: np.ndarray | None = None
            self._torque_prev: np.ndarray | None = None
            self._q_hat: np.ndarray | None = None
            self._reprime: np.ndarray | None = None
            self.disturbance_estimate = None
            return
        rows = np.asarray(mask, dtype=bool)
        if self._q_hat.ndim > 1:
            rows = rows[:, None]
        self._reprime = np.broadcast_to(rows, self._q_hat.shape)

    def __call__(self, obs: Mapping[str, Any]) -> np.ndarray:
        rate = get_obs(obs, "theta_dot", self.n)  # θ̇_k, rad/s (encoders)
        fresh = self._q_hat is None or self._q_hat.shape != rate.shape
        if fresh:  # at rest under zero torque before the first call
            rate_prev, torque_prev = rate, np.zeros_like(rate)
        else:
            rate_prev, torque_prev = self._rate_prev, self._torque_prev
            if self._reprime is not None:
                rate_prev = np.where(self._reprime, rate, rate_prev)
                torque_prev = np.where(self._reprime, 0.0, torque_prev)
        accel = (rate - rate_prev) / self.plant.dt  # θ̈' = (θ̇_k − θ̇_{k−1})/Δt
        q = self.inertia_estimate * accel - torque_prev  # Q' = J_n θ̈' − T_{k−1}
        if fresh:
            q_hat = q.copy()  # prime the Q-filter
        else:
            q_hat = self._q_hat + self._beta * (q - self._q_hat)  # Q-filter g/(s + g)
            if self._reprime is not None:
                q_hat = np.where(self._reprime, q, q_hat)
        self._reprime = None
        torque = self.inertia_estimate * self.auxiliary_acceleration(obs) - q_hat  # T = J_n a − Q̂
        action = self.action(torque)
        self._rate_prev = rate.copy()
        self._torque_prev = applied_axis_torque(self.plant, action)
        self._q_hat = q_hat
        self.disturbance_estimate = q_hat
        return action
