"""Active Force Control with Crude Approximation (AFC-CA), eq. (7)–(10), Figure 2 (section 3.2)."""

from __future__ import annotations

import dataclasses
import functools
import operator
from collections.abc import Mapping
from typing import Any

import numpy as np

from biped_env import accel
from controllers import kernels
from controllers.base import (
    DEFAULT_BANDWIDTH,
    OUTER_LOOP_KEYS,
    Controller,
    Gain,
    ImpactHold,
    OuterLoopParams,
    as_gain,
    column,
    time_constant_factor,
)

__all__ = ["AFCCAController", "AFCCAParams", "DEFAULT_K_IN", "DEFAULT_FILTER_TAU", "DEFAULT_IMPACT_HOLD"]

# Filter constant (s) chosen from our own measurements (benchmarks/paper/experiment.py, "filter study" in
# results/REPORT.md; benchmarks/README.md): every τ from 0 to 20 ms reaches the same best ATE at its
# own optimum K_in, which always sits just below the loop's stability edge; the filter moves that
# edge. Without a filter the loop (exact sensors, one sample of delay) falls into a torque-limit
# cycle above K_in ≈ 0.15–0.19, with 10 ms above ≈ 1.13. 20 ms is the shortest constant that keeps
# the loop stable for every K_in in [1, 1.5] (IN = diag(H) with a gain margin of 1.5), at the cost
# of a ≈ 15 % larger error peak after each pulse than 10 ms.
DEFAULT_FILTER_TAU = 0.020  # s
DEFAULT_K_IN = 1.0  # the paper's starting value (section 3.2.1, step 3); the benchmark tunes it
# Walking (docs/walking.md): the impact's accelerations corrupt Q' for a few ms after each touchdown;
# holding the estimate this long (s) avoids torque spikes of 150–450 N·m and foot slips.
DEFAULT_IMPACT_HOLD = 0.020
_ESTIMATE_KEYS = ("theta_ddot_meas", "current")
# What the compiled law reads, in afc_step's order.
_KERNEL_KEYS = OUTER_LOOP_KEYS + _ESTIMATE_KEYS


@dataclasses.dataclass(frozen=True)
class AFCCAParams(OuterLoopParams):
    """AFC-CA parameters.

    Attributes:
      k_in: K_in, the "coefficient of the estimated inertia matrix" (eq. 10), > 0; a number or
        an array (N,) for a batch of configurations.
      filter_tau: time constant (s) of the first-order low-pass on the disturbance estimate Q'
        (what any real sensor chain has; docs/model.md); None = no filter (the bare loop). A number,
        None, or an array (N,).
      impact_hold: walking env only: for this long (s) after a touchdown the estimate Q̂ is held
        at its value before the touchdown (relabelled to the new stance leg,
        :data:`controllers.base.RELABEL`); 0 = no hold. Unused in the pinned env.
      bandwidth, kp, kd: the PD outer loop of eq. (2)–(4), λ = 30/s by default.
    """

    k_in: Gain = DEFAULT_K_IN
    filter_tau: Gain | None = DEFAULT_FILTER_TAU
    impact_hold: float = DEFAULT_IMPACT_HOLD
    bandwidth: Gain = DEFAULT_BANDWIDTH
    kp: Gain | None = None
    kd: Gain | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "k_in", as_gain("k_in", self.k_in))
        if self.filter_tau is not None:
            object.__setattr__(self, "filter_tau", as_gain("filter_tau", self.filter_tau))
        hold = as_gain("impact_hold", self.impact_hold, allow_zero=True)
        if isinstance(hold, np.ndarray):
            raise ValueError(f"impact_hold must be a single number (s), got {self.impact_hold!r}")
        object.__setattr__(self, "impact_hold", hold)


