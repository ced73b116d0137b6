"""The hybrid zero dynamics of a Bezier gait, in CasADi symbols (needs CasADi).

A gait is the 4 × 6 Bezier coefficients α of the outputs y = (hip_st, knee_st, hip_sw, knee_sw)
(rad) over the phase s = (θ_p − θ⁺)/(θ⁻ − θ⁺), θ_p = pitch + hip_st + knee_st/2 = (θ1 + θ2)/2
(:mod:`biped_env.world.gait`). On the constraint surface y = B(s) the pose is a function of θ_p
alone,

    q(θ_p) = [θ_p − y₀ − y₁/2, y],  q′ = dq/dθ_p,  q″ = d²q/dθ_p²,

and the single-support dynamics M(q)q̈ + h(q, q̇) = [0; τ] (:mod:`biped_env.gaits.model`, pinned)
with q̇ = q′θ̇, q̈ = q′θ̈ + q″θ̇² reduce, through the unactuated pitch row, to the zero dynamics

    θ̈ = A(θ) + B(θ)·θ̇²,   A = −G₀/(M q′)₀,   B = −((M q″)₀ + c₀)/(M q′)₀           (ZD)

(c(q) θ̇² = C(q, q′θ̇)q′θ̇, the Coriolis terms; G the gravity). With w = θ̇² this is linear:
dw/dθ = 2A + 2B·w. The torques and the ground force are then affine in w:

    τ = (M q′)₁…₄ θ̈ + (M q″ + c)₁…₄ θ̇² + G₁…₄
    F = m·(c′θ̈ + c″θ̇²) + m·g·ẑ                  (Newton on the centre of mass c(θ_p))

**Impact invariance.** The rigid impact (new stance foot sticks, the old one leaves without
impulse) on the floating model, [M −J₁ᵀ; J₁ 0][q̇⁺; Λ] = [M q̇⁻; 0], followed by the relabelling
θ⁺ = (θ5, θ4, θ3, θ2, θ1)⁻, maps the surface into itself when

    α₀ = (α₅[hip_sw], α₅[knee_sw], α₅[hip_st], α₅[knee_st]),  θ⁺ = θ_p(relabelled q⁻),
    α₁ = α₀ + (θ⁻ − θ⁺)/5 · (dy/dθ_p)⁺   (the post-impact output rates per unit phase rate),

so :func:`full_alpha` computes α₀, α₁ and θ⁺ from the free coefficients α₂…α₅ and θ⁻. The phase
rate jumps by δ = θ̇⁺/θ̇⁻ (independent of θ̇⁻), so w⁺ = δ²·w⁻.
"""

from __future__ import annotations

import math

import casadi as ca

from biped_env.gaits.model import WalkerModel

__all__ = ["bezier", "full_alpha", "impact", "impact_function", "node_function", "parameter_function"]

DEGREE = 5
RELABEL_OUTPUTS = (2, 3, 0, 1)  # y⁺ = (hip_sw, knee_sw, hip_st, knee_st)⁻


def bezier(alpha, s):
    """B(s) = Σ_k α_k C(5, k) s^k (1 − s)^(5−k), rows of ``alpha`` (4 × 6) → (4,)."""
    return sum(alpha[:, k] * math.comb(DEGREE, k) * s**k * (1 - s) ** (DEGREE - k) for k in range(DEGREE + 1))


def _pose(alpha, theta_plus, theta_minus, s):
    """q(s) = [θ_p − y₀ − y₁/2, y] (5,), θ_p = θ⁺ + s(θ⁻ − θ⁺) (rad)."""
    y = bezier(alpha, s)
    phase = theta_plus + s * (theta_minus - theta_plus)
    return ca.vertcat(phase - y[0] - 0.5 * y[1], y)


def impact(model: WalkerModel, alpha, theta_plus, theta_minus):
    """The touchdown at s = 1 for a unit pre-impact phase rate θ̇⁻ = 1 rad/s.

    Returns a dict of expressions: ``q_minus`` (5,), ``dq_minus`` (5,) per unit θ̇⁻,
    ``q_plus``, ``dq_plus`` (5,) relabelled (rad, rad/s per rad/s), ``delta`` = θ̇⁺/θ̇⁻,
    ``impulse`` (2,) the world-frame impulse on the new stance foot per unit θ̇⁻ (N·s per rad/s),
    ``liftoff`` (2,) the old stance foot's velocity just after (m/s per rad/s), ``step`` (2,) the
    swing foot's position (m), ``foot_rate`` (2,) its velocity before (m/s per rad/s).
    """
    pinned, floating = model.pinned, model.floating
    s = ca.SX.sym("s")
    q_s = _pose(alpha, theta_plus, theta_minus, s)
    span = theta_minus - theta_plus
    dq_s = ca.jacobian(q_s, s) / span  # dq/dθ_p
    q_minus = ca.substitute(q_s, s, 1.0)
    dq_minus = ca.substitute(dq_s, s, 1.0)
    q7, dq7 = pinned.floating(q_minus, dq_minus)
    m7 = floating.mass_matrix(q7)
    j0, j1 = floating.foot_jacobians(q7)
    kkt = ca.blockcat([[m7, -j1.T], [j1, ca.SX.zeros(2, 2)]])
    sol = ca.solve(kkt, ca.vertcat(ca.mtimes(m7, dq7), ca.SX.zeros(2)))
    dq7_plus, impulse = sol[:7], sol[7:]
    q_plus = ca.vertcat(q_minus[0], q_minus[3], q_minus[4], q_minus[1], q_minus[2])
    dq_plus = ca.vertcat(dq7_plus[2], dq7_plus[5], dq7_plus[6], dq7_plus[3], dq7_plus[4])
    delta = dq_plus[0] + dq_plus[1] + 0.5 * dq_plus[2]  # θ̇_p⁺ per unit θ̇_p⁻
    return {"q_minus": q_minus, "dq_minus": dq_minus, "q_plus": q_plus, "dq_plus": dq_plus,
            "delta": delta, "impulse": impulse, "liftoff": ca.mtimes(j0, dq7_plus),
            "step": pinned.swing_foot(q_minus), "foot_rate": ca.mtimes(j1, dq7)}


