"""Computed-torque control, the model-based reference of the paper's [1] (Tzafestas et al.)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from biped_env.model.dynamics import LinkDynamics
from controllers.base import DEFAULT_BANDWIDTH, Controller, Gain, OuterLoopParams, as_gain, get_obs

__all__ = ["ComputedTorqueController", "ComputedTorqueParams"]


@dataclasses.dataclass(frozen=True)
class ComputedTorqueParams(OuterLoopParams):
    """Computed-torque parameters.

    Attributes:
      bandwidth, kp, kd: the outer loop of eq. (2)–(4) (λ = 30/s by default).
      mass_scale: factor on every link mass and inertia of the controller's *own* model (1 = the
        exact model, the "perfect model" reference; 0.8 / 1.2 / 0.5 / 1.5 = model mismatch).
    """

    bandwidth: Gain = DEFAULT_BANDWIDTH
    kp: Gain | None = None
    kd: Gain | None = None
    mass_scale: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        value = as_gain("mass_scale", self.mass_scale)
        if isinstance(value, np.ndarray):
            raise ValueError(f"mass_scale must be a single positive number, got {self.mass_scale!r}")
        object.__setattr__(self, "mass_scale", value)


class ComputedTorqueController(Controller):
    """Computed torque: the full inverse dynamics of eq. (1) around the outer loop eq. (2).

    ::

        a = θ̈̄ + Kd(θ̇̄ − θ̇) + Kp(θ̄ − θ)          (2)–(4)
        T = (D̂(θ) + Hₘ)·a + ĥ(θ, θ̇) + Ĝ(θ)       (1) with the controller's model D̂, ĥ, Ĝ
        u = Aᵀ·T                                    the env action (N·m)

    With unactuated joints (``actuated_ankle=False``; the walking env's stance foot) the
    unactuated direction of a is replaced by the one the dynamics allow (zero torque there), so
    the actuated joints follow a exactly: input–output linearisation, the standard controller of
    the hybrid-zero-dynamics walking literature.

    D̂, ĥ, Ĝ come from :class:`biped_env.model.dynamics.LinkDynamics` built on
    ``plant.params.scaled(mass_scale)``: the controller's own copy of the model, never MuJoCo's.
    Hₘ = ``plant.armature_inertia`` is the geared motors' reflected rotor inertia on the axes
    (0 for the paper's direct drives; not scaled by ``mass_scale``: it is a motor datasheet value).
    With the exact model the closed loop is θ̈ = a + D⁻¹·d for a disturbance d: the linear,
    decoupled PD error dynamics, disturbed only by d. Stateless; batch-native.
    """

    params_type = ComputedTorqueParams

    def __init__(self, plant, params: ComputedTorqueParams | None = None) -> None:
        super().__init__(plant, params)
        model_params = plant.params if self.params.mass_scale == 1.0 else plant.params.scaled(
            self.params.mass_scale)
        self.model = LinkDynamics(model_params, gravity=plant.gravity)
        self._motor_inertia = plant.armature_inertia if np.any(plant.armature) else None
        # Unactuated joints (a passive ankle; the walking env's stance foot): their directions
        # in θ, the columns A[:, U] of the axis map.
        unactuated = [j for j in range(len(plant.joint_names)) if j not in plant.actuated_joints]
        self._free = plant.axis_from_joint[:, unactuated].copy() if unactuated else None

    def axis_torque(self, obs: Mapping[str, Any]) -> np.ndarray:
        """T = D̂(θ)a + ĥ + Ĝ (N·m on the axes), shape (..., 5)."""
        a = self.auxiliary_acceleration(obs)
        theta = get_obs(obs, "theta", self.n)
        theta_dot = get_obs(obs, "theta_dot", self.n)
        if self._free is not None:
            return self._underactuated(theta, theta_dot, a)
        torque = self.model.inverse_dynamics(theta, theta_dot, a)  # (1)
        if self._motor_inertia is not None:
            torque = torque + a @ self._motor_inertia.T  # + Hₘ·a (the rotors)
        return torque

    def _underactuated(self, theta: np.ndarray, theta_dot: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Input–output linearisation of the actuated joints (Spong's partial feedback
        linearisation): θ̈ = a + A_U·λ, with λ such that the unactuated joints need no torque,
        (Aᵀ·T)_U = 0, i.e. λ = −(A_Uᵀ D A_U)⁻¹ A_Uᵀ (D a + h + G), with D = D̂(θ) + Hₘ."""
        d = self.model.mass_matrix(theta)
        if self._motor_inertia is not None:
            d = d + self._motor_inertia
        rest = self.model.coriolis(theta, theta_dot) + self.model.gravity(theta)
        free = self._free
        residual = np.einsum("...ij,...j->...i", d, a) + rest  # D a + h + G
        lam = np.linalg.solve(free.T @ (d @ free), -(free.T @ residual[..., None]))
        a = a + (free @ lam)[..., 0]
        return np.einsum("...ij,...j->...i", d, a) + rest  # (1) with the consistent θ̈

    def __call__(self, obs: Mapping[str, Any]) -> np.ndarray:
        return self.action(self.axis_torque(obs))
