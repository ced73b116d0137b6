"""The gait optimizer: one step of the RABBIT walker by direct collocation of its hybrid zero
dynamics, on CasADi + IPOPT (needs CasADi: ``pip install ".[gaits]"``).

**Decision variables** (17 + N + 1): the free Bezier coefficients α₂…α₅ of the four outputs
(rad), the phase angle θ⁻ at touchdown (rad) and w_k = θ̇_p² at the N + 1 collocation nodes
(rad²/s²), uniform in s. α₀, α₁ and θ⁺ follow from impact invariance (:mod:`biped_env.gaits.hzd`),
so every candidate is a hybrid-zero-dynamics gait of the full model (armature and Coriolis terms
included, :mod:`biped_env.gaits.model`).

**Dynamics**: Hermite–Simpson collocation of dw/ds = Δ·(2A + 2B·w), Δ = θ⁻ − θ⁺ (the zero
dynamics, linear in w), with the midpoint values w_m = (w_k + w_k+1)/2 + h/8·(f_k − f_k+1) and the
defects w_k+1 − w_k − h/6·(f_k + 4f_m + f_k+1) = 0 (h = 1/N).

**Constraints**, at every node and midpoint unless stated:

* periodicity through the impact: w₀ = δ²·w_N (the relabelling is built into α₀, α₁, θ⁺);
* the motors: |τ_j| ≤ torque limit, |q̇_j| = |q′_j|·θ̇ ≤ joint speed limit (four joints);
* contact: normal force F_n ≥ ``min_normal_force``, |F_t| ≤ μ·``friction_use``·F_n in the
  slope's frame (stance), and the same cone for the impact impulse; the old stance foot leaves
  the ground (normal velocity after the impact ≥ ``liftoff_speed``·θ̇⁻/(1 rad/s) … > 0);
* the swing foot above the terrain z = x·tan γ by the clearance profile 4·h_c·s(1 − s)
  (interior points), landing on it at s = 1 while moving down;
* knees not hyperextended (knee ≥ 0), the torso within ±``max_pitch``, θ̇_p² ≥ ``min_rate``²;
* the stability of the zero dynamics: λ = δ²·exp(∫₀¹ 2BΔ ds) ≤ ``max_eigenvalue``;
* the target: step length L (the swing foot's x at touchdown) over the step time
  T = ∫₀¹ Δ/θ̇ ds equals the requested speed.

**Objective**: energy per distance, J = ∫ Σ_j τ_j² dt / L (N²·m·s), by Simpson's rule.

The solution's exact orbit is then computed on a 20 × finer grid (:func:`exact_orbit`).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from typing import Any

import casadi as ca
import numpy as np

from biped_env.gaits.hzd import impact_function, node_function, parameter_function
from biped_env.gaits.model import WalkerModel, walker_model
from biped_env.gaits.settings import OptimizerSettings

__all__ = ["OptimizerSettings", "GaitSolution", "exact_orbit", "optimize_gait", "problem"]

# The floor model's knee stops, rad (biped_env/walking/model.py: 0 … 2.0), less a margin.
KNEE_LIMIT = 1.9
# IPOPT from a library seed (a warm start): a small, monotone barrier and the start point not
# pushed into the interior (measured: 47 iterations instead of 196 with the adaptive defaults).
IPOPT_OPTIONS = {"ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.linear_solver": "mumps",
                 "ipopt.mu_strategy": "monotone", "ipopt.mu_init": 1e-4, "ipopt.bound_push": 1e-8,
                 "ipopt.bound_frac": 1e-8, "ipopt.nlp_scaling_method": "none"}
# ... and, when that fails (a seed far from the target), IPOPT's own adaptive defaults.
IPOPT_COLD_OPTIONS = {"ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.linear_solver": "mumps",
                      "ipopt.mu_strategy": "adaptive"}


@dataclasses.dataclass
class GaitSolution:
    """The optimizer's result.

    Attributes:
      alpha: (4, 6) Bezier coefficients, rad. theta_plus, theta_minus: rad.
      w: (N + 1,) θ̇_p² at the nodes, rad²/s².
      cost: J = ∫Στ² dt / L at the solution (collocation), N²·m·s.
      step_length, step_duration, speed: of the collocated solution, m, s, m/s.
      status: IPOPT's return status; success: whether it converged.
      iterations: IPOPT iterations. solve_time: s (wall, IPOPT only); build_time: s.
      settings: the request. violations: the largest violation of each constraint group.
    """

    alpha: np.ndarray
    theta_plus: float
    theta_minus: float
    w: np.ndarray
    cost: float
    step_length: float
    step_duration: float
    speed: float
    status: str
    success: bool
    iterations: int
    solve_time: float
    build_time: float
    settings: OptimizerSettings
    violations: dict


class _Progress(ca.Callback):
    """IPOPT's iteration callback: one line every ``every`` iterations (objective, infeasibility)."""

    def __init__(self, nx: int, ng: int, every: int, stream) -> None:
        ca.Callback.__init__(self)
        self.nx, self.ng, self.every, self.stream = nx, ng, every, stream
        self.iteration = 0
        self.t0 = time.perf_counter()
        self.construct("progress", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name in ("f",):
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        if self.every and self.iteration % self.every == 0:
            print(f"  iteration {self.iteration:4d}  cost {1e3 * float(arg[1]):12.6g}  "
                  f"t = {time.perf_counter() - self.t0:6.1f} s", file=self.stream, flush=True)
        self.iteration += 1
        return [0]


class _Problem:
    """The NLP of the module doc for a model and settings (built once, solved from a seed)."""

    def __init__(self, model: WalkerModel, settings: OptimizerSettings) -> None:
        t0 = time.perf_counter()
        self.model, self.settings = model, settings
        n = settings.nodes
        self.n = n
        self.s_points = np.linspace(0.0, 1.0, 2 * n + 1)  # nodes (even) and midpoints (odd)
        node = node_function(model)
        self.node, self.impact, self.alpha_of = node, impact_function(model), parameter_function(model)
        free = ca.SX.sym("free", 4, 4)
        theta_minus = ca.SX.sym("theta_minus")
        w = ca.SX.sym("w", n + 1)
        alpha, theta_plus = self.alpha_of(free, theta_minus)
        span = theta_minus - theta_plus
        npts = 2 * n + 1
        out = node.map(npts)(self.s_points.reshape(1, -1), alpha, theta_plus, theta_minus)
        q, dq_dtheta, a, b, tau_a, tau_b, force_a, force_b, foot, foot_ds, pivot = out
        h = 1.0 / n
        f_node = [span * (2 * a[2 * k] + 2 * b[2 * k] * w[k]) for k in range(n + 1)]
        w_all, defects = [], []
        for k in range(n):
            w_mid = 0.5 * (w[k] + w[k + 1]) + h / 8.0 * (f_node[k] - f_node[k + 1])
            f_mid = span * (2 * a[2 * k + 1] + 2 * b[2 * k + 1] * w_mid)
            defects.append(w[k + 1] - w[k] - h / 6.0 * (f_node[k] + 4 * f_mid + f_node[k + 1]))
            w_all += [w[k], w_mid]
        w_all.append(w[n])
        w_row = ca.horzcat(*w_all)  # (1, 2N + 1)
        rate = ca.sqrt(w_row)
        simpson = np.ones(npts)  # Simpson on each interval: h/6·(f_k + 4f_m + f_k+1)
        simpson[1:-1:2], simpson[2:-1:2] = 4.0, 2.0
        simpson = (simpson * h / 6.0).reshape(1, -1)
        duration = span * ca.sum2(simpson * (1.0 / rate))
        tau = tau_a + tau_b * ca.repmat(w_row, 4, 1)  # (4, npts)
        effort = span * ca.sum2(simpson * (ca.sum1(tau**2) / rate))
        force = force_a + force_b * ca.repmat(w_row, 2, 1)
        imp = self.impact(alpha, theta_plus, theta_minus)
        imp = dict(zip(self.impact.name_out(), imp, strict=True))
        gamma = settings.slope
        tangent = np.array([math.cos(gamma), math.sin(gamma)])
        normal = np.array([-math.sin(gamma), math.cos(gamma)])
        step_length = imp["step"][0]
        self.duration, self.step_length_expr = duration, step_length
        mu = settings.friction * settings.friction_use
        g, lbg, ubg = [], [], []
        self.groups: list[tuple[str, int]] = []

        def add(expr, lower, upper, name=""):
            expr = ca.vec(expr)
            self.groups.append((name, expr.shape[0]))
            g.append(expr)
            lbg.append(np.full(expr.shape[0], lower))
            ubg.append(np.full(expr.shape[0], upper))

        add(ca.vertcat(*defects), 0.0, 0.0, name='collocation')
        add(w[0] - imp["delta"] ** 2 * w[n], 0.0, 0.0, name="periodicity")  # through the impact
        add(step_length - settings.speed * duration, 0.0, 0.0, name='speed')  # L = v·T
        add(imp["step"][1] - math.tan(gamma) * imp["step"][0], 0.0, 0.0, name="touchdown on the terrain")
        add(span, 0.05, np.inf, name='phase span')
        add(tau, -settings.torque_limit, settings.torque_limit, name='torque limit')
        speed_sq = dq_dtheta[1:, :] ** 2 * ca.repmat(w_row, 4, 1)  # q̇_j² = q′_j²·θ̇²
        add(speed_sq, 0.0, settings.joint_speed_limit**2, name="joint speed limit")
        add(w_row, settings.min_rate**2, np.inf, name='phase rate')
        f_t = tangent[0] * force[0, :] + tangent[1] * force[1, :]
        f_n = normal[0] * force[0, :] + normal[1] * force[1, :]
        add(f_n, settings.min_normal_force, np.inf, name='normal force')
        add(f_t - mu * f_n, -np.inf, 0.0, name='friction cone')
        add(-f_t - mu * f_n, -np.inf, 0.0, name='friction cone')
        i_t = tangent[0] * imp["impulse"][0] + tangent[1] * imp["impulse"][1]
        i_n = normal[0] * imp["impulse"][0] + normal[1] * imp["impulse"][1]
        add(i_n, 1e-3, np.inf, name='impact impulse')
        add(ca.vertcat(i_t - mu * i_n, -i_t - mu * i_n), -np.inf, 0.0, name='impact friction cone')
        liftoff = normal[0] * imp["liftoff"][0] + normal[1] * imp["liftoff"][1]
        add(liftoff, settings.liftoff_speed, np.inf, name="liftoff")
        landing = normal[0] * imp["foot_rate"][0] + normal[1] * imp["foot_rate"][1]
        add(landing, -np.inf, -0.01, name="swing foot lands moving down")
        interior = self.s_points[1:-1].reshape(1, -1)
        gap = foot[1, 1:-1] - math.tan(gamma) * foot[0, 1:-1]
        profile = 4.0 * settings.clearance * interior * (1.0 - interior)
        add(gap - profile, 0.0, np.inf, name="swing foot clearance")
        # Knees and torso; not at s = 1, where impact invariance makes them the s = 0 values again
        # (a repeated constraint is degenerate for IPOPT).
        add(q[[2, 4], :-1], 0.0, KNEE_LIMIT, name="knee")
        add(q[0, :-1], -settings.max_pitch, settings.max_pitch, name="torso pitch")
        add(pivot, 1e-2, np.inf, name='regular zero dynamics')  # (M q′)₀ > 0 (the seeds' sign)
        # Stability of the zero dynamics: log λ = 2 log δ + ∫ 2BΔ ds ≤ log λ_max.
        log_lambda = 2 * ca.log(ca.fabs(imp["delta"])) + span * ca.sum2(simpson * 2 * b)
        add(log_lambda, -np.inf, math.log(settings.max_eigenvalue), name='Poincaré eigenvalue')
        self.x = ca.vertcat(ca.vec(free), theta_minus, w)
        self.g = ca.vertcat(*g)
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.cost = effort / step_length
        self.cost_scale = 1e-3  # IPOPT sees J/1000: J is O(10³) N²·m·s
        self.aux = ca.Function("aux", [self.x], [self.cost, step_length, duration, alpha, theta_plus,
                                                 log_lambda])
        self.nx = self.x.shape[0]
        self.build_time = time.perf_counter() - t0

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lbx = np.full(self.nx, -np.inf)
        ubx = np.full(self.nx, np.inf)
        lbx[16:] = -1.5  # θ⁻ and w: w ≥ 0 enforced by the rate bound
        ubx[16:] = np.inf
        lbx[:16], ubx[:16] = -2.0, 2.5  # joint angles, rad
        return lbx, ubx

    def solve(self, x0: np.ndarray, stream=sys.stderr, options: dict | None = None) -> dict[str, Any]:
        st = self.settings
        progress = _Progress(self.nx, self.g.shape[0], st.print_every, stream)
        opts = {"print_time": False, "iteration_callback": progress, **(options or IPOPT_OPTIONS),
                "ipopt.tol": st.tol, "ipopt.max_iter": st.max_iter}
        nlp = {"x": self.x, "f": self.cost * self.cost_scale, "g": self.g}
        solver = ca.nlpsol("gait", "ipopt", nlp, opts)
        lbx, ubx = self.bounds()
        t0 = time.perf_counter()
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=self.lbg, ubg=self.ubg)
        elapsed = time.perf_counter() - t0
        stats = solver.stats()
        g = np.array(sol["g"]).ravel()
        excess = np.maximum(self.lbg - g, 0.0) + np.maximum(g - self.ubg, 0.0)
        worst, start = {}, 0
        for name, size in self.groups:
            worst[name] = max(worst.get(name, 0.0), float(excess[start: start + size].max()))
            start += size
        return {"x": np.array(sol["x"]).ravel(), "stats": stats, "solve_time": elapsed, "violations": worst,
                "iterations": int(stats.get("iter_count", progress.iteration)),
                "violation": float(excess.max())}


