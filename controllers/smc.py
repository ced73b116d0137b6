"""Sliding-mode control with a boundary layer over the nominal-inertia outer loop.

Sources: J.-J. E. Slotine and W. Li, *Applied Nonlinear Control*, Prentice Hall, 1991, chapter 7
("Sliding control"): the sliding surface of §7.1 (s = (d/dt + λ)^(n−1) x̃, here n = 2), the
sliding condition ½ d(s²)/dt ≤ −η|s| of §7.1, and the boundary layer of §7.2, which replaces
sgn(s) by sat(s/Φ) so that the control is continuous and does not chatter; V. I. Utkin,
*Sliding Modes in Control and Optimization*, Springer, 1992, for the equivalent control. The
paper's own reference [1] (Tzafestas et al. 1996) combines computed torque with such a term.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from controllers.base import DEFAULT_BANDWIDTH, Controller, Gain, OuterLoopParams, as_gain, column, get_obs

__all__ = ["SlidingModeController", "SlidingModeParams", "DEFAULT_SWITCHING_GAIN", "DEFAULT_BOUNDARY_LAYER"]

# Defaults from benchmarks/tuning/experiment.py (docs/results/tuning.json, "smc"; tests/test_comparators.py
# checks they agree). K by the gain condition: 1.2 × the largest lumped disturbance |Q_i| measured
# in the paper's scenario after the step transient (t ≥ 0.3 s: 106.5 N·m on axis 2), rounded up
# to 10 N·m. Φ by search: the Φ of a log grid with the lowest ATE on the nominal robot among those
# that stay stable and do not chatter (≤ 100 torque reversals per joint per second) on the nominal
# robot and on robots 20 % lighter and heavier.
DEFAULT_SWITCHING_GAIN = 130.0  # N·m, K
DEFAULT_BOUNDARY_LAYER = 0.3972  # rad/s, Φ (the units of s)


def saturation(x: np.ndarray) -> np.ndarray:
    """sat(x) = x for |x| ≤ 1, sgn(x) otherwise (Slotine & Li 1991, §7.2)."""
    return np.clip(x, -1.0, 1.0)


@dataclasses.dataclass(frozen=True)
class SlidingModeParams(OuterLoopParams):
    """Sliding-mode parameters.

    Attributes:
      switching_gain: K (N·m, the same on every axis), the amplitude of the switching term. The
        sliding condition holds outside the boundary layer when K exceeds the bound of the lumped
        disturbance |Q_i| = |H_ii·θ̈_i − T_i| on every axis (gravity, coupling through the
        off-diagonal inertia, external torques; see :class:`SlidingModeController`). A number or
        an array (N,); 0 turns the controller into PD (mode "inertia").
      boundary_layer: Φ (rad/s, the units of s), the half-width of the boundary layer; inside it
        the switching term is the linear K·s/Φ, outside it is ±K. > 0; a number or (N,).
      surface_slope: λ_s (1/s) of the sliding surface s = ė + λ_s·e; None = the outer loop's
        bandwidth λ (30/s), which makes the outer loop itself a linear reaching law on the same s.
      bandwidth, kp, kd: the PD outer loop of eq. (2)–(4), λ = 30/s.
    """

    switching_gain: Gain = DEFAULT_SWITCHING_GAIN
    boundary_layer: Gain = DEFAULT_BOUNDARY_LAYER
    surface_slope: Gain | None = None
    bandwidth: Gain = DEFAULT_BANDWIDTH
    kp: Gain | None = None
    kd: Gain | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "switching_gain", as_gain("switching_gain", self.switching_gain,
                                                           allow_zero=True))
        object.__setattr__(self, "boundary_layer", as_gain("boundary_layer", self.boundary_layer))
        if self.surface_slope is not None:
            object.__setattr__(self, "surface_slope", as_gain("surface_slope", self.surface_slope))

    @property
    def slope(self) -> Gain:
        """λ_s (1/s): ``surface_slope`` or, by default, the outer loop's bandwidth λ."""
        return self.bandwidth if self.surface_slope is None else self.surface_slope


