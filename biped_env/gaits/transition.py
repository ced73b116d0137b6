"""The stop: one optimised, non-periodic last step from a library gait to standing in double
support (needs CasADi: ``pip install ".[gaits]"``).

The stop step is a Bezier step of the gait's form (:mod:`biped_env.gaits.hzd`) that begins where
the gait's touchdown leaves the robot and ends with both feet on the ground, slow enough that the
robot, its pose then held, comes to rest:

* **start**: α₀, α₁ and θ⁺ are the gait's (its impact maps onto this step's constraint surface)
  and w(0) = w⁺*, the gait's post-impact θ̇_p² on its orbit;
* **dynamics and limits**: as the gait optimizer's (:mod:`biped_env.gaits.optimize`: Hermite–
  Simpson collocation of the zero dynamics, the motors' torque and speed limits, the normal force
  and the friction cone in stance, the swing foot's clearance, knees and torso), θ̇_p² ≥
  ``min_rate``² (the step must end, not stall), no periodicity and no target speed;
* **end** (s = 1): the swing foot on the ground at least ``min_stance`` ahead of the stance foot,
  the centre of mass between the feet by ``com_margin`` on each side, and too little energy to
  vault the front foot with the pose locked: the landing with the joints held is a rigid body
  pinned at the front foot, [M −Cᵀ; C 0][q̇⁺; Λ] = [M q̇⁻; 0], C = [J_front; S_joints], whose
  kinetic energy ½q̇⁺ᵀMq̇⁺ must stay below ``energy_use`` × M·g·(|r| − r_z), the rise of the centre
  of mass r (from the front foot) to above it. The robot then rocks back onto its rear foot and
  stands (the walking env's standing reference, :func:`biped_env.gaits.library.standing_gait`);
* **objective**: ∫Σⱼτⱼ² dt (N²·m²·s) over the step.

:func:`stop_document` writes it in the gait JSON format (a :class:`~biped_env.world.gait.Gait`
reads it: its ``hzd_orbit_full_dynamics`` is this one step from the gait's w⁺*), plus a
``transition`` block (the gait it leaves, the standing pose, the landing's energy margin).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from typing import Any

import casadi as ca
import numpy as np

from biped_env.gaits.hzd import RELABEL_OUTPUTS, _pose, node_function
from biped_env.gaits.model import WalkerModel, walker_model
from biped_env.gaits.optimize import _ORBIT_KEYS, IPOPT_COLD_OPTIONS, KNEE_LIMIT, ORBIT_NOTE, exact_orbit
from biped_env.gaits.settings import OptimizerSettings
from biped_env.world.gait import Gait

__all__ = ["StopSettings", "optimize_stop", "stop_document"]


@dataclasses.dataclass(frozen=True)
class StopSettings:
    """The stop step's request (SI units); the limits shared with the gaits are ``limits``'.

    Attributes:
      limits: torque and joint speed limits, friction, normal force, clearance, torso bound, nodes,
        IPOPT's tolerance (:class:`~biped_env.gaits.settings.OptimizerSettings`).
      min_rate: θ̇_p ≥ this over the step, rad/s.
      min_stance: the stop's stance width (front foot ahead of the rear), at least, m.
      com_margin: the centre of mass at least this far inside each foot at touchdown, m.
      energy_use: the landing's locked kinetic energy over the energy to vault the front foot, at most.
      max_iter: IPOPT's iteration limit.
    """

    limits: OptimizerSettings = dataclasses.field(default_factory=OptimizerSettings)
    min_rate: float = 0.1
    min_stance: float = 0.3
    com_margin: float = 0.08
    energy_use: float = 0.5
    max_iter: int = 1000

    def __post_init__(self) -> None:
        for name in ("min_rate", "min_stance", "com_margin", "energy_use"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value <= 0:
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        if self.energy_use >= 1:
            raise ValueError(f"energy_use must be below 1 (a margin on the energy to vault), "
                             f"got {self.energy_use!r}")


def optimize_stop(gait: Gait, settings: StopSettings | None = None, model: WalkerModel | None = None,
                  stream=sys.stderr) -> dict[str, Any]:
    """The stop step after ``gait`` (module doc). Returns a dict: ``alpha`` (4 × 6), ``theta_plus``,
    ``theta_minus`` (rad), ``w_start`` (rad²/s²), ``cost`` (N²·m²·s), ``status``, ``success``,
    ``iterations``, ``solve_time_s`` (IPOPT, wall), ``violation`` (the largest, of any constraint),
    ``landing_energy_J``, ``vault_energy_J``, ``stance_m`` and ``com_ahead_of_rear_m``.

    Raises:
      RuntimeError: naming the gait, when the gait has no periodic orbit to start from."""
    st = StopSettings() if settings is None else settings
    lim = st.limits
    model = walker_model() if model is None else model
    node = node_function(model)
    orbit = exact_orbit(model, gait.alpha, gait.theta_plus, gait.theta_minus, node=node, samples=None)
    if orbit["w_fine"] is None:
        raise RuntimeError(f"gait: {gait.name!r} has no periodic orbit to stop from")
    w_plus = orbit["dtheta_plus"] ** 2
    n = lim.nodes
    free = ca.SX.sym("free", 4, 4)
    theta_minus = ca.SX.sym("theta_minus")
    w = ca.SX.sym("w", n + 1)
    theta_plus = float(gait.theta_plus)
    alpha = ca.horzcat(ca.DM(np.asarray(gait.alpha)[:, :2]), free)
    span = theta_minus - theta_plus
    s_points = np.linspace(0.0, 1.0, 2 * n + 1)
    q, q1, a, b, tau_a, tau_b, force_a, force_b, foot, _, pivot = node.map(2 * n + 1)(
        s_points.reshape(1, -1), alpha, theta_plus, theta_minus)
    h = 1.0 / n
    f_node = [span * (2 * a[2 * k] + 2 * b[2 * k] * w[k]) for k in range(n + 1)]
    w_all, defects = [], []
    for k in range(n):  # Hermite–Simpson, as the gait optimizer
        w_mid = 0.5 * (w[k] + w[k + 1]) + h / 8.0 * (f_node[k] - f_node[k + 1])
        f_mid = span * (2 * a[2 * k + 1] + 2 * b[2 * k + 1] * w_mid)
        defects.append(w[k + 1] - w[k] - h / 6.0 * (f_node[k] + 4 * f_mid + f_node[k + 1]))
        w_all += [w[k], w_mid]
    w_all.append(w[n])
    w_row = ca.horzcat(*w_all)
    rate = ca.sqrt(w_row)
    simpson = np.ones(2 * n + 1)
    simpson[1:-1:2], simpson[2:-1:2] = 4.0, 2.0
    simpson = (simpson * h / 6.0).reshape(1, -1)
    tau = tau_a + tau_b * ca.repmat(w_row, 4, 1)
    effort = span * ca.sum2(simpson * (ca.sum1(tau**2) / rate))  # ∫Στ² dt = ∫Στ² Δ/θ̇ ds
    force = force_a + force_b * ca.repmat(w_row, 2, 1)
    # The landing with the pose locked (module doc), per unit θ̇⁻, then × w⁻ = w_N.
    s = ca.SX.sym("s")
    q_s = _pose(alpha, theta_plus, theta_minus, s)
    q_end = ca.substitute(q_s, s, 1.0)
    dq_end = ca.substitute(ca.jacobian(q_s, s) / span, s, 1.0)
    q7, dq7 = model.pinned.floating(q_end, dq_end)
    m7 = model.floating.mass_matrix(q7)
    _, j_front = model.floating.foot_jacobians(q7)
    joints = ca.DM.zeros(4, 7)
    for j in range(4):
        joints[j, 3 + j] = 1.0
    c = ca.vertcat(j_front, joints)
    kkt = ca.blockcat([[m7, -c.T], [c, ca.SX.zeros(6, 6)]])
    dq_locked = ca.solve(kkt, ca.vertcat(ca.mtimes(m7, dq7), ca.SX.zeros(6)))[:7]
    landing = 0.5 * ca.mtimes([dq_locked.T, m7, dq_locked]) * w[n]
    com, feet = model.floating.com(q7), model.floating.feet(q7)
    r = com - feet[:, 1]
    vault = model.total_mass * model.gravity * (ca.sqrt(ca.dot(r, r)) - r[1])
    mu = lim.friction * lim.friction_use
    g, lbg, ubg, names = [], [], [], []

    def add(expr, lower, upper, name):
        expr = ca.vec(expr)
        g.append(expr)
        lbg.append(np.full(expr.shape[0], lower))
        ubg.append(np.full(expr.shape[0], upper))
        names.append((name, expr.shape[0]))

    add(ca.vertcat(*defects), 0.0, 0.0, "collocation")
    add(w[0] - w_plus, 0.0, 0.0, "start on the gait's orbit")
    add(span, 0.05, np.inf, "phase span")
    add(tau, -lim.torque_limit, lim.torque_limit, "torque limit")
    add(q1[1:, :] ** 2 * ca.repmat(w_row, 4, 1), 0.0, lim.joint_speed_limit**2, "joint speed limit")
    add(w_row, st.min_rate**2, np.inf, "phase rate")
    add(force[1, :], lim.min_normal_force, np.inf, "normal force")
    add(force[0, :] - mu * force[1, :], -np.inf, 0.0, "friction cone")
    add(-force[0, :] - mu * force[1, :], -np.inf, 0.0, "friction cone")
    add(foot[1, -1], 0.0, 0.0, "touchdown on the floor")
    add(foot[0, -1], st.min_stance, np.inf, "stance width")
    interior = s_points[1:-1].reshape(1, -1)
    profile = 4.0 * lim.clearance * interior * (1.0 - interior)
    add(foot[1, 1:-1] - profile, 0.0, np.inf, "swing foot clearance")
    add(q[[2, 4], :-1], 0.0, KNEE_LIMIT, "knee")
    add(q[0, :], -lim.max_pitch, lim.max_pitch, "torso pitch")
    add(pivot, 1e-2, np.inf, "regular zero dynamics")
    add(com[0] - feet[0, 0], st.com_margin, np.inf, "centre of mass ahead of the rear foot")
    add(r[0], -np.inf, -st.com_margin, "centre of mass behind the front foot")
    add(landing - st.energy_use * vault, -np.inf, 0.0, "landing energy")
    x = ca.vertcat(ca.vec(free), theta_minus, w)
    lbg_a, ubg_a = np.concatenate(lbg), np.concatenate(ubg)
    opts = {**IPOPT_COLD_OPTIONS, "print_time": False, "ipopt.max_iter": st.max_iter, "ipopt.tol": lim.tol}
    solver = ca.nlpsol("stop", "ipopt", {"x": x, "f": 1e-3 * effort, "g": ca.vertcat(*g)}, opts)
    w0 = np.interp(np.linspace(0.0, 1.0, n + 1), orbit["s_fine"], orbit["w_fine"])
    x0 = np.concatenate([np.ravel(np.asarray(gait.alpha)[:, 2:], order="F"), [gait.theta_minus],
                         np.maximum(w0, st.min_rate**2)])
    lbx = np.concatenate([np.full(16, -2.0), [-1.5], np.zeros(n + 1)])
    ubx = np.concatenate([np.full(16, 2.5), [np.inf], np.full(n + 1, np.inf)])
    print(f"optimising the stop step after {gait.name or gait.source!r}", file=stream, flush=True)
    t0 = time.perf_counter()
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg_a, ubg=ubg_a)
    elapsed = time.perf_counter() - t0
    stats = solver.stats()
    gv = np.array(sol["g"]).ravel()
    excess = np.maximum(lbg_a - gv, 0.0) + np.maximum(gv - ubg_a, 0.0)
    worst, start = {}, 0
    for name, size in names:
        worst[name] = max(worst.get(name, 0.0), float(excess[start: start + size].max()))
        start += size
    xs = np.array(sol["x"]).ravel()
    report = ca.Function("report", [x], [effort, alpha, landing, vault, foot[0, -1], com[0] - feet[0, 0]])
    cost, alpha_v, land_v, vault_v, stance_v, ahead_v = (np.array(v) for v in report(xs))
    status = str(stats.get("return_status", ""))
    # IPOPT can call a feasible, degenerate point infeasible (as for the gaits): judge by the violation.
    violation = float(excess.max())
    return {"alpha": alpha_v, "theta_plus": theta_plus, "theta_minus": float(xs[16]), "w_start": w_plus,
            "w": xs[17:].copy(), "cost": float(cost.item()), "status": status, "success": violation < 1e-6,
            "iterations": int(stats.get("iter_count", 0)), "solve_time_s": elapsed, "violation": violation,
            "violations": worst, "landing_energy_J": float(land_v.item()),
            "vault_energy_J": float(vault_v.item()),
            "stance_m": float(stance_v.item()), "com_ahead_of_rear_m": float(ahead_v.item()),
            "settings": st}


def stop_document(gait: Gait, result: dict[str, Any], model: WalkerModel | None = None,
                  gait_label: str = "", gait_speed: float | None = None) -> dict[str, Any]:
    """The stop step as a gait JSON (module doc): its one step from the gait's w⁺* (the orbit block),
    the standing pose it ends in (the floor model's q, the new stance foot = the front foot at the
    origin, relabelled: leg 0 the front leg), the landing's energies and the optimizer's record.
    ``gait_speed``: the gait's library speed (its file's target, m/s; default its orbit's)."""
    model = walker_model() if model is None else model
    alpha = np.asarray(result["alpha"], dtype=np.float64)
    orbit = exact_orbit(model, alpha, result["theta_plus"], result["theta_minus"], w_start=result["w_start"])
    if orbit["w_fine"] is None:
        raise RuntimeError("the stop step's phase rate reaches zero before its end")
    # The standing pose: the end pose relabelled, its hip placed over the new stance (front) foot.
    y_end = alpha[:, -1]
    y_stand = y_end[list(RELABEL_OUTPUTS)]
    pitch = float(result["theta_minus"] - y_end[0] - 0.5 * y_end[1])
    q_end = np.array(orbit["q"][-1], dtype=np.float64)
    step = float(orbit["length_m"])
    hip = q_end[:2] - np.array([step, 0.0])  # the front foot lands on the floor, z = 0
    standing_q = np.concatenate([hip, [pitch], y_stand])
    st = result["settings"]
    return {
        "format": "rabbit_gait/1",
        "name": f"RABBIT stop step after {gait.name or gait_label}",
        "transition": {
            "kind": "stop", "from": gait_label,
            "from_speed_mps": float(gait.speed if gait_speed is None else gait_speed),
            "standing_q": standing_q.tolist(),
            "standing_theta_p": pitch + float(y_stand[0] + 0.5 * y_stand[1]),
            "stance_m": result["stance_m"], "com_ahead_of_rear_m": result["com_ahead_of_rear_m"],
            "landing_energy_J": result["landing_energy_J"], "vault_energy_J": result["vault_energy_J"],
            "note": "hzd_orbit_full_dynamics is this one step from the gait's post-impact phase rate; "
                    "standing_q: the floor model's q after it, the front foot (leg 0) at the origin",
        },
        "target": {"speed_mps": 0.0, "slope_deg": 0.0},
        "slope_deg": 0.0,
        "optimizer": {
            "method": "Hermite-Simpson direct collocation of the hybrid zero dynamics of one non-periodic "
                      "step (biped_env.gaits.transition), CasADi + IPOPT (MUMPS)",
            "objective": "integral of sum tau^2 dt over the step (N^2 m^2 s)",
            "settings": {**dataclasses.asdict(st), "limits": dataclasses.asdict(st.limits)},
            "cost": result["cost"], "status": result["status"], "iterations": result["iterations"],
            "solve_time_s": result["solve_time_s"], "constraint_violation_max": result["violation"],
            "casadi": ca.__version__,
        },
        "bezier_phase": {
            "degree": 5, "rows": ["hip_st", "knee_st", "hip_sw", "knee_sw"],
            "phase_variable": "theta = pitch + hip_st + knee_st/2 = (theta1 + theta2)/2",
            "theta_plus": result["theta_plus"], "theta_minus": result["theta_minus"],
            "s": "s = (theta - theta_plus)/(theta_minus - theta_plus)",
            "formula": "y_i(s) = sum_k alpha[i][k] * C(5,k) s^k (1-s)^(5-k)",
            "alpha": alpha.tolist(),
        },
        "hzd_orbit_full_dynamics": {"note": ORBIT_NOTE + "; here one step from w_start, not periodic",
                                    **{k: orbit[k] for k in _ORBIT_KEYS}},
    }