def problem(settings: OptimizerSettings, model: WalkerModel | None = None) -> _Problem:
    """The NLP for ``settings`` (the model built from the RABBIT parameters unless given)."""
    return _Problem(walker_model() if model is None else model, settings)


def seed_vector(prob: _Problem, alpha: np.ndarray, theta_minus: float) -> np.ndarray:
    """A start point from a gait's α and θ⁻: w from the exact orbit of those constraints (or, if
    they have none, a constant 1.5 rad²/s²)."""
    alpha = np.asarray(alpha, dtype=np.float64)
    orbit = exact_orbit(prob.model, alpha, float(prob.alpha_of(alpha[:, 2:], theta_minus)[1]), theta_minus,
                        node=prob.node, impact=prob.impact, samples=None)
    s_nodes = np.linspace(0.0, 1.0, prob.n + 1)
    w = np.interp(s_nodes, orbit["s_fine"], orbit["w_fine"]) if orbit["w_fine"] is not None \
        else np.full(prob.n + 1, 1.5)
    return np.concatenate([np.ravel(alpha[:, 2:], order="F"), [theta_minus], np.maximum(w, 0.1)])


def _converged(res: dict[str, Any]) -> bool:
    status = res["stats"].get("return_status", "")
    return status in ("Solve_Succeeded", "Solved_To_Acceptable_Level") and res["violation"] < 1e-6