def full_alpha(model: WalkerModel, free, theta_minus):
    """α (4 × 6) and θ⁺ from the free coefficients ``free`` = α₂…α₅ (4 × 4) and θ⁻ (module doc).

    α₀ and θ⁺ depend on α₅ and θ⁻ only; α₁ on α₄, α₅, θ⁻ (through the impact at s = 1, which
    needs α₄, α₅ and θ⁺ only), so the construction is explicit."""
    a5 = free[:, 3]
    a0 = ca.vertcat(*[a5[k] for k in RELABEL_OUTPUTS])
    pitch_minus = theta_minus - a5[0] - 0.5 * a5[1]
    theta_plus = pitch_minus + a5[2] + 0.5 * a5[3]  # θ_p of the relabelled pre-impact pose
    # The impact needs q(1) and q′(1): α₄, α₅ (B(1) = α₅, B′(1) = 5(α₅ − α₄)); α₀…α₃ do not matter.
    partial = ca.horzcat(a0, a0, free)
    imp = impact(model, partial, theta_plus, theta_minus)
    span = theta_minus - theta_plus
    a1 = a0 + span / DEGREE * imp["dq_plus"][1:] / imp["delta"]
    return ca.horzcat(a0, a1, free), theta_plus


def node_function(model: WalkerModel) -> ca.Function:
    """f(s, α, θ⁺, θ⁻) → the zero dynamics' terms at phase s (module doc), all SI:

    q (5), dq_dtheta q′ (5), A, B (ZD, rad/s² and 1/rad), tau_a, tau_b (4 each: τ = τa + τb·θ̇²,
    N·m), force_a, force_b (2 each: F = Fa + Fb·θ̇², N, world frame, on the stance foot),
    foot (2, the swing foot, m), foot_ds (2, d foot/ds, m), pivot ((M q′)₀, kg·m²)."""
    s = ca.SX.sym("s")
    alpha = ca.SX.sym("alpha", 4, DEGREE + 1)
    theta_plus = ca.SX.sym("theta_plus")
    theta_minus = ca.SX.sym("theta_minus")
    span = theta_minus - theta_plus
    pinned = model.pinned
    q = _pose(alpha, theta_plus, theta_minus, s)
    q1 = ca.jacobian(q, s) / span
    q2 = ca.jacobian(ca.jacobian(q, s), s) / span**2
    mass = pinned.compact_mass_matrix(q)
    gravity = pinned.compact_bias(q, ca.SX.zeros(5))
    coriolis = pinned.compact_bias(q, q1) - gravity  # C(q, q′)q′: the θ̇² coefficient
    mq1 = ca.mtimes(mass, q1)
    mq2 = ca.mtimes(mass, q2)
    a = -gravity[0] / mq1[0]
    b = -(mq2[0] + coriolis[0]) / mq1[0]
    tau_a = mq1[1:] * a + gravity[1:]
    tau_b = mq1[1:] * b + mq2[1:] + coriolis[1:]
    com = pinned.com(q)
    c1 = ca.jacobian(com, s) / span
    c2 = ca.jacobian(ca.jacobian(com, s), s) / span**2
    m, g = model.total_mass, model.gravity
    force_a = m * c1 * a + ca.vertcat(0.0, m * g)
    force_b = m * (c1 * b + c2)
    foot = pinned.swing_foot(q)
    return ca.Function(
        "zero_dynamics", [s, alpha, theta_plus, theta_minus],
        [q, q1, a, b, tau_a, tau_b, force_a, force_b, foot, ca.jacobian(foot, s), mq1[0]],
        ["s", "alpha", "theta_plus", "theta_minus"],
        ["q", "dq_dtheta", "A", "B", "tau_a", "tau_b", "force_a", "force_b", "foot", "foot_ds", "pivot"])


IMPACT_OUTPUTS = ("q_minus", "dq_minus", "q_plus", "dq_plus", "delta", "impulse", "liftoff", "step",
                  "foot_rate")


def impact_function(model: WalkerModel) -> ca.Function:
    """:func:`impact` as a function of (α, θ⁺, θ⁻), outputs named as its dict."""
    alpha = ca.SX.sym("alpha", 4, DEGREE + 1)
    theta_plus = ca.SX.sym("theta_plus")
    theta_minus = ca.SX.sym("theta_minus")
    out = impact(model, alpha, theta_plus, theta_minus)
    return ca.Function("impact", [alpha, theta_plus, theta_minus], [out[k] for k in IMPACT_OUTPUTS],
                       ["alpha", "theta_plus", "theta_minus"], list(IMPACT_OUTPUTS))


def parameter_function(model: WalkerModel) -> ca.Function:
    """:func:`full_alpha` as a function: (α₂…α₅ (4 × 4), θ⁻) → (α (4 × 6), θ⁺)."""
    free = ca.SX.sym("free", 4, 4)
    theta_minus = ca.SX.sym("theta_minus")
    alpha, theta_plus = full_alpha(model, free, theta_minus)
    return ca.Function("alpha_of", [free, theta_minus], [alpha, theta_plus], ["free", "theta_minus"],
                       ["alpha", "theta_plus"])
