"""Closed-form Lagrangian dynamics of the pinned 5-link biped in link coordinates, eq. (1).

    D(θ)·θ̈ + h(θ, θ̇) + G(θ) = T                                              (1)

θ are the paper's axes: the absolute angles of the five links from the vertical (rad), positive
about the hinge axis +y (a link pointing up tips forward, towards +x). Links 1–3 (stance shank,
stance thigh, torso) point up from their proximal joint; links 4–5 (swing thigh, swing shank)
hang down from theirs. The position of the CoM of link k, relative to the stance ankle, is

    p_k = Σ_j R[k, j] · (sin θ_j, cos θ_j)      (x forward, z up)

with a constant matrix R of signed lever arms (m). Then, with the constant coupling matrix
C = Σ_k m_k R[k]ᵀR[k] + diag(I_k):

    D_ij = C_ij cos(θ_i − θ_j)        (diagonal D_ii = C_ii is constant: the paper's [H]_diag)
    h_i  = Σ_j C_ij sin(θ_i − θ_j) θ̇_j²
    G_i  = −g sin θ_i Σ_k m_k R[k, i]

This module knows nothing of MuJoCo. It is the independent derivation the tests check the MJCF
model against, and the "own copy of the model" of the computed-torque controller. Every function
accepts a leading batch dimension: ``theta`` of shape (5,) or (N, 5).
"""

from __future__ import annotations

import numpy as np

from biped_env.model.params import GRAVITY, BipedParams

__all__ = ["LinkDynamics", "LINK_POINTS_UP"]

# +1 where link k points up from its proximal joint (stance shank, stance thigh, torso),
# -1 where it hangs down (swing thigh, swing shank).
LINK_POINTS_UP = np.array([1.0, 1.0, 1.0, -1.0, -1.0])


def lever_arms(params: BipedParams) -> np.ndarray:
    """The signed lever-arm matrix R (m), shape (5, 5): row k gives the CoM of link k.

    The stance leg is a chain ankle → knee → hip; the torso stands on the hip, and the swing leg
    hangs from the hip, so the torso's length never enters the swing leg's positions.
    """
    l1, l2, _, l4, _ = (link.length for link in params.links)
    c1, c2, c3, c4, c5 = (link.com for link in params.links)
    return np.array(
        [
            [c1, 0.0, 0.0, 0.0, 0.0],
            [l1, c2, 0.0, 0.0, 0.0],
            [l1, l2, c3, 0.0, 0.0],
            [l1, l2, 0.0, -c4, 0.0],
            [l1, l2, 0.0, -l4, -c5],
        ]
    )


class LinkDynamics:
    """D(θ), h(θ, θ̇) and G(θ) of eq. (1) for a parameter set.

    Attributes:
      coupling: the constant matrix C (kg·m²), shape (5, 5).
      inertia_diag: diag(D) = diag(C) (kg·m²), shape (5,): constant in link coordinates.
      gravity_moment: Σ_k m_k R[k, i] · g (N·m), shape (5,), so G = −gravity_moment · sin θ.
    """

    def __init__(self, params: BipedParams, gravity: float = GRAVITY) -> None:
        self.params = params
        masses = params.masses
        arms = lever_arms(params)
        inertias = np.array([link.inertia for link in params.links])
        self.coupling = np.einsum("k,ki,kj->ij", masses, arms, arms) + np.diag(inertias)
        self.inertia_diag = np.diag(self.coupling).copy()
        self.gravity_moment = gravity * masses @ arms
        self.lever_arms = arms

    def mass_matrix(self, theta: np.ndarray) -> np.ndarray:
        """D(θ) (kg·m²), shape (..., 5, 5)."""
        diff = theta[..., :, None] - theta[..., None, :]
        return self.coupling * np.cos(diff)

    def coriolis(self, theta: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
        """h(θ, θ̇): Coriolis and centripetal torques (N·m), shape (..., 5)."""
        diff = theta[..., :, None] - theta[..., None, :]
        return np.einsum("...ij,...j->...i", self.coupling * np.sin(diff), theta_dot**2)

    def gravity(self, theta: np.ndarray) -> np.ndarray:
        """G(θ): gravity torques (N·m), shape (..., 5)."""
        return -self.gravity_moment * np.sin(theta)

    def inverse_dynamics(
        self, theta: np.ndarray, theta_dot: np.ndarray, theta_ddot: np.ndarray
    ) -> np.ndarray:
        """T = D(θ)θ̈ + h(θ, θ̇) + G(θ) (N·m on the paper's axes), eq. (1)."""
        inertial = np.einsum("...ij,...j->...i", self.mass_matrix(theta), theta_ddot)
        return inertial + self.coriolis(theta, theta_dot) + self.gravity(theta)

    def forward_dynamics(
        self, theta: np.ndarray, theta_dot: np.ndarray, torque: np.ndarray
    ) -> np.ndarray:
        """θ̈ = D(θ)⁻¹ (T − h − G) (rad/s²)."""
        rhs = torque - self.coriolis(theta, theta_dot) - self.gravity(theta)
        return np.linalg.solve(self.mass_matrix(theta), rhs[..., None])[..., 0]

    def com_positions(self, theta: np.ndarray) -> np.ndarray:
        """CoM of each link relative to the stance ankle (m), shape (..., 5, 2) as (x, z)."""
        unit = np.stack([np.sin(theta), np.cos(theta)], axis=-1)  # (..., 5, 2)
        return np.einsum("kj,...jc->...kc", self.lever_arms, unit)