class AFCCAController(Controller):
    r"""AFC-CA on the paper's five axes; the lines of ``__call__`` map to the paper as follows.

    Figure 2 has an outer PD loop that produces the required acceleration θ̈_ref (our ``a``) and an
    inner AFC loop that measures the armature current I_t and the acceleration θ̈ and feeds the
    disturbance estimate Q' back as a compensating current I_a. On axis torques (N·m):

    ==========================================  ===================================================
    line                                         paper
    ==========================================  ===================================================
    IN = K_in · diag(H)                          eq. (10), crude approximation (``plant.inertia_diag``)
    a = θ̈̄ + Kd(θ̇̄ − θ̇) + Kp(θ̄ − θ)              eq. (2)–(4), Fig. 2 "PD controller" → θ̈_ref
    u' = Km · I_t'   (per joint, measured)        eq. (9), Fig. 2 current sensor → T_q (joint side)
    T' = A⁻ᵀ · u'                                 eq. (9) on the axes: T_q = measured axis torque
    Q' = IN · θ̈' − T'                             eq. (7)–(8), Fig. 2 accelerometer × IN − T_q
    Q̂ ← Q̂ + β (Q' − Q̂),  β = 1 − e^(−Δt/τ)     optional first-order filter (docs/model.md), τ=filter_tau
    T_c = IN · a                                  Fig. 2: θ̈_ref through IN → command torque (I_c = T_c/Km)
    T = T_c − Q̂                                   Fig. 2 summing junction: I_t = I_c + I_a, I_a = −Q̂/Km
    u = Aᵀ · T                                    joint torques = the env action (N·m)
    ==========================================  ===================================================

    The sign follows eq. (6): T + Q = I θ̈, so Q = I θ̈ − T and the command that makes θ̈ = a is
    T = I a − Q. θ̈' (``obs["theta_ddot_meas"]``, from the accelerometers) and I_t'
    (``obs["current"]``, A, per joint) are measured during the step just taken, so the estimate is
    one sample old, as in a real loop. Without the filter this is algebraically the time-delay
    control law u_k = u_{k−1} + IN(a_k − θ̈_{k−1}) (Youcef-Toumi & Ito 1990; tests check it).

    State: the filtered estimate Q̂ (N·m), shape (..., 5); ``reset()`` clears it and the first call
    after a reset takes Q̂ = Q'. Batch-native: obs (N, 5), ``k_in``/``filter_tau``/gains (N,).

    Attributes (after a call, for analysis):
      disturbance_estimate: Q̂ of the last call (N·m on the axes).
      command_torque: T_c = IN·a of the last call (N·m on the axes).
    """

    params_type = AFCCAParams

    def __init__(self, plant, params: AFCCAParams | None = None) -> None:
        super().__init__(plant, params)
        p = self.params
        h = np.array(plant.inertia_diag, dtype=np.float64)
        self.inertia_estimate = column(p.k_in) * h  # IN = K_in·[H]_diag, kg·m², eq. (10)
        km = np.zeros(self.n)
        km[list(plant.actuated_joints)] = plant.motor_constant  # Km per joint (0 on a passive joint)
        self._km_joint = km
        self._beta = None if p.filter_tau is None else column(time_constant_factor(plant.dt, p.filter_tau))
        self._impact = ImpactHold(p.impact_hold)

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Clear the disturbance estimate (all of it, or only the batch members where ``mask``)."""
        self._reprime: np.ndarray | None = None
        if getattr(self, "_impact", None) is not None:
            self._impact.reset(mask)
        if mask is None or getattr(self, "_q_hat", None) is None:
            self._q_hat: np.ndarray | None = None
            self.disturbance_estimate = None
            self.command_torque = None
            return
        rows = np.asarray(mask, dtype=bool)
        if self._q_hat.ndim > 1:
            rows = rows[:, None]
        self._reprime = np.broadcast_to(rows, self._q_hat.shape)  # re-primed on the next call

    def estimate(self, obs: Mapping[str, Any]) -> np.ndarray:
        """Q' = IN·θ̈' − T' (N·m on the axes), eq. (7)–(9), from the measured θ̈' and current: the
        law's estimate without the filter or the touchdown hold; the state is left alone."""
        values, shape = self.law_inputs(obs, _KERNEL_KEYS)
        plan = self._plan(shape)
        if not plan:
            raise ValueError(f"AFC-CA: gains of batch shape {self._gain_shape} on observations of {shape}")
        one, rows, gains, quiet, stance, time_in_step, touch, estimate_shape, action_shape, _ = plan
        estimate, action = np.empty(estimate_shape), np.empty(action_shape)
        law = kernels.afc_step_one if one else kernels.afc_step
        law(*values, gains, values[0], kernels.FILTER_NONE, quiet, stance, time_in_step, touch, 0.0,
            self._maps, self._actuated, estimate, action)
        return estimate[0].reshape(shape)

    def _gains_to_shape(self) -> tuple[Gain, ...]:
        """IN, Km per joint and the filter's β (0 without a filter: unread), element-wise."""
        return (self.inertia_estimate, self._km_joint, 0.0 if self._beta is None else self._beta)

    def __call__(self, obs: Mapping[str, Any]) -> np.ndarray:
        """The action u = Aᵀ(IN·a − Q̂) (N·m, (..., n_actions)): one step of the law
        :func:`controllers.kernels.afc_step`; Q̂, T_c and T into the attributes. Compiled, the
        observation arrays go to it as they come (numba checks dtype and rank, the law the
        shapes); what it does not take is validated and converted (:meth:`law_inputs`) first. A
        failed call changes nothing."""
        if _AS_THEY_COME:
            try:
                walk = "stance" in obs  # the walking env: touchdowns to relabel and hold at
                values = (_WALK_VALUES if walk else _VALUES)(obs)
                action = self._step(values, values[0].shape, walk)
                if action is not None:
                    return action
            except (KeyError, TypeError, IndexError, AttributeError):
                pass
        return self._checked_step(obs)

    def axis_torque(self, obs: Mapping[str, Any]) -> np.ndarray:
        """T = IN·a − Q̂ (N·m on the axes), shape (..., 5); updates the estimate."""
        self(obs)
        return self._axis_torque

    def _checked_step(self, obs: Mapping[str, Any]) -> np.ndarray:
        """:meth:`__call__` on validated, converted observations (errors name the key)."""
        try:
            walk = "stance" in obs
        except TypeError:
            walk = False  # (law_inputs raises the error that names the observation)
        values, shape = self.law_inputs(obs, _KERNEL_KEYS, _WALK_KEYS if walk else ())
        action = self._step(values, shape, walk)
        if action is None:
            raise ValueError(f"AFC-CA: observations of batch shape {shape} do not fit the law")
        return action

    def _step(self, values: tuple[np.ndarray, ...] | list[np.ndarray], shape: tuple[int, ...],
              walk: bool) -> np.ndarray | None:
        """The law on ``values`` (_KERNEL_KEYS' arrays, (n,) each or rows (rows, n), then with
        ``walk`` stance and time_in_step) of batch ``shape``, with the controller's state: the
        action, or None (nothing changed) where the arrays do not fit the law or one another."""
        plan = self._plans.get(shape)
        if plan is None:
            plan = self._plans[shape] = self._plan(shape)
        if not plan:
            return None
        one, rows, gains, quiet, stance, time_in_step, touch, estimate_shape, action_shape, batched = plan
        last = self._q_hat
        have_last = last is not None and last.shape == shape
        reprime = quiet
        if self._beta is None:
            mode = kernels.FILTER_NONE
        elif not have_last:
            mode = kernels.FILTER_PRIME  # first sample after reset: prime the filter
        else:
            mode = kernels.FILTER_RUN
            if self._reprime is not None:  # batch members reset since the last call
                reprime = np.ascontiguousarray(self._reprime.reshape(rows, -1)[:, 0])
        if not have_last:
            last = values[0]  # (unread)
        elif batched:
            last = last.reshape(rows, -1)
        impact = self._impact
        fresh = False
        if walk and have_last:  # the walking env: the touchdowns since the last call
            stance, time_in_step = values[7:9]
            touch = impact.state
            if touch is None or touch.shape != (2, rows):
                touch, fresh = np.empty((2, rows)), True
                mode += _FIRST_TOUCHDOWNS
            else:
                mode += _TRACK_TOUCHDOWNS
        estimate = np.empty(estimate_shape)  # Q̂, T_c and T: rows of one allocation
        action = np.empty(action_shape)
        law = kernels.afc_step_one if one else kernels.afc_step
        status = law(*values[:7], gains, last, mode, reprime, stance, time_in_step, touch, impact.hold,
                     self._maps, self._actuated, estimate, action)
        if status != kernels.OK:
            return None
        if fresh:
            impact.state = touch
        if reprime is not quiet:
            self._reprime = None
        if batched:  # rows back to the batch shape
            estimate = estimate.reshape((3,) + shape)
            action = action.reshape(shape[:-1] + action.shape[-1:])
        self._q_hat = self.disturbance_estimate = estimate[0]
        self.command_torque = estimate[1]
        self._axis_torque = estimate[2]
        return action

    @functools.cached_property
    def _plans(self) -> dict:
        """Per observation batch shape, :meth:`_plan`'s."""
        return {}

    def _plan(self, shape: tuple[int, ...]) -> tuple | bool:
        """What the law gets for observations of batch ``shape`` besides them: whether it is one
        observation, the row count, the packed gains, the no-reprime flags (read-only, never
        written), the pinned env's stand-ins for the walking arrays (stance, time_in_step,
        touch), the output shapes and whether rows are reshaped to more batch dimensions; False
        where the gains do not broadcast to ``shape``."""
        if len(shape) < 1 or shape[-1] != self.n:
            return False
        try:
            gains = self.packed_gains(shape)
        except ValueError:  # gains of another batch size
            return False
        one = len(shape) == 1
        rows = gains.shape[1]
        quiet = np.zeros(rows, dtype=bool)
        quiet.flags.writeable = False
        walking = (np.zeros(1), np.zeros(1)) if one else (np.zeros((1, 1)), np.zeros((1, 1)))
        nu = len(self._actuated)
        estimate_shape = (3, self.n) if one else (3, rows, self.n)
        action_shape = nu if one else (rows, nu)
        batched = len(shape) > 2
        return one, rows, gains, quiet, *walking, np.zeros((2, 1)), estimate_shape, action_shape, batched


# What the law reads, in afc_step's order (the walking env adds two keys).
_VALUES = operator.itemgetter(*_KERNEL_KEYS)
_WALK_KEYS = ("stance", "time_in_step")
_WALK_VALUES = operator.itemgetter(*_KERNEL_KEYS, *_WALK_KEYS)
_FIRST_TOUCHDOWNS = kernels.walk_mode(kernels.WALK_FIRST)
_TRACK_TOUCHDOWNS = kernels.walk_mode(kernels.WALK_TRACK)
# Compiled laws take float64 arrays as they come (numba's dispatcher refuses other types); the
# interpreted ones get validated, converted arrays only.
_AS_THEY_COME = accel.enabled()
