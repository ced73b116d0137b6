"""The walker's dynamics in CasADi symbols, derived from the parameter table (needs CasADi).

Two models of the same robot, both by Lagrange's equations from the kinetic and potential energy
of the five links plus the motors' reflected rotor inertia (armature N²·J_m on the four joints):

* **floating**: the floor model's coordinates q = [x, z, pitch, hip_0, knee_0, hip_1, knee_1]
  (m, rad; x, z of the hip; the gait data's angle convention), exactly MuJoCo's qpos of
  ``Biped5Walk-v0``. M(q) (7 × 7) and the bias h(q, q̇) = C(q, q̇)q̇ + G(q) are MuJoCo's
  ``mj_fullM`` and ``qfrc_bias`` (``tests/test_gaits.py`` checks them to 1e-9);
* **pinned** (single support, leg 0 in stance with its foot pinned at the origin): q = [pitch,
  hip_st, knee_st, hip_sw, knee_sw] (rad), the hip placed on the stance leg,

      (x, z) = l_t·(sin θ2, cos θ2) + l_s·(sin θ1, cos θ1),  θ2 = pitch + hip_st, θ1 = θ2 + knee_st,

  with M (5 × 5) and h (5,) from the same Lagrangian. The joint torques τ (hip_st, knee_st,
  hip_sw, knee_sw, N·m, the sign of the joint angle) enter as generalized forces B·τ, B = [0; I₄]:
  the pitch row is the unactuated one.

Kinematics (every hinge about +y; a positive angle turns +z toward +x): the torso points up from
the hip, (sin p, cos p); a thigh hangs down, (−sin(p + h), −cos(p + h)); its shank hangs from the
knee along (−sin(p + h + k), −cos(p + h + k)). The legs are both built from the hanging-leg entries
of :mod:`biped_env.model.params` (thigh = link 4, shank = link 5), as the floor model is
(:mod:`biped_env.walking.model`).

    T = Σ_k ½ m_k |v_k|² + ½ I_k ω_k² + ½ Σ_j a_j q̇_j²,   V = g Σ_k m_k z_k
    M = ∂²T/∂q̇²,   h = (∂(M q̇)/∂q) q̇ − ∂T/∂q + ∂V/∂q
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from biped_env.model.actuators import RABBIT_ACTUATORS, ActuatorParams
from biped_env.model.params import GRAVITY, RABBIT, BipedParams

__all__ = ["FloatingModel", "PinnedModel", "WalkerModel", "walker_model"]


def _up(a):
    return ca.vertcat(ca.sin(a), ca.cos(a))


def _down(a):
    return ca.vertcat(-ca.sin(a), -ca.cos(a))


@dataclasses.dataclass(frozen=True)
class FloatingModel:
    """CasADi functions of the floating-base model (q, q̇: (7,), SI units).

    Attributes:
      mass_matrix: q ↦ M (7 × 7), kg, kg·m, kg·m² (armature included).
      bias: (q, q̇) ↦ h = C q̇ + G (7,), N, N·m (MuJoCo's qfrc_bias).
      feet: q ↦ (2 × 2) world (x, z) of the feet (columns: legs 0, 1), m.
      foot_jacobians: q ↦ (J_0, J_1), each (2 × 7): ∂foot/∂q.
      com: q ↦ (2,) the whole robot's centre of mass, m.
    """

    mass_matrix: ca.Function
    bias: ca.Function
    feet: ca.Function
    foot_jacobians: ca.Function
    com: ca.Function


@dataclasses.dataclass(frozen=True)
class PinnedModel:
    """CasADi functions of the single-support model, stance leg 0 pinned at the origin
    (q, q̇: (5,) = pitch, hip_st, knee_st, hip_sw, knee_sw).

    Attributes:
      mass_matrix: q ↦ M (5 × 5), kg·m².
      bias: (q, q̇) ↦ h = C q̇ + G (5,), N·m.
      floating: (q, q̇) ↦ (q₇, q̇₇) the floor model's coordinates of the same state.
      swing_foot: q ↦ (2,) world (x, z) of the swing foot, m.
      com: q ↦ (2,) the centre of mass, m.
      compact_mass_matrix, compact_bias: the same M and h in the closed form of link coordinates
        (a far smaller expression graph, which the optimizer uses):

            θ = A q (θ1 = p + h_st + k_st, θ2 = p + h_st, θ3 = p, θ4 = p + h_sw, θ5 = θ4 + k_sw)
            D_ij(θ) = C_ij cos(θi − θj),  C = Σ_k m_k R_kᵀ R_k + diag(I_k)   (R: lever arms, m)
            M = Aᵀ D A + diag(0, a, a, a, a),  h = Aᵀ (C∘sin(θi − θj) θ̇j² − g Σ_k m_k R_ki sin θi)
    """

    mass_matrix: ca.Function
    bias: ca.Function
    floating: ca.Function
    swing_foot: ca.Function
    com: ca.Function
    compact_mass_matrix: ca.Function
    compact_bias: ca.Function


@dataclasses.dataclass(frozen=True)
class WalkerModel:
    """Both models and the numbers they were built from.

    Attributes:
      floating, pinned: the two models.
      total_mass: kg. gravity: m/s². armature: (4,) kg·m² (hip_0, knee_0, hip_1, knee_1).
      thigh, shank: leg segment lengths, m.
    """

    floating: FloatingModel
    pinned: PinnedModel
    total_mass: float
    gravity: float
    armature: np.ndarray
    thigh: float
    shank: float


def _energies(q, dq, params: BipedParams, armature: np.ndarray, gravity: float, wrt):
    """Kinetic and potential energy (J) of the floating model at q, q̇ (expressions of the symbols
    ``wrt`` = (coordinates, rates)), the feet and the CoM (module doc)."""
    torso, thigh, shank = params.links[2], params.links[3], params.links[4]
    hip = ca.vertcat(q[0], q[1])
    pitch, dpitch = q[2], dq[2]
    bodies = [(torso.mass, torso.inertia, hip + torso.com * _up(pitch), dpitch)]
    feet = []
    for h, k in ((3, 4), (5, 6)):
        a_thigh = pitch + q[h]
        knee = hip + thigh.length * _down(a_thigh)
        bodies.append((thigh.mass, thigh.inertia, hip + thigh.com * _down(a_thigh), dpitch + dq[h]))
        a_shank = a_thigh + q[k]
        bodies.append((shank.mass, shank.inertia, knee + shank.com * _down(a_shank), dpitch + dq[h] + dq[k]))
        feet.append(knee + shank.length * _down(a_shank))
    kinetic = 0.0
    potential = 0.0
    mass = 0.0
    com = 0.0
    for m, inertia, pos, omega in bodies:
        vel = ca.jtimes(pos, wrt[0], wrt[1])  # v = (∂p/∂q) q̇
        kinetic += 0.5 * m * ca.dot(vel, vel) + 0.5 * inertia * omega**2
        potential += m * gravity * pos[1]
        mass += m
        com += m * pos
    for j, a in enumerate(armature):
        kinetic += 0.5 * float(a) * dq[3 + j] ** 2  # the rotor: ½ N²J_m q̇_j²
    return kinetic, potential, ca.horzcat(*feet), com / mass, mass


def _lagrange(kinetic, potential, q, dq):
    """M = ∂²T/∂q̇², h = (∂(M q̇)/∂q) q̇ − ∂T/∂q + ∂V/∂q."""
    mass_matrix = ca.hessian(kinetic, dq)[0]
    momentum = ca.mtimes(mass_matrix, dq)
    bias = ca.mtimes(ca.jacobian(momentum, q), dq) - ca.gradient(kinetic, q) + ca.gradient(potential, q)
    return mass_matrix, bias


# θ = A·q: the link angles from (pitch, hip_st, knee_st, hip_sw, knee_sw).
AXES_FROM_JOINTS = np.array([[1.0, 1.0, 1.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0, 0.0],
                             [1.0, 0.0, 0.0, 1.0, 0.0], [1.0, 0.0, 0.0, 1.0, 1.0]])


def _compact(q, dq, params: BipedParams, armature: np.ndarray, gravity: float):
    """M and h of the pinned model in the closed form of :class:`PinnedModel` (both legs from the
    hanging-leg entries, as the floor model: stance shank CoM l_s − c_s above the ankle, stance
    thigh CoM l_t − c_t above the knee)."""
    torso, thigh, shank = params.links[2], params.links[3], params.links[4]
    ls, lt = shank.length, thigh.length
    arms = np.array([[ls - shank.com, 0, 0, 0, 0], [ls, lt - thigh.com, 0, 0, 0], [ls, lt, torso.com, 0, 0],
                     [ls, lt, 0, -thigh.com, 0], [ls, lt, 0, -lt, -shank.com]])
    masses = np.array([shank.mass, thigh.mass, torso.mass, thigh.mass, shank.mass])
    inertias = np.array([shank.inertia, thigh.inertia, torso.inertia, thigh.inertia, shank.inertia])
    coupling = np.einsum("k,ki,kj->ij", masses, arms, arms) + np.diag(inertias)
    moment = gravity * masses @ arms
    a = AXES_FROM_JOINTS
    theta, rate = ca.mtimes(a, q), ca.mtimes(a, dq)
    d = ca.SX(5, 5)
    hv = []
    for i in range(5):
        row = 0
        for j in range(5):
            d[i, j] = coupling[i, j] * ca.cos(theta[i] - theta[j])
            if i != j:
                row += coupling[i, j] * ca.sin(theta[i] - theta[j]) * rate[j] ** 2
        hv.append(row - moment[i] * ca.sin(theta[i]))
    mass = ca.mtimes([a.T, d, a]) + ca.diag(ca.DM(np.concatenate([[0.0], armature])))
    return mass, ca.mtimes(a.T, ca.vertcat(*hv))


def walker_model(params: BipedParams = RABBIT, actuators: ActuatorParams = RABBIT_ACTUATORS,
                 gravity: float = GRAVITY) -> WalkerModel:
    """Build the floating and pinned models (module doc) for ``params`` and the motors' armature."""
    armature = actuators.armature(4)
    q7 = ca.SX.sym("q", 7)
    dq7 = ca.SX.sym("dq", 7)
    kinetic, potential, feet, com, mass = _energies(q7, dq7, params, armature, gravity, (q7, dq7))
    m7, h7 = _lagrange(kinetic, potential, q7, dq7)
    jac = [ca.jacobian(feet[:, leg], q7) for leg in (0, 1)]
    floating = FloatingModel(
        mass_matrix=ca.Function("M7", [q7], [m7]),
        bias=ca.Function("h7", [q7, dq7], [h7]),
        feet=ca.Function("feet7", [q7], [feet]),
        foot_jacobians=ca.Function("J7", [q7], jac),
        com=ca.Function("com7", [q7], [com]),
    )
    # Pinned: the hip on the stance leg (leg 0), foot at the origin.
    q5 = ca.SX.sym("q", 5)
    dq5 = ca.SX.sym("dq", 5)
    thigh, shank = params.links[3].length, params.links[4].length
    t2 = q5[0] + q5[1]
    t1 = t2 + q5[2]
    hip = thigh * _up(t2) + shank * _up(t1)
    q_of = ca.vertcat(hip, q5)
    dq_of = ca.jtimes(q_of, q5, dq5)
    k5, v5, feet5, com5, _ = _energies(q_of, dq_of, params, armature, gravity, (q5, dq5))
    m5, h5 = _lagrange(k5, v5, q5, dq5)
    cm, cb = _compact(q5, dq5, params, armature, gravity)
    pinned = PinnedModel(
        compact_mass_matrix=ca.Function("M5c", [q5], [cm]),
        compact_bias=ca.Function("h5c", [q5, dq5], [cb]),
        mass_matrix=ca.Function("M5", [q5], [m5]),
        bias=ca.Function("h5", [q5, dq5], [h5]),
        floating=ca.Function("q7_of_q5", [q5, dq5], [q_of, dq_of]),
        swing_foot=ca.Function("swing_foot5", [q5], [feet5[:, 1]]),
        com=ca.Function("com5", [q5], [com5]),
    )
    return WalkerModel(floating=floating, pinned=pinned, total_mass=float(mass), gravity=gravity,
                       armature=armature, thigh=thigh, shank=shank)
