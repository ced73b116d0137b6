"""Foot placement by the angular-momentum LIP (ALIP): push recovery by stepping, around any
joint-level controller.

Every joint-level controller here tracks one fixed swing trajectory, so a push is absorbed through
the joints only. :class:`FootPlacement` wraps one of them (PD, AFC-CA, CT, SMC, DOB, ADRC, TDC) and
moves where the next foot lands. At every control step, from the observation alone:

1. **State** (encoders only, the stance foot as the pivot): the CoM of the five links from their
   kinematics (``biped_env/model/params.py`` through :class:`biped_env.model.dynamics.LinkDynamics`)
   and the angular momentum about the stance foot

       L = Σ_k m_k (z_k ẋ_k − x_k ż_k) + Σ_k I_k θ̇_k                      (kg·m²/s)

   with the link velocities from θ̇ (the stance-leg kinematics; the privileged ``base_velocity``
   is not read).
2. **Prediction** of L at the end of the step (Gong & Grizzle 2021, 2022). About a point foot
   L̇ = m·g·x_c holds exactly; the ALIP adds ẋ_c = L/(m·H), so L² − m²gH·x_c² is conserved, and
   the step ends when the CoM reaches the constraint's end pose x_c = x_end (the gait's phase is a
   stance-leg angle, not a time):

       L⁻ = √(L² + m²gH·(x_end² − x_c²))                                   (ALIP, phase-ended)

   Through the touchdown L about the *new* foot changes by m·D·ż_c⁻ (D the step length), with
   ż_c⁻ = ζ·L⁻ and ζ the orbit's ratio: L⁺ = L⁻·(1 + m·D·ζ).
3. **Step length** (one-step deadbeat): the next step starts with the CoM at x⁺ = x_end(D) − D
   behind its foot and ends at the nominal end x_end*, so its L⁻ reaches the gait's desired value
   L* when

       x⁺ = −√(x_end*² + (L⁺² − L*²)/(m²gH)),        D = x_end(D) − x⁺        (solved by iteration)

   The rule is referenced to the orbit: the command is D = D* + gain·(D_rule(state) − D_rule(orbit
   at the same phase)), shrunk by a dead band and clipped to [step_min, step_max] and the swing
   leg's reach, so that the ALIP's own bias along the orbit moves nothing.
4. **Swing constraint**: the swing hip and knee end values that put the foot at D (two-link
   inverse kinematics on the constraint's end pose) differ from the gait's by Δ = (Δh, Δk); the
   last three Bezier coefficients of those two outputs are shifted by Δ, i.e. the outputs become
   B(s) + b(s)·Δ with b(s) = Σ_{k=3..5} C(5,k)s^k(1−s)^{5−k} (b = b′ = b″ = 0 at s = 0, b = 1 and
   b′ = b″ = 0 at s = 1: the start of the step is untouched and the end lands at D). θ̄, θ̇̄, θ̈̄ are
   recomputed with the env's own formula R·f (:class:`biped_env.world.gait.VirtualConstraints`:
   the phase features f of the measured θ, θ̇ and the matrix R of the shifted coefficients, which
   is R + Δh·R_h + Δk·R_k since R is linear in them), and the inner controller gets the
   observation with that reference.

5. **Ground-reaction-aware saturation** (``normal_force``, ``friction``): a forward push makes the
   inner controller drive every joint to its torque limit against the torso's pitch; the floor's
   force on the point foot then leaves the friction cone and the foot slips and unloads, the pivot
   is lost and no step can help. With the stance foot as a pivot the floor's force is affine in the
   action (the published model: D(θ)θ̈ = T − h − G, T = A⁻ᵀ·S·u, F = m·(ẍ_c, g + z̈_c) − F_ext),
   so its one-step prediction, corrected by the residual of the last step against the measured
   ``ground_force``, tells whether the inner action keeps F_z ≥ normal_force·m·g and
   |F_x| ≤ friction·F_z; where not, the action is moved by the least torque-limit-weighted change
   onto those constraints (:meth:`FootPlacement._keep_loaded`).

With no correction (|D_rule − D_rule(orbit)| inside the dead band, the predicted floor force
inside its constraints) the observation is handed to the inner controller unchanged and its action
is applied as it is, so an undisturbed walk is the inner controller's, bit for bit.

The layer is not a plain registry kind (it needs an inner controller): ``controllers.WRAPPERS``
maps its name ``"fp"`` to it, and a benchmark builds ``FootPlacement.from_env(env, inner="afc")``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from biped_env.model.dynamics import LinkDynamics
from biped_env.model.plant import PlantConstants, plant_constants
from biped_env.world.gait import Gait, VirtualConstraints, theta_from_joint

__all__ = ["FootPlacement", "FootPlacementParams", "alip_state"]


@dataclasses.dataclass(frozen=True)
class FootPlacementParams:
    """Foot-placement parameters.

    Attributes:
      gain: fraction of the deadbeat step-length correction applied, in (0, 2] (1 = deadbeat), -.
      deadband: step-length corrections smaller than this are not made (and larger ones shrunk
        by it), m, ≥ 0: keeps the inner controller's own undisturbed gait untouched.
      step_min, step_max: the step-length limits, m (0 < step_min < step_max).
      knee_min: the least bend of the swing knee at touchdown (the leg's reach), rad, in [0, 1).
      freeze_phase: from this phase s on, the step-length target of the step is held (the swing
        cannot follow late changes), in (0, 1].
      settle_time: for this long after a touchdown (s, ≥ 0), and while the stance foot is off the
        floor, the target is held: the impact's double support and bounce break the pivot
        assumption of the momentum estimate.
      smoothing: time constant of a first-order low-pass on the step-length command (s, ≥ 0;
        0 = none): a sudden swing demand loads the stance hip (u = Aᵀ·T sums the swing axes'
        torques into it) and can lift the point foot in the middle of a push.
      height: the ALIP's H, m (> 0); None: the orbit's mean CoM height.
      momentum: the desired L at the end of a step, kg·m²/s (> 0); None: the gait's (the orbit's
        L about the stance foot just before touchdown).
      normal_force: the least normal force on the stance foot the inner controller's torques may
        leave, as a fraction of m·g (in [0, 1); 0 = off): the ground-reaction-aware saturation of
        the module doc (step 5).
      friction: the friction coefficient μ the saturation keeps |F_x| ≤ μ·F_z with (> 0; the
        designer's assumption; the walking floor's is 0.9), -.
    """

    gain: float = 1.0
    deadband: float = 0.02
    step_min: float = 0.15
    step_max: float = 0.55
    knee_min: float = 0.15
    freeze_phase: float = 0.9
    settle_time: float = 0.03
    smoothing: float = 0.05
    height: float | None = None
    momentum: float | None = None
    normal_force: float = 0.3
    friction: float = 0.6

    def __post_init__(self) -> None:
        def number(name: str, low: float, high: float, *, open_low: bool = True, optional: bool = False):
            value = getattr(self, name)
            if value is None and optional:
                return
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise ValueError(f"{name} must be a number, got {value!r}")
            value = float(value)
            ok = math.isfinite(value) and (value > low if open_low else value >= low) and value <= high
            if not ok:
                bracket = "(" if open_low else "["
                raise ValueError(f"{name} must be in {bracket}{low:g}, {high:g}], got {value!r}")
            object.__setattr__(self, name, value)

        number("gain", 0.0, 2.0)
        number("deadband", 0.0, 1.0, open_low=False)
        number("step_min", 0.0, 2.0)
        number("step_max", 0.0, 2.0)
        number("knee_min", 0.0, 0.999, open_low=False)
        number("freeze_phase", 0.0, 1.0)
        number("settle_time", 0.0, 1.0, open_low=False)
        number("smoothing", 0.0, 1.0, open_low=False)
        number("height", 0.0, 10.0, optional=True)
        number("momentum", 0.0, 1e4, optional=True)
        number("normal_force", 0.0, 0.999, open_low=False)
        number("friction", 0.0, 10.0)
        if self.step_min >= self.step_max:
            raise ValueError(f"step_min must be below step_max, got step_min={self.step_min!r}, "
                             f"step_max={self.step_max!r}")


def alip_state(dynamics: LinkDynamics, theta: np.ndarray, theta_dot: np.ndarray):
    """(L, x_c, z_c, ż_c) of link angles θ (rad) and rates θ̇ (rad/s), (N, 5) each: the angular
    momentum about the stance foot (kg·m²/s) and the CoM relative to it (m, m, m/s), with the
    stance foot as a fixed pivot. L = Σ m_k (z_k ẋ_k − x_k ż_k) + Σ I_k θ̇_k."""
    masses = dynamics.params.masses
    inertias = np.array([link.inertia for link in dynamics.params.links])
    pos = dynamics.com_positions(theta)  # (N, 5, 2): p_k = Σ_j R[k, j] (sin θ_j, cos θ_j)
    rate = np.stack([np.cos(theta) * theta_dot, -np.sin(theta) * theta_dot], axis=-1)
    vel = np.einsum("kj,...jc->...kc", dynamics.lever_arms, rate)  # ṗ_k = Σ_j R[k, j] (cos, −sin) θ̇_j
    moment = masses * (pos[..., 1] * vel[..., 0] - pos[..., 0] * vel[..., 1])
    momentum = moment.sum(axis=-1) + (inertias * theta_dot).sum(axis=-1)
    total = masses.sum()
    com = (masses[:, None] * pos).sum(axis=-2) / total
    com_dot_z = (masses * vel[..., 1]).sum(axis=-1) / total
    return momentum, com[..., 0], com[..., 1], com_dot_z


class FootPlacement:
    """An ALIP foot-placement layer around a joint-level controller (see the module doc).

    Build it with :meth:`from_env`; ``reset()`` at every ``env.reset``; ``action = fp(obs)``.
    Batch-native: observations (N, ...) give actions (N, 4); the parameters are shared.

    Attributes:
      inner: the wrapped controller.
      params: the :class:`FootPlacementParams`.
      gait: the gait whose swing constraint is modified.
      last: the last call's numbers, (N,) arrays: ``momentum`` L, ``com_x`` x_c, ``predicted`` L⁻
        (kg·m²/s, m), ``step_length`` D the step-length command (m), ``delta`` (N, 2) the shift
        (Δh, Δk) of the swing hip and knee end values (rad); with the saturation on,
        ``ground_force_predicted`` (N, 2) the predicted (F_x, F_z) of the action applied (N) and
        ``loaded`` whether the saturation moved it.
    """

    def __init__(self, plant: PlantConstants, gait: Gait, inner: Any,
                 params: FootPlacementParams | None = None) -> None:
        if not isinstance(plant, PlantConstants):
            raise TypeError(f"plant must be a PlantConstants, got {type(plant).__name__}")
        if not isinstance(gait, Gait):
            raise TypeError(f"gait must be a biped_env.world.gait.Gait, got {type(gait).__name__}")
        if not callable(inner):
            raise TypeError(f"inner must be a controller (callable on observations), "
                            f"got {type(inner).__name__}")
        params = FootPlacementParams() if params is None else params
        if not isinstance(params, FootPlacementParams):
            raise TypeError(f"params must be a FootPlacementParams, got {type(params).__name__}")
        self.plant, self.gait, self.inner, self.params = plant, gait, inner, params
        self.constraints = VirtualConstraints(gait)
        self.dynamics = LinkDynamics(plant.params, plant.gravity)
        links = plant.params.links
        self._l = [link.length for link in links]
        self._mass = float(plant.params.total_mass)
        # The reference's change per unit shift of the swing hip / knee end coefficients: R_h − R_0,
        # R_k − R_0 (15 × 23), from VirtualConstraints of unit coefficient arrays (R is linear in α).
        zero = np.zeros_like(gait.alpha)
        base = VirtualConstraints(dataclasses.replace(gait, alpha=zero)).reference_matrix
        shifts = []
        for output in (2, 3):  # hip_sw, knee_sw
            unit = zero.copy()
            unit[output, 3:6] = 1.0  # the last three coefficients: b(s) of the module doc
            shifts.append(VirtualConstraints(dataclasses.replace(gait, alpha=unit)).reference_matrix - base)
        self._shift = np.stack(shifts)  # (2, 15, 23)
        self._shift.flags.writeable = False
        # The constraint's end pose: θ_p = θ⁻, outputs B(1).
        y_end, _, _ = self.constraints.outputs_row(1.0)
        self._y_end = np.array(y_end)
        end = theta_from_joint(self._joint_from_outputs(gait.theta_minus, self._y_end))
        self._theta_end = end
        self._hip_end = self._l[0] * np.array([math.sin(end[0]), math.cos(end[0])]) + \
            self._l[1] * np.array([math.sin(end[1]), math.cos(end[1])])
        foot = self._hip_end - self._l[3] * np.array([math.sin(end[3]), math.cos(end[3])]) \
            - self._l[4] * np.array([math.sin(end[4]), math.cos(end[4])])
        self.nominal_step = float(foot[0])  # D* (m): the swing foot's x at the end pose
        self._foot_z = float(foot[1])  # its height relative to the stance foot (m)
        self._knee_sign = 1.0 if self._y_end[3] >= 0 else -1.0
        self._x_end_nominal = float(self._com_x_end(np.array([self.nominal_step]))[0])
        # x_end(D) tabulated on a 1 mm grid (the end pose depends on D alone), read by np.interp.
        self._step_grid = np.linspace(0.0, 1.0, 1001)
        self._x_end_table = self._com_x_end(self._step_grid)
        # The orbit: L and ż_c just before touchdown, the ALIP height, the desired momentum.
        theta = theta_from_joint(gait.orbit_q[:, 2:7])
        theta_dot = theta_from_joint(gait.orbit_dq[:, 2:7])
        orbit_l, orbit_x, orbit_z, orbit_zd = alip_state(self.dynamics, theta, theta_dot)
        self.height = float(orbit_z.mean()) if params.height is None else params.height
        self.desired_momentum = float(orbit_l[-1]) if params.momentum is None else params.momentum
        self._zeta = float(orbit_zd[-1] / orbit_l[-1])  # ż_c⁻ / L⁻ on the orbit, 1/(kg·m)
        self._k2 = self._mass**2 * plant.gravity * self.height  # m²gH (kg²·m³/s²... of L²/x²)
        # D_rule along the orbit, tabulated over its phase.
        orbit_s = self.constraints.phase(theta)
        rule, _ = self._deadbeat(orbit_l, orbit_x)
        order = np.argsort(orbit_s)
        self._orbit_s, self._orbit_rule = orbit_s[order], rule[order]
        # The swing leg's reach at the end pose (knee bent at least knee_min).
        l4, l5 = self._l[3], self._l[4]
        reach = math.sqrt(l4 * l4 + l5 * l5 + 2 * l4 * l5 * math.cos(params.knee_min))
        drop = self._hip_end[1] - self._foot_z
        farthest = float(self._hip_end[0] + math.sqrt(max(reach**2 - drop**2, 0.0)))  # m
        self.step_limit = (params.step_min, min(params.step_max, farthest))
        self._beta = -math.expm1(-plant.dt / params.smoothing) if params.smoothing > 0 else 1.0
        # The ground-reaction model (step 5): T = A⁻ᵀ·S·u for the action u, the motors' inertia, the
        # CoM's vertical moment weights w_j = Σ_k m_k R[k, j] (kg·m), the torque limits.
        torque_map = np.linalg.inv(plant.axis_from_joint).T  # T = A⁻ᵀ·u_joint
        self._torque_map = torque_map[:, list(plant.actuated_joints)].copy()  # (5, n_act)
        self._motor_inertia = np.asarray(plant.armature_inertia)
        self._weights = self.dynamics.gravity_moment / plant.gravity
        self._limit = np.asarray(plant.torque_limit, dtype=np.float64)
        self.reset()

    @classmethod
    def from_env(cls, env: object, inner: Any = "afc", *, gait: Gait | None = None,
                 inner_params: Mapping[str, Any] | None = None, **params: Any) -> FootPlacement:
        """Build the layer from an env (wrapped or not): its ``plant`` and ``gait`` (or ``gait=``).

        ``inner`` is a registry name (``controllers.REGISTRY``: built with ``from_env(env,
        **inner_params)``) or a controller already built; ``params`` are the fields of
        :class:`FootPlacementParams` (an unknown name raises TypeError)."""
        from controllers import controller_class

        plant = plant_constants(env)
        if gait is None:
            for candidate in (env, getattr(env, "unwrapped", None)):
                if isinstance(getattr(candidate, "gait", None), Gait):
                    gait = candidate.gait
                    break
            else:
                raise TypeError(f"{type(env).__name__} publishes no gait (env.gait); pass gait=")
        if isinstance(inner, str):
            inner = controller_class(inner).from_env(env, **dict(inner_params or {}))
        elif inner_params:
            raise TypeError("inner_params: only with inner given as a registry name")
        names = {field.name for field in dataclasses.fields(FootPlacementParams)}
        unknown = sorted(set(params) - names)
        if unknown:
            raise TypeError(f"FootPlacement: unrecognized parameters {unknown}; valid: {sorted(names)}")
        return cls(plant, gait, inner, FootPlacementParams(**params))

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Forget the step targets (of all members, or of those in ``mask``) and reset the inner
        controller (with ``mask`` where it takes one)."""
        if mask is None or getattr(self, "_stance", None) is None:
            self._stance = None  # (N,) stance leg at the last call
            self._target = None  # (N,) the step-length command held past freeze_phase, m
            self._applied = None  # (N, n_act) the last action, N·m (the ground-reaction estimate's)
            self.last: dict[str, np.ndarray] = {}
            if hasattr(self, "inner") and hasattr(self.inner, "reset"):
                self.inner.reset()
            return
        rows = np.asarray(mask, dtype=bool).reshape(-1)
        self._stance = np.where(rows, np.nan, self._stance)
        self._target = np.where(rows, self.nominal_step, self._target)
        if self._applied is not None:
            self._applied = np.where(rows[:, None], np.nan, self._applied)
        self.inner.reset(mask=mask)

    # ------------------------------------------------------------------ kinematics of the end pose
    @staticmethod
    def _joint_from_outputs(p: float, y: np.ndarray) -> np.ndarray:
        """(pitch, hip_st, knee_st, hip_sw, knee_sw) of the pose with phase angle p and outputs y
        (rad): θ1 = p + k_s/2, θ2 = p − k_s/2, θ3 = θ2 − h_s (gait.py's Φ)."""
        t2 = p - 0.5 * y[1]
        t3 = t2 - y[0]
        return np.array([t3, y[0], y[1], y[2], y[3]])

    def _swing_end(self, step: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """θ4, θ5 (rad, (N,)) of the swing leg with its foot at (D, z*) from the stance foot, the
        stance leg and torso at the end pose (two-link inverse kinematics)."""
        l4, l5 = self._l[3], self._l[4]
        wx = self._hip_end[0] - step  # foot → hip
        wz = self._hip_end[1] - self._foot_z
        rho2 = wx * wx + wz * wz
        cos_k = np.clip((rho2 - l4 * l4 - l5 * l5) / (2 * l4 * l5), -1.0, 1.0)  # ρ² = l4² + l5² + 2l4l5 cos k
        k = self._knee_sign * np.arccos(cos_k)
        phi = np.arctan2(wx, wz)  # w's angle from the vertical
        t4 = phi - np.arctan2(l5 * np.sin(k), l4 + l5 * np.cos(k))
        return t4, t4 + k

    def _com_x_end(self, step: np.ndarray) -> np.ndarray:
        """x_c (m) of the end pose with the swing foot at D."""
        t4, t5 = self._swing_end(step)
        theta = np.broadcast_to(self._theta_end, step.shape + (5,)).copy()
        theta[:, 3], theta[:, 4] = t4, t5
        pos = self.dynamics.com_positions(theta)
        masses = self.dynamics.params.masses
        return (masses * pos[..., 0]).sum(axis=-1) / masses.sum()

    # ------------------------------------------------------------------ the ALIP rule
    def predict(self, momentum: np.ndarray, com_x: np.ndarray) -> np.ndarray:
        """L⁻ (kg·m²/s): the ALIP's momentum about the stance foot when the CoM reaches the
        nominal end pose, L⁻ = √(L² + m²gH(x_end² − x_c²)); L where the CoM is past it, 0 where
        it will not get there."""
        x_end = self._x_end_nominal
        square = momentum * momentum + self._k2 * (x_end * x_end - com_x * com_x)
        ahead = np.sqrt(np.maximum(square, 0.0))
        return np.where(com_x >= x_end, momentum, np.where(momentum > 0, ahead, 0.0))

    def _deadbeat(self, momentum: np.ndarray, com_x: np.ndarray, iterations: int = 3):
        """D_rule (m): the step length whose next step ends with L⁻ = L* (module doc), and L⁻."""
        step = np.full(np.shape(momentum), self.nominal_step)
        x_end_next = self._x_end_nominal
        for _ in range(iterations):
            x_end = np.interp(step, self._step_grid, self._x_end_table)  # x_end(D), tabulated
            square = momentum * momentum + self._k2 * (x_end * x_end - com_x * com_x)
            before = np.where(com_x >= x_end, momentum, np.sqrt(np.maximum(square, 0.0)))  # L⁻
            after = before * (1.0 + self._mass * step * self._zeta)  # L⁺ = L⁻ + m·D·ż_c⁻
            start = x_end_next**2 + (after * after - self.desired_momentum**2) / self._k2  # x⁺²
            step = x_end + np.sqrt(np.maximum(start, 0.0))  # D = x_end(D) − x⁺, x⁺ ≤ 0
        return step, before

    # ------------------------------------------------------------------ the policy
    def __call__(self, obs: Mapping[str, Any]) -> np.ndarray:
        """The inner controller's action on ``obs`` with the swing constraint moved (module doc)."""
        theta = np.asarray(obs["theta"], dtype=np.float64)
        single = theta.ndim == 1
        theta = theta.reshape(-1, 5)
        theta_dot = np.asarray(obs["theta_dot"], dtype=np.float64).reshape(-1, 5)
        phase = np.asarray(obs["phase"], dtype=np.float64).reshape(-1)
        stance = np.asarray(obs["stance"], dtype=np.float64).reshape(-1)
        time_in_step = np.asarray(obs["time_in_step"], dtype=np.float64).reshape(-1)
        contact = np.asarray(obs["foot_contact"], dtype=np.float64).reshape(-1, 2)[:, 0]
        n = theta.shape[0]
        if self._stance is None or self._stance.shape != (n,):
            self._stance = np.full(n, np.nan)
            self._target = np.full(n, self.nominal_step)
            self._applied = np.full((n, len(self._limit)), np.nan)
        same_step = self._stance == stance
        p = self.params
        momentum, com_x, _, _ = alip_state(self.dynamics, theta, theta_dot)
        rule, predicted = self._deadbeat(momentum, com_x)
        error = rule - np.interp(phase, self._orbit_s, self._orbit_rule)
        error = np.sign(error) * np.maximum(np.abs(error) - p.deadband, 0.0)
        low, high = self.step_limit
        command = np.clip(self.nominal_step + p.gain * error, low, high)
        new_step = self._stance != stance
        target = np.where(new_step, self.nominal_step, self._target)  # a new step starts nominal
        hold = (phase >= p.freeze_phase) | (time_in_step < p.settle_time) | (contact == 0.0)
        command = target + np.where(hold, 0.0, self._beta * (command - target))  # low-pass (smoothing)
        self._stance, self._target = stance.copy(), command
        delta = np.zeros((n, 2))
        moved = command != self.nominal_step
        if moved.any():
            t4, t5 = self._swing_end(command[moved])
            t3 = self._theta_end[2]
            delta[moved, 0] = (t4 - t3) - self._y_end[2]  # hip_sw = θ4 − θ3
            delta[moved, 1] = (t5 - t4) - self._y_end[3]  # knee_sw = θ5 − θ4
        self.last = {"momentum": momentum, "com_x": com_x, "predicted": predicted,
                     "step_length": command, "delta": delta}
        # no correction: the inner controller's own observation
        action = self.inner(self._shifted(obs, theta, theta_dot, delta, single) if moved.any() else obs)
        if p.normal_force > 0.0:
            settled = same_step & (time_in_step >= p.settle_time) & (contact == 1.0)
            force = np.asarray(obs["ground_force"], dtype=np.float64).reshape(-1, 2)
            action = self._keep_loaded(theta, theta_dot, force, settled, action, single)
        return action

    def _keep_loaded(self, theta: np.ndarray, theta_dot: np.ndarray, force: np.ndarray,
                     settled: np.ndarray, action: np.ndarray, single: bool) -> np.ndarray:
        """The action with the stance foot's predicted floor force kept inside the friction cone
        and above the least normal force (step 5), N·m.

        With the stance foot as a pivot, D(θ)θ̈ = T − h − G and T = A⁻ᵀ·S·u, so the floor's force
        on the foot, F = m·(ẍ_c, g + z̈_c) − F_ext, is affine in u:

            F_x = Σ_j w_j(cos θ_j θ̈_j − sin θ_j θ̇_j²),  F_z = m·g − Σ_j w_j(sin θ_j θ̈_j + cos θ_j θ̇_j²)

        (w_j = Σ_k m_k R[k, j]): F = F₀ + G·u. The push (or any other unmodelled force) enters as
        the last step's residual e = F_measured − (F₀ + G·u_prev). The constraints
        F_z ≥ F_min and |F_x| ≤ μ·F_z are rows a·u ≤ b; each violated row is met by the least
        torque-limit-weighted change (u += (b − a·u)·W·a/(aᵀWa), W = diag(limit²) on the joints
        not at a limit), clipped to the limits, cycling over the rows (four passes)."""
        u = np.asarray(action, dtype=np.float64).reshape(-1, len(self._limit))
        d = self.dynamics.mass_matrix(theta) + self._motor_inertia
        rest = self.dynamics.coriolis(theta, theta_dot) + self.dynamics.gravity(theta)
        rhs = np.concatenate([-rest[..., None], np.broadcast_to(self._torque_map, d.shape[:-2]
                                                                 + self._torque_map.shape)], axis=-1)
        solved = np.linalg.solve(d, rhs)  # D⁻¹(−h − G), D⁻¹A⁻ᵀS
        w = self._weights
        sin, cos = np.sin(theta), np.cos(theta)
        free_x = (w * cos * solved[..., 0]).sum(-1) - (w * sin * theta_dot**2).sum(-1)  # N
        free_z = self._mass * self.plant.gravity - (w * sin * solved[..., 0]).sum(-1) \
            - (w * cos * theta_dot**2).sum(-1)
        gain_x = np.einsum("nj,nja->na", w * cos, solved[..., 1:])  # N/(N·m)
        gain_z = -np.einsum("nj,nja->na", w * sin, solved[..., 1:])
        previous = np.nan_to_num(self._applied)
        valid = settled & np.isfinite(self._applied).all(axis=-1)
        res_x = np.where(valid, force[:, 0] - free_x - (gain_x * previous).sum(-1), 0.0)  # e, N
        res_z = np.where(valid, force[:, 1] - free_z - (gain_z * previous).sum(-1), 0.0)
        base_x, base_z = free_x + res_x, free_z + res_z
        mu, floor = self.params.friction, self.params.normal_force * self._mass * self.plant.gravity
        # rows a·u ≤ b: −F_z ≤ −F_min;  F_x − μF_z ≤ 0;  −F_x − μF_z ≤ 0
        rows = [(-gain_z, base_z - floor), (gain_x - mu * gain_z, mu * base_z - base_x),
                (-gain_x - mu * gain_z, mu * base_z + base_x)]
        clipped = np.clip(u, -self._limit, self._limit)
        out = clipped.copy()
        violated = np.zeros(u.shape[0], dtype=bool)
        outside = valid & np.any([(a * clipped).sum(-1) > b for a, b in rows], axis=0)
        for _ in range(4 if outside.any() else 0):
            for a, b in rows:
                excess = (a * out).sum(-1) - b  # > 0: violated, N
                room = np.where(np.abs(out) >= self._limit, np.sign(out) * a > 0, True)  # can lower a·u
                weight = -np.where(room, self._limit**2, 0.0) * a
                norm = -(weight * a).sum(-1)
                hit = valid & (excess > 0) & (norm > 0)
                violated |= hit
                step = np.where(hit, excess / np.where(norm > 0, norm, 1.0), 0.0)
                out = np.clip(out + step[:, None] * weight, -self._limit, self._limit)
        final = np.where(violated[:, None], out, u)
        self._applied = np.clip(final, -self._limit, self._limit)
        self.last["ground_force_predicted"] = np.stack([base_x + (gain_x * self._applied).sum(-1),
                                                        base_z + (gain_z * self._applied).sum(-1)], -1)
        self.last["loaded"] = violated
        return final[0] if single else final

    def _shifted(self, obs: Mapping[str, Any], theta: np.ndarray, theta_dot: np.ndarray,
                 delta: np.ndarray, single: bool) -> dict[str, np.ndarray]:
        """``obs`` with θ̄, θ̇̄, θ̈̄ of the shifted constraint: + (Δh·R_h + Δk·R_k)·f (rad, rad/s, rad/s²)."""
        features = np.array([self.constraints.phase_features(float(a[0]), float(a[1]), float(b[0]),
                                                             float(b[1]))[1]
                             for a, b in zip(theta, theta_dot, strict=True)])  # (N, 23): the env's f
        matrix = delta[:, 0, None, None] * self._shift[0] + delta[:, 1, None, None] * self._shift[1]
        change = (matrix * features[:, None, :]).sum(axis=-1)  # (N, 15)
        out = dict(obs)
        for key, rows in (("theta_ref", slice(0, 5)), ("theta_dot_ref", slice(5, 10)),
                          ("theta_ddot_ref", slice(10, 15))):
            value = np.asarray(obs[key], dtype=np.float64).reshape(-1, 5) + change[:, rows]
            out[key] = value[0] if single else value
        return out

    def __repr__(self) -> str:
        return f"FootPlacement({self.inner!r}, {self.params})"
