"""Linear active disturbance rejection control (LADRC): one extended state observer per axis.

Sources: J. Han, "From PID to active disturbance rejection control", IEEE Trans. Industrial
Electronics 56(3), 2009, pp. 900–906 (the idea: estimate the "total disturbance" f as an extended
state and cancel it, there in nonlinear form); Z. Gao, "Scaling and bandwidth-
parameterization based controller tuning", Proc. American Control Conference 2003, pp. 4989–4996
(the linear form: for ÿ = f + b₀u the ESO ż = A z + B u + L(y − z₁) with the observer poles all at
−ω_o, L = (3ω_o, 3ω_o², ω_o³), and the control u = (u₀ − z₃)/b₀ with the PD u₀ = k_p(r − z₁) −
k_d z₂ of bandwidth ω_c, k_p = ω_c², k_d = 2ω_c); R. Miklosovic, A. Radke and Z. Gao, "Discrete
implementation and generalization of the extended state observer", Proc. ACC 2006, pp. 2209–2214
(the "current" discrete ESO used here, with the observer poles at β = e^(−ω_o Δt)).
Equation numbers of these papers are not given: we could not check them against the papers here;
the lines below name the construct instead, and tests check the discrete observer's poles and
its estimate of a known disturbance.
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
)

__all__ = ["ADRCController", "ADRCParams", "DEFAULT_OBSERVER_BANDWIDTH", "eso_gains"]

# Observer bandwidth ω_o (rad/s) picked by benchmarks/tuning/experiment.py (docs/results/tuning.json,
# "adrc"): the lowest ATE on the nominal robot in the paper's scenario among the ω_o of a grid
# that stay stable, without a torque-limit cycle, on the nominal robot and on robots 20 % lighter
# and heavier. tests/test_comparators.py checks that this constant equals the file's choice.
DEFAULT_OBSERVER_BANDWIDTH = 795.3  # rad/s


def eso_gains(observer_bandwidth: Gain, dt: float) -> tuple[Gain, Gain, Gain]:
    """L = (L1, L2, L3) of the current discrete ESO with its three poles at β = e^(−ω_o Δt).

    Miklosovic, Radke & Gao 2006 (current discrete ESO): L1 = 1 − β³, L2 = (3/(2Δt))(1 − β)²(1 + β),
    L3 = (1/Δt²)(1 − β)³ (units 1, 1/s, 1/s²). tests/test_comparators.py checks the poles.
    """
    beta = np.exp(-np.asarray(observer_bandwidth, dtype=np.float64) * dt)
    gains = (1.0 - beta**3, 1.5 / dt * (1.0 - beta) ** 2 * (1.0 + beta), (1.0 - beta) ** 3 / dt**2)
    return tuple(float(g) if np.ndim(g) == 0 else g for g in gains)  # type: ignore[return-value]


@dataclasses.dataclass(frozen=True)
class ADRCParams(OuterLoopParams):
    """LADRC parameters.

    Attributes:
      observer_bandwidth: ω_o (rad/s), the ESO bandwidth (its three poles at −ω_o), > 0; a
        number or an array (N,).
      inertia_scale: b₀ = 1/(inertia_scale·H_ii) (1/(kg·m²)), the one plant number ADRC needs,
        from the model's inertia diagonal diag(H); > 0; a number or (N,).
      bandwidth: ω_c (1/s), the controller bandwidth: k_p = ω_c², k_d = 2ω_c (Gao 2003), the same
        numbers as the paper's λ, Kp = λ², Kd = 2λ (eq. 3–4); 30/s.
      kp, kd: explicit overrides of k_p (1/s²) and k_d (1/s).
    """

    observer_bandwidth: Gain = DEFAULT_OBSERVER_BANDWIDTH
    inertia_scale: Gain = 1.0
    bandwidth: Gain = DEFAULT_BANDWIDTH
    kp: Gain | None = None
    kd: Gain | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "observer_bandwidth", as_gain("observer_bandwidth", self.observer_bandwidth))
        object.__setattr__(self, "inertia_scale", as_gain("inertia_scale", self.inertia_scale))


class ADRCController(Controller):
    r"""Linear ADRC on each of the paper's axes, **from the encoder angles θ alone**.

    Each axis is taken as θ̈_i = f_i + b₀ᵢ·T_i with b₀ᵢ = 1/(inertia_scale·H_ii): everything else
    (gravity, coupling through the off-diagonal inertia, the pulses) is the "total disturbance"
    f_i, estimated as the third state of an extended state observer (ESO) that reads only θ_i and
    the torque the controller applied. The observation's rates, accelerations and currents are not
    read (tests run it with those keys absent or garbage).

    ============================================  =================================================
    line                                           source
    ============================================  =================================================
    b₀ = 1 / (inertia_scale · diag(H))             Gao 2003 §3 (b₀ the one plant number)
    z̄₁ = z₁ + Δt z₂ + Δt²/2 (z₃ + b₀ u)             ESO prediction, ZOH model of ÿ = f + b₀u
    z̄₂ = z₂ + Δt (z₃ + b₀ u),  z̄₃ = z₃               (Miklosovic, Radke & Gao 2006)
    z ← z̄ + L (θ_k − z̄₁)                            current-estimator correction; L from
                                                   :func:`eso_gains`, poles at e^(−ω_o Δt)
    u₀ = θ̈̄ + k_d(θ̇̄ − z₂) + k_p(θ̄ − z₁)            Gao 2003 PD on the estimates, k_p = ω_c², k_d = 2ω_c
                                                   (the paper's eq. 2–4 with θ, θ̇ → z₁, z₂)
    T = (u₀ − z₃) / b₀                              disturbance cancellation (Han 2009; Gao 2003)
    u = Aᵀ·T; then T ← A⁻ᵀ·clip(u)                  what the motors apply (action bounds; 0 on a
                                                   passive joint) is the u of the next prediction
    ============================================  =================================================

    The continuous-time observer of Gao 2003 has L = (3ω_o, 3ω_o², ω_o³); the discrete one above
    is its exact-pole counterpart at the 1 kHz control rate (Euler discretisation of the
    continuous gains loses accuracy for ω_o·Δt ≳ 0.1).

    State: z = (z₁, z₂, z₃) (rad, rad/s, rad/s²) and the last applied torque, each (..., 5). The
    first call after ``reset()`` starts the observer at rest, z = (θ, 0, 0), u = 0 (the env resets
    to rest at an equilibrium); ``reset(mask)`` does so only for the batch members where ``mask``.
    Batch-native: obs (N, 5), ``observer_bandwidth``/``inertia_scale``/gains (N,).

    Attributes (after a call, for analysis):
      state: (z₁, z₂, z₃) of the last call; ``state[2]`` is the total-disturbance estimate f̂.
    """

    params_type = ADRCParams

    def __init__(self, plant, params: ADRCParams | None = None) -> None:
        super().__init__(plant, params)
        p = self.params
        self._inertia = column(p.inertia_scale) * np.array(plant.inertia_diag, dtype=np.float64)  # 1/b₀
        self._b0 = 1.0 / self._inertia  # b₀, 1/(kg·m²)
        self._gains = tuple(column(g) for g in eso_gains(p.observer_bandwidth, plant.dt))

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Restart the observer (all of it, or only the batch members where ``mask``)."""
        if mask is None or getattr(self, "_z", None) is None:
            self._z: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
            self._u: np.ndarray | None = None
            self._reprime: np.ndarray | None = None
            self.state = None
            return
        rows = np.asarray(mask, dtype=bool)
        if self._u.ndim > 1:
            rows = rows[:, None]
        self._reprime = np.broadcast_to(rows, self._u.shape)

    def observe(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One ESO step with the angle θ_k (rad); returns z = (z₁, z₂, z₃)."""
        if self._z is None or self._z[0].shape != theta.shape:
            zero = np.zeros_like(theta)
            return theta.copy(), zero, zero.copy()  # at rest: z = (θ, 0, 0)
        dt = self.plant.dt
        z1, z2, z3 = self._z
        acc = z3 + self._b0 * self._u  # z₃ + b₀u, rad/s²
        p1 = z1 + dt * z2 + 0.5 * dt * dt * acc  # prediction (ZOH model)
        p2 = z2 + dt * acc
        innovation = theta - p1  # θ_k − z̄₁
        l1, l2, l3 = self._gains
        z = (p1 + l1 * innovation, p2 + l2 * innovation, z3 + l3 * innovation)  # current-estimator correction
        if self._reprime is not None:
            zero = np.zeros_like(theta)
            z = (np.where(self._reprime, theta, z[0]), np.where(self._reprime, zero, z[1]),
                 np.where(self._reprime, zero, z[2]))
        return z

    def __call__(self, obs: Mapping[str, Any]) -> np.ndarray:
        n = self.n
        z1, z2, z3 = self.observe(get_obs(obs, "theta", n))  # encoders only
        self._reprime = None
        u0 = (get_obs(obs, "theta_ddot_ref", n) + self._kd * (get_obs(obs, "theta_dot_ref", n) - z2)
              + self._kp * (get_obs(obs, "theta_ref", n) - z1))  # u₀, Gao 2003
        torque = self._inertia * (u0 - z3)  # T = (u₀ − z₃)/b₀, Han 2009
        action = self.action(torque)
        self._z = (z1, z2, z3)
        self._u = applied_axis_torque(self.plant, action)
        self.state = self._z
        return action
