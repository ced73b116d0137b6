"""The physical limits of a forward push on the walking biped, from the published model alone.

For a push of impulse J (N·s) over T s on the torso's CoM, at the state of the undisturbed walk at
phase s (the first control step of step ``step`` whose phase reaches s):

* **foot-keeping limit** (any response): with the stance foot as a pivot the floor's force on it,
  F = m·(ẍ_c, g + z̈_c) − F_ext, is affine in the action u and the push force P = J/T:
  F = F₀ + G·u + g_P·P (D(θ)θ̈ = T − h − G, T = A⁻ᵀ·S·u + J_torsoᵀ·(P, 0)). The foot stays on the
  floor without slipping only if some |u| ≤ limit gives F_z ≥ 0 and |F_x| ≤ μ·F_z, i.e.

      max_u min(μF_z − F_x, μF_z + F_x) = min_{λ∈[0,1]} [c_λ(P) + Σ_a |a_λ,a|·limit_a] ≥ 0

  (LP duality over the box; c_λ, a_λ the λ-mix of the two rows, evaluated on a grid of λ). J_keep
  is the largest J with that true at the push's first instant (the state moves little in 20 ms):
  it scales with T, so a 100 ms push of the same impulse is 5× easier to keep the foot under.
* **reach limit** (one step of the ALIP): the angular impulse J·z_torso about the stance foot
  raises L; J_reach is the impulse whose deadbeat step length (controllers/foot_placement.py)
  reaches the swing leg's limit, i.e. the largest push one step can absorb.
* **centripetal lift**: a rigid stance leg keeps the foot loaded while v_hip² < g·l cos φ; the hip
  speed at the push and √(g·l) are given to show how far the pushes are from that.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["push_states", "foot_keeping_impulse", "limits"]


def push_states(phases, step: int = 1, seed: int = 0) -> dict[float, dict[str, np.ndarray]]:
    """The observations of the undisturbed AFC-CA walk at the first control step of ``step``
    whose phase reaches each of ``phases``."""
    from biped_env.walking.env import Biped5WalkEnv
    from controllers import REGISTRY

    env = Biped5WalkEnv()
    ctrl = REGISTRY["afc"].from_env(env)
    obs, _ = env.reset(seed=seed)
    ctrl.reset()
    out: dict[float, dict[str, np.ndarray]] = {}
    steps = 0
    for _ in range(int(round(5.0 / env.dt))):
        for phase in phases:
            if phase not in out and steps == step and float(obs["phase"][0]) >= phase:
                out[phase] = {k: np.array(v, dtype=np.float64) for k, v in obs.items()}
        if len(out) == len(phases):
            break
        obs, _, _, _, info = env.step(ctrl(obs))
        steps += bool(info["touchdown"])
    return out


def _affine_force(plant, theta: np.ndarray, theta_dot: np.ndarray):
    """F₀ (2,), G (2, n_act) and g_P (2,): the floor's force on the pivot foot, N."""
    from biped_env.model.dynamics import LinkDynamics

    dyn = LinkDynamics(plant.params, plant.gravity)
    d = dyn.mass_matrix(theta) + np.asarray(plant.armature_inertia)
    rest = dyn.coriolis(theta, theta_dot) + dyn.gravity(theta)
    torque_map = np.linalg.inv(plant.axis_from_joint).T[:, list(plant.actuated_joints)]
    torso = dyn.lever_arms[2] * np.cos(theta)  # ∂x_torso/∂θ_j: T_ext = J_torsoᵀ·(P, 0)
    solved = np.linalg.solve(d, np.column_stack([-rest, torque_map, torso]))
    w = dyn.gravity_moment / plant.gravity
    sin, cos = np.sin(theta), np.cos(theta)
    mass = float(plant.params.total_mass)
    fx = (w * cos) @ solved  # m·ẍ_c per column
    fz = -(w * sin) @ solved
    f0 = np.array([fx[0] - (w * sin * theta_dot**2).sum(), mass * plant.gravity + fz[0]
                   - (w * cos * theta_dot**2).sum()])
    gain = np.vstack([fx[1:-1], fz[1:-1]])
    push = np.array([fx[-1] - 1.0, fz[-1]])  # F = m·a_c − (P, 0)
    return f0, gain, push


def _keepable(f0, gain, push, force: float, mu: float, limit: np.ndarray) -> float:
    """max over |u| ≤ limit of min(μF_z − F_x, μF_z + F_x) at push force ``force`` (N)."""
    lam = np.linspace(0.0, 1.0, 1001)[:, None]
    base = f0 + push * force
    rows_c = np.array([mu * base[1] - base[0], mu * base[1] + base[0]])
    rows_a = np.vstack([mu * gain[1] - gain[0], mu * gain[1] + gain[0]])
    c = lam[:, 0] * rows_c[0] + (1 - lam[:, 0]) * rows_c[1]
    a = lam * rows_a[0] + (1 - lam) * rows_a[1]
    return float((c + np.abs(a) @ limit).min())


def foot_keeping_impulse(plant, obs: dict[str, np.ndarray], duration: float, mu: float,
                         upper: float = 400.0) -> float:
    """J_keep (N·s): the largest forward impulse over ``duration`` s at which some action keeps
    the stance foot on the floor without slipping, at the state ``obs`` (bisection, 0.01 N·s)."""
    theta, theta_dot = obs["theta"], obs["theta_dot"]
    f0, gain, push = _affine_force(plant, theta, theta_dot)
    limit = np.asarray(plant.torque_limit, dtype=np.float64)
    if _keepable(f0, gain, push, upper / duration, mu, limit) >= 0:
        return upper
    lo, hi = 0.0, upper
    while hi - lo > 0.01:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _keepable(f0, gain, push, mid / duration, mu, limit) >= 0 else (lo, mid)
    return lo