def optimize_gait(settings: OptimizerSettings, seed_alpha: np.ndarray, seed_theta_minus: float,
                  model: WalkerModel | None = None, stream=sys.stderr,
                  prob: _Problem | None = None) -> GaitSolution:
    """Solve the NLP from a seed gait's (α, θ⁻); return the solution (success or not)."""
    prob = problem(settings, model) if prob is None else prob
    x0 = seed_vector(prob, seed_alpha, seed_theta_minus)
    elapsed, iterations = 0.0, 0
    # From the seed with the warm-start options, then IPOPT's defaults; then both again from where
    # the last attempt stopped (IPOPT can call a feasible, degenerate point infeasible).
    start = x0
    attempts = (IPOPT_OPTIONS, IPOPT_COLD_OPTIONS, IPOPT_OPTIONS, IPOPT_COLD_OPTIONS)
    for attempt, options in enumerate(attempts):
        res = prob.solve(start, stream=stream, options=options)
        elapsed += res["solve_time"]
        iterations += res["iterations"]
        if _converged(res) or attempt == len(attempts) - 1:
            break
        print(f"  IPOPT: {res['stats'].get('return_status')}; again "
              f"{'from the seed' if attempt == 0 else 'from where it stopped'}", file=stream)
        if attempt >= 1 and res["violation"] < 1e-3:
            start = res["x"]
    res["solve_time"], res["iterations"] = elapsed, iterations
    x = res["x"]
    cost, length, duration, alpha, theta_plus, _ = (np.array(v) for v in prob.aux(x))
    cost, length, duration, theta_plus = (float(v.item()) for v in (cost, length, duration, theta_plus))
    status = str(res["stats"].get("return_status", ""))
    success = _converged(res)
    return GaitSolution(alpha=np.array(alpha), theta_plus=theta_plus, theta_minus=float(x[16]),
                        w=x[17:].copy(), cost=cost, step_length=length,
                        step_duration=duration, speed=float(length / duration), status=status,
                        success=success, iterations=res["iterations"], solve_time=res["solve_time"],
                        build_time=prob.build_time, settings=settings, violations=res["violations"])