class SlidingModeController(Controller):
    r"""Sliding-mode control on the paper's axes θ1…θ5, with a boundary layer; stateless.

    With e = θ̄ − θ (the paper's tracking error) and the nominal inertia H = diag(H) (kg·m²,
    ``plant.inertia_diag``, the same crude model as AFC-CA with K_in = 1):

    ==========================================  ===================================================
    line                                         source
    ==========================================  ===================================================
    e = θ̄ − θ,  ė = θ̇̄ − θ̇                        tracking error (Slotine & Li's x̃ = −e)
    s = ė + λ_s·e                                 sliding surface, Slotine & Li 1991 §7.1, n = 2
    a = θ̈̄ + Kd·ė + Kp·e                          outer loop, the paper's eq. (2)–(4)
    T_eq = H·a                                    equivalent control on the nominal model (Utkin
                                                  1992; Slotine & Li §7.1 û with f̂ = 0, b̂ = 1/H)
    T = T_eq + K·sat(s/Φ)                         switching term in a boundary layer of width Φ,
                                                  Slotine & Li 1991 §7.2 (sgn(s) → sat(s/Φ))
    u = Aᵀ·T                                      joint torques = the env action (N·m)
    ==========================================  ===================================================

    With λ_s = λ (the default) the outer loop is T_eq = H(θ̈̄ + λė) + Hλ·s: Slotine & Li's
    equivalent control plus a linear reaching term on the same surface. K = 0 gives PD.

    **Gain condition.** Write the plant on axis i as H_ii·θ̈_i = T_i + Q_i, where Q_i lumps
    gravity, the coupling through the off-diagonal inertia and the external disturbance (the same
    Q as AFC-CA's eq. 6). Then ṡ_i = −λ s_i − (K/H_ii)·sat(s_i/Φ) − Q_i/H_ii, so outside the layer
    ½ d(s_i²)/dt ≤ −((K − |Q_i|)/H_ii)·|s_i|: the sliding condition of §7.1 holds with
    η_i = (K − sup|Q_i|)/H_ii > 0 **iff the switching gain exceeds the disturbance bound**,
    K > sup_t |Q_i(t)| (N·m). The trajectory then enters the layer |s| ≤ Φ and stays there, where
    |e| ≤ Φ/λ_s after the transient (Slotine & Li §7.2, tracking precision ε = Φ/λ^(n−1)).
    benchmarks/tuning/experiment.py measures sup|Q| in the paper's scenario beside the chosen K.

    **No chattering.** Inside the layer the switching term is the linear gain K/Φ on s, so with
    Φ wide enough for the 1 kHz loop the torque is continuous; a too thin layer (Φ → 0, the pure
    sgn) makes the torque reverse at every sample. tests/test_comparators.py measures both.

    Batch-native: obs (N, 5); ``switching_gain``, ``boundary_layer``, ``surface_slope`` and the
    outer-loop gains may be arrays (N,).

    Attributes (after a call, for analysis):
      sliding_variable: s of the last call (rad/s, on the axes).
      switching_torque: K·sat(s/Φ) of the last call (N·m, on the axes).
    """

    params_type = SlidingModeParams

    def __init__(self, plant, params: SlidingModeParams | None = None) -> None:
        super().__init__(plant, params)
        p = self.params
        self._inertia = np.array(plant.inertia_diag, dtype=np.float64)  # H = diag(H), kg·m²
        self._slope = column(p.slope)  # λ_s, 1/s
        self._gain = column(p.switching_gain)  # K, N·m
        self._layer = column(p.boundary_layer)  # Φ, rad/s

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Stateless: nothing to clear (``mask`` accepted for the batched autoreset interface)."""
        self.sliding_variable = None
        self.switching_torque = None

    def axis_torque(self, obs: Mapping[str, Any]) -> np.ndarray:
        """T = H·a + K·sat(s/Φ) (N·m on the axes), shape (..., 5)."""
        n = self.n
        e = get_obs(obs, "theta_ref", n) - get_obs(obs, "theta", n)  # e = θ̄ − θ, rad
        e_dot = get_obs(obs, "theta_dot_ref", n) - get_obs(obs, "theta_dot", n)  # ė, rad/s
        s = e_dot + self._slope * e  # s = ė + λ_s e (§7.1)
        switching = self._gain * saturation(s / self._layer)  # K·sat(s/Φ) (§7.2)
        self.sliding_variable = s
        self.switching_torque = switching
        return self._inertia * self.auxiliary_acceleration(obs) + switching  # T = H·a + K sat(s/Φ)

    def __call__(self, obs: Mapping[str, Any]) -> np.ndarray:
        return self.action(self.axis_torque(obs))