def limits(phases=(0.25, 0.5, 0.75), durations=(0.02, 0.1), step: int = 1, seed: int = 0) -> dict[str, Any]:
    """The three limits of the module doc at each phase (and duration), JSON-ready."""
    from biped_env.walking.env import Biped5WalkEnv
    from controllers.foot_placement import FootPlacement, alip_state

    env = Biped5WalkEnv()
    plant = env.plant
    mu = float(env.model.geom_friction[0, 0])  # the floor's μ (what the simulation uses)
    fp = FootPlacement.from_env(env, inner="pd")
    leg = plant.params.links[0].length + plant.params.links[1].length
    states = push_states(phases, step, seed)
    out: dict[str, Any] = {"friction": mu, "leg_m": leg, "sqrt_gl_mps": math.sqrt(plant.gravity * leg),
                           "torque_limit_Nm": plant.torque_limit.tolist(), "phases": {}}
    for phase, obs in states.items():
        theta, theta_dot = obs["theta"], obs["theta_dot"]
        momentum, com_x, _, _ = alip_state(fp.dynamics, theta[None], theta_dot[None])
        torso_z = float(fp.dynamics.com_positions(theta[None])[0, 2, 1])  # m above the foot
        high = fp.step_limit[1]
        lo, hi = 0.0, 200.0
        while hi - lo > 0.01:  # the deadbeat step of L + J·z_torso against the reach
            mid = 0.5 * (lo + hi)
            rule, _ = fp._deadbeat(momentum + mid * torso_z, com_x)
            lo, hi = (mid, hi) if rule[0] <= high else (lo, mid)
        mass = float(plant.params.total_mass)
        hip = float(obs["base_velocity"][0])
        out["phases"][f"{phase:g}"] = {
            "keep_Ns": {f"{d * 1000:g}ms": foot_keeping_impulse(plant, obs, d, mu) for d in durations},
            "keep_Ns_mu_half": {f"{d * 1000:g}ms": foot_keeping_impulse(plant, obs, d, 0.5 * mu)
                                for d in durations},
            "reach_Ns": lo, "step_limit_m": high, "torso_height_m": torso_z,
            "hip_speed_mps": hip, "lift_impulse_Ns": mass * max(math.sqrt(plant.gravity * leg) - hip, 0.0),
        }
    return out


def anatomy(kind: str = "afc", impulses=(4.0, 8.0, 12.0, 20.0, 30.0), phase: float = 0.5, step: int = 1,
            seed: int = 0, window: float = 0.05) -> dict[str, Any]:
    """What the floor's force on the stance foot does in the ``window`` s from the push's start,
    for 20 ms pushes of ``impulses`` N·s at ``phase``, under three responses: the inner controller
    alone (``inner``), zero torque on every joint for the window (``zero``: the push alone; the robot
    then collapses, so only the window counts) and the foot-placement layer (``layer``, with its
    ground-reaction-aware saturation). Per run: whether the contact switch opened, the least F_z
    (N), the largest |F_x|/F_z while F_z > 0, the first time (ms after the push's start) an action
    reached the torque limit, and the outcome 1 s after the push (walked/fell)."""
    from biped_env.walking.env import Biped5WalkEnv
    from biped_env.world.disturbances import TorsoImpulse
    from controllers import REGISTRY
    from controllers.foot_placement import FootPlacement

    out: dict[str, Any] = {"kind": kind, "phase": phase, "window_s": window, "runs": []}
    for impulse in impulses:
        for response in ("inner", "zero", "layer"):
            push_model = TorsoImpulse(impulse=impulse, duration=0.02, phase=phase, step=step)
            env = Biped5WalkEnv(disturbance=push_model)
            ctrl = (FootPlacement.from_env(env, inner=kind) if response == "layer"
                    else REGISTRY[kind].from_env(env))
            limit = np.asarray(env.plant.torque_limit)
            obs, _ = env.reset(seed=seed)
            ctrl.reset()
            push, lift, least, ratio, saturated, outcome = None, False, math.inf, 0.0, None, "walked"
            while True:
                action = np.asarray(ctrl(obs))
                inside = push is not None and env.time - push < window
                if inside and response == "zero":
                    action = np.zeros_like(action)
                if inside and saturated is None and np.any(np.abs(action) >= limit):
                    saturated = 1000.0 * (env.time - push)
                obs, _, terminated, _, info = env.step(action)
                if push is None and env.disturbance.start_time is not None:
                    push = env.disturbance.start_time
                if push is not None and info["time"] - push <= window:
                    fx, fz = (float(v) for v in obs["ground_force"])
                    lift |= obs["foot_contact"][0] == 0.0
                    least = min(least, fz)
                    if fz > 0:
                        ratio = max(ratio, abs(fx) / fz)
                if terminated:
                    outcome = "fell"
                    break
                if push is not None and info["time"] - push >= 1.0:
                    break
            out["runs"].append({"impulse_Ns": impulse, "response": response, "liftoff": bool(lift),
                                "least_normal_N": least, "largest_friction_ratio": ratio,
                                "saturated_ms": saturated, "outcome": outcome})
    return out