def exact_orbit(model: WalkerModel, alpha: np.ndarray, theta_plus: float, theta_minus: float, *,
                node: ca.Function | None = None, impact: ca.Function | None = None,
                fine: int = 2000, samples: int | None = 41, slope: float = 0.0,
                w_start: float | None = None) -> dict[str, Any]:
    """The periodic orbit of the constraints (α, θ⁺, θ⁻) under the full dynamics, by integrating
    the zero dynamics dw/ds = Δ(2A + 2Bw) with RK4 on ``fine`` steps in s (the hzd_orbit block of
    the gait data is computed this way):

        w⁻ = Φ·w⁺ + K (linear),  w⁺ = δ²·w⁻  ⇒  w⁻* = K/(1 − δ²Φ),  λ = δ²Φ (Poincaré eigenvalue,
        the same for θ̇⁻ as for w⁻),

    then the orbit sampled at ``samples`` uniform times: t, θ_p, q and q̇, q̈ in the floor model's
    coordinates (stance foot at the origin), τ (N·m), the ground force (N), and the impulse (N·s).
    ``w_fine`` is None when there is no orbit (λ ≥ 1 or w ≤ 0 somewhere).

    ``w_start`` (rad²/s²): instead of the fixed point, the one step that starts with w⁺ = w_start
    (a non-periodic transition step, :mod:`biped_env.gaits.transition`); λ is still reported."""
    node = node_function(model) if node is None else node
    impact = impact_function(model) if impact is None else impact
    alpha = np.asarray(alpha, dtype=np.float64)
    s_half = np.linspace(0.0, 1.0, 2 * fine + 1)
    out = node.map(s_half.size)(s_half.reshape(1, -1), alpha, theta_plus, theta_minus)
    q, q1, a, b, tau_a, tau_b, force_a, force_b, foot, _, _ = (np.array(v) for v in out)
    a, b = a.ravel(), b.ravel()
    span = theta_minus - theta_plus
    h = 1.0 / fine

    def rk4(w0: float, homogeneous: bool) -> np.ndarray:
        ws = np.empty(fine + 1)
        ws[0] = w0
        aa = 0.0 * a if homogeneous else a
        for k in range(fine):
            i = 2 * k

            def f(j, w, aa=aa):
                return span * (2 * aa[j] + 2 * b[j] * w)

            w = ws[k]
            k1 = f(i, w)
            k2 = f(i + 1, w + 0.5 * h * k1)
            k3 = f(i + 1, w + 0.5 * h * k2)
            k4 = f(i + 2, w + h * k3)
            ws[k + 1] = w + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return ws

    values = impact(alpha, theta_plus, theta_minus)
    imp = dict(zip(impact.name_out(), (np.array(v) for v in values), strict=True))
    delta = float(imp["delta"].item())
    phi = rk4(1.0, True)[-1]
    k_const = rk4(0.0, False)[-1]
    eigen = delta**2 * phi
    result: dict[str, Any] = {"poincare_slope": float(eigen), "delta": delta, "w_fine": None,
                              "s_fine": np.linspace(0.0, 1.0, fine + 1)}
    if w_start is None and (eigen >= 1.0 or not math.isfinite(eigen)):
        return result
    if w_start is None:
        w_minus = k_const / (1.0 - eigen)
        w_plus = delta**2 * w_minus
    else:
        w_plus = float(w_start)
        w_minus = phi * w_plus + k_const  # w⁻ = Φ·w⁺ + K
    ws = rk4(w_plus, False)
    if ws.min() <= 0:
        return result
    result["w_fine"] = ws
    rate = np.sqrt(ws)
    # t(s) = ∫ Δ/θ̇ ds: Simpson on each interval with the RK4 midpoint from the cubic through the ends.
    q_n, q1_n = q[:, ::2], q1[:, ::2]
    inv = span / rate
    t = np.concatenate([[0.0], np.cumsum(0.5 * h * (inv[1:] + inv[:-1]))])
    result.update({"duration_s": float(t[-1]), "length_m": float(imp["step"].ravel()[0]),
                   "dtheta_plus": float(math.sqrt(w_plus)), "dtheta_minus": float(math.sqrt(w_minus))})
    result["speed_mps"] = result["length_m"] / result["duration_s"]
    if samples is None:
        return result
    a_n, b_n = a[::2], b[::2]
    theta_ddot = a_n + b_n * ws
    tau = tau_a[:, ::2] + tau_b[:, ::2] * ws
    force = force_a[:, ::2] + force_b[:, ::2] * ws
    ts = np.linspace(0.0, t[-1], samples)
    s_of_t = np.interp(ts, t, np.linspace(0.0, 1.0, fine + 1))

    def at(values: np.ndarray) -> np.ndarray:
        return np.array([np.interp(s_of_t, result["s_fine"], row) for row in np.atleast_2d(values)]).T

    q5 = at(q_n)
    q1_t = at(q1_n)
    rate_t = at(rate)[:, 0]
    dq5 = q1_t * rate_t[:, None]
    # q̈ = q′θ̈ + q″θ̇²: q″ by differencing q′ on the fine grid (in θ_p).
    q2_n = np.gradient(q1_n, span * h, axis=1)
    ddq5 = q1_t * at(theta_ddot) + at(q2_n) * (rate_t**2)[:, None]
    q7, dq7, ddq7 = [], [], []
    for k in range(samples):
        qa, va = (np.array(v).ravel() for v in model.pinned.floating(q5[k], dq5[k]))
        q7.append(qa)
        dq7.append(va)
    # The hip's acceleration from the pinned kinematics: d/dt of q̇₇ (x, z) by the chain rule.
    eps = 1e-6
    for k in range(samples):
        qp = q5[k] + eps * dq5[k]
        vp = np.array(model.pinned.floating(qp, dq5[k] + eps * ddq5[k])[1]).ravel()
        acc = (vp - dq7[k]) / eps
        acc[2:] = ddq5[k]
        ddq7.append(acc)
    impulse = np.array(imp["impulse"]).ravel() * result["dtheta_minus"]
    result.update({
        "t": ts.tolist(), "theta": (q5[:, 0] + q5[:, 1] + 0.5 * q5[:, 2]).tolist(),
        "q": np.array(q7).tolist(), "dq": np.array(dq7).tolist(), "ddq": np.array(ddq7).tolist(),
        "tau": at(tau).tolist(), "grf": at(force).tolist(), "impulse_Ns": impulse.tolist(),
        "swing_foot_z_at_theta_minus_m": float(foot[1, -1] - math.tan(slope) * foot[0, -1]),
        "swing_foot_min_gap_m": float(np.min(foot[1, 1:-1] - math.tan(slope) * foot[0, 1:-1])),
        "peak_abs_tau_Nm": np.abs(tau).max(axis=1).tolist(),
        "peak_abs_joint_speed_radps": (np.abs(q1_n[1:]) * rate).max(axis=1).tolist(),
        "rms_tau_Nm": np.sqrt(np.sum(0.5 * h * span * (tau[:, 1:] ** 2 / rate[1:] + tau[:, :-1] ** 2
                                                         / rate[:-1]), axis=1) / t[-1]).tolist(),
        "effort_N2m2s": float(np.sum(0.5 * h * span * (np.sum(tau[:, 1:] ** 2, 0) / rate[1:]
                                                       + np.sum(tau[:, :-1] ** 2, 0) / rate[:-1]))),
    })
    tangent = np.array([math.cos(slope), math.sin(slope)])
    normal = np.array([-math.sin(slope), math.cos(slope)])
    f_t, f_n = tangent @ force, normal @ force
    result["max_friction_ratio"] = float(np.max(np.abs(f_t) / f_n))
    result["min_normal_force_N"] = float(np.min(f_n))
    result["impulse_friction_ratio"] = float(abs(tangent @ impulse) / (normal @ impulse))
    result["cost_J_per_m"] = result["effort_N2m2s"] / result["length_m"]
    # Mechanical cost of transport ∫Σ|τ_j q̇_j| dt / (m g L) over the step.
    power = np.sum(np.abs(tau * q1_n[1:] * rate), axis=0)
    work = float(np.sum(0.5 * h * span * (power[1:] / rate[1:] + power[:-1] / rate[:-1])))
    result["cost_of_transport"] = work / (model.total_mass * model.gravity * result["length_m"])
    return result


ORBIT_NOTE = ("exact periodic orbit of the hybrid zero dynamics of bezier_phase under the full "
              "single-support dynamics (Coriolis + armature), stance foot pinned at (0, 0): the zero "
              "dynamics integrated by RK4 on 2000 phase steps, its fixed point solved in closed form "
              "(biped_env.gaits.optimize.exact_orbit)")
_ORBIT_KEYS = ("duration_s", "length_m", "speed_mps", "dtheta_plus", "dtheta_minus", "poincare_slope",
               "swing_foot_z_at_theta_minus_m", "t", "theta", "q", "dq", "ddq", "tau", "grf", "impulse_Ns")
_EXTRA_KEYS = ("cost_J_per_m", "effort_N2m2s", "cost_of_transport", "peak_abs_tau_Nm", "rms_tau_Nm",
               "peak_abs_joint_speed_radps", "max_friction_ratio", "impulse_friction_ratio",
               "min_normal_force_N", "swing_foot_min_gap_m")


def gait_name(speed: float, slope_deg: float) -> str:
    """The library's file stem for a target: ``gait_v0.75_s+0.0``."""
    return f"gait_v{speed:.2f}_s{slope_deg:+.1f}"


def gait_document(solution: GaitSolution, orbit: dict[str, Any], seed: str, model: WalkerModel) -> dict:
    """The gait JSON (the shipped file's format, plus ``target`` and ``optimizer``)."""
    st = solution.settings
    casadi_version = ca.__version__
    return {
        "format": "rabbit_gait/1",
        "name": f"RABBIT 5-link walking gait, {st.speed:g} m/s, slope {st.slope_deg:+g} deg, one step "
                f"(biped_env.gaits)",
        "target": {"speed_mps": st.speed, "slope_deg": st.slope_deg},
        "slope_deg": st.slope_deg,
        "model": {"params": "biped_env.model.params.RABBIT (legs from links 4 and 5, as the floor model)",
                  "armature_kgm2": model.armature.tolist(), "coriolis": True,
                  "total_mass_kg": model.total_mass, "g": model.gravity},
        "conventions": "as assets/rabbit_gait_0p75.json: q = [x, z, pitch, hip_st, knee_st, hip_sw, "
                       "knee_sw] (hip position, stance foot at the origin), tau on the four joints (N·m), "
                       "grf = force of the ground on the stance foot, world frame (N); slope: ground "
                       "z = x·tan(slope)",
        "optimizer": {
            "method": "Hermite-Simpson direct collocation of the hybrid zero dynamics (w = dtheta_p^2 "
                      "over the phase), Bezier degree 5, impact-invariant alpha0/alpha1/theta_plus, "
                      "CasADi + IPOPT (MUMPS), exact Hessian",
            "objective": "integral of sum tau^2 dt / step length (N^2 m s)",
            "settings": dataclasses.asdict(st),
            "cost": solution.cost,
            "status": solution.status,
            "iterations": solution.iterations,
            "solve_time_s": solution.solve_time,
            "build_time_s": solution.build_time,
            "seed": seed,
            "constraint_violation_max": max(solution.violations.values()) if solution.violations else None,
            "casadi": casadi_version,
            "collocated": {"step_length_m": solution.step_length, "step_duration_s": solution.step_duration,
                           "speed_mps": solution.speed},
        },
        "bezier_phase": {
            "degree": 5, "rows": ["hip_st", "knee_st", "hip_sw", "knee_sw"],
            "phase_variable": "theta = pitch + hip_st + knee_st/2 = (theta1 + theta2)/2",
            "theta_plus": solution.theta_plus, "theta_minus": solution.theta_minus,
            "s": "s = (theta - theta_plus)/(theta_minus - theta_plus)",
            "formula": "y_i(s) = sum_k alpha[i][k] * C(5,k) s^k (1-s)^(5-k)",
            "alpha": solution.alpha.tolist(),
        },
        "hzd_orbit_full_dynamics": {"note": ORBIT_NOTE, **{k: orbit[k] for k in _ORBIT_KEYS},
                                    **{k: orbit[k] for k in _EXTRA_KEYS}},
    }
