"""The task of ``Biped5AFC-v0``: hold the links at the reference θ̄, stay up, spend little torque.

:class:`PinnedTask` combines what :class:`biped_env.pinned.core.BipedSim` measures after each step
(:class:`biped_env.pinned.core.PinnedMeasurements`) into the reward and the termination, one
method per term (the shared rules: :mod:`biped_env.sim.task`). The env builds it from its reward
keyword arguments, or takes one: ``gym.make("Biped5AFC-v0", task=PinnedTask(fall_penalty=10.0))``
or a subclass that overrides a term.

Measurements read (N copies; one copy: floats and lists, ``m.xp`` the namespace):

============================ ========= ======================================================
``m.tracking_error``         (N, 5)    θ̄ − θ, rad (true angles, not the noisy encoders)
``m.theta``                  (N, 5)    the true link angles θ from the vertical, rad
``m.theta_extent``           (N,)      maxₖ |θₖ|: how far the furthest link is from the vertical, rad
``m.torque``                 (N, nu)   the torques the motors were commanded (clipped), N·m
``m.inv_torque_limit_sq``    (nu,)     1/limit², 1/(N·m)²
``m.fault``, ``m.any_fault`` (N,) bool MuJoCo warning or non-finite observation in this step
============================ ========= ======================================================
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numpy as np

from biped_env.accel import inline, kernel
from biped_env.accel import signature as _sig
from biped_env.sim.task import (
    Task,
    abs_sum_row,
    check_fields,
    ctrl_reward,
    effort_row,
    normalized_effort,
    select,
)

__all__ = ["DEFAULT_FALL_PENALTY", "DEFAULT_HEALTHY_REWARD", "DEFAULT_THETA_LIMIT", "PinnedTask",
           "TRACKING_SCALE"]

# ------------------------------------------------------------------ constants (units)
# Reward per step for staying up (Walker2d's healthy_reward: 1 outweighs any mean tracking error
# below 1 rad, so staying up always pays), dimensionless per control step.
DEFAULT_HEALTHY_REWARD = 1.0
# Subtracted on the step that ends the episode (a fall or a fault), per episode.
DEFAULT_FALL_PENALTY = 0.0
# A link further than this from the vertical (rad) ends the episode ("left the sane range").
DEFAULT_THETA_LIMIT = math.pi / 2
# Weight of the control cost (dimensionless; its term is 0 at 0).
DEFAULT_CTRL_COST_WEIGHT = 0.0
# −1/5: the tracking term is minus the mean |θ̄ − θ| over the five axes (1/rad).
TRACKING_SCALE = -0.2


# ------------------------------------------------------------------ the laws (one copy, or broadcast)
# Each default term once (the rules: biped_env.sim.task): PinnedTask's methods call them on the
# measurements (``where`` = m.xp.where), the single env's fast path on one copy's Python numbers
# and the compiled batch kernel (task_rows, below) per copy (``where`` = select).
@inline
def is_shaped(ctrl_cost_weight: float, healthy_reward: float, fall_penalty: float) -> bool:
    """Whether the reward is more than ``reward_tracking`` alone: any weight non-zero."""
    return ctrl_cost_weight != 0.0 or healthy_reward != 0.0 or fall_penalty != 0.0


@inline
def fall_theta_limit(theta_extent: Any, theta_limit: float) -> Any:
    """A link beyond the sane range: maxₖ |θₖ| > theta_limit (rad)."""
    return theta_extent > theta_limit


@inline
def tracking_reward(where: Any, abs_error_sum: Any, fault: Any) -> Any:
    """r_track = −(1/5)·Σₖ |θ̄ₖ − θₖ| (``abs_error_sum`` the Σ, rad), 0 on a fault."""
    return where(fault, 0.0, abs_error_sum * TRACKING_SCALE)


@inline
def pinned_ctrl_reward(where: Any, weight: float, effort: Any, count: int, fault: Any) -> Any:
    """r_ctrl = −w·(1/nu)·Σⱼ (τⱼ/limitⱼ)² (:func:`biped_env.sim.task.ctrl_reward`), 0 for w = 0."""
    return where(weight == 0.0, 0.0, ctrl_reward(where, weight, effort, count, fault))


@inline
def survive_reward(where: Any, shaped: bool, ended: Any, healthy_reward: float, fall_penalty: float) -> Any:
    """r_survive = healthy_reward for a step that ends up, −fall_penalty for the step that ends the
    episode (``ended``: the termination or a fault); 0 unless ``shaped`` (the tracking-only reward)."""
    return where(shaped, where(ended, -fall_penalty, healthy_reward), 0.0)


@inline
def total_reward(track: Any, ctrl: Any, survive: Any, ctrl_cost_weight: float, shaped: bool) -> Any:
    """reward = (r_track + r_ctrl) + r_survive, a term of weight 0 left out."""
    reward = track
    if ctrl_cost_weight != 0.0:
        reward = reward + ctrl
    if shaped:
        reward = reward + survive
    return reward


@inline
def task_row(where: Any, ctrl_cost_weight: float, healthy_reward: float, fall_penalty: float,
             theta_limit: float, abs_error_sum: float, theta_extent: float, effort: float, count: int,
             fault: bool) -> tuple[float, float, float, float, int]:
    """The default task of one copy from its measurements (``abs_error_sum`` = Σₖ |θ̄ₖ − θₖ|,
    ``effort`` = Σⱼ (τⱼ/limitⱼ)², ``count`` = nu): (reward, r_survive, r_tracking, r_ctrl, 1 if the
    episode ends at the theta limit else 0) — :meth:`PinnedTask.get_termination` and
    :meth:`PinnedTask.get_reward`, term by term."""
    terminated = fall_theta_limit(theta_extent, theta_limit)
    shaped = is_shaped(ctrl_cost_weight, healthy_reward, fall_penalty)
    track = tracking_reward(where, abs_error_sum, fault)
    ctrl = pinned_ctrl_reward(where, ctrl_cost_weight, effort, count, fault)
    survive = survive_reward(where, shaped, terminated | fault, healthy_reward, fall_penalty)
    reward = total_reward(track, ctrl, survive, ctrl_cost_weight, shaped)
    return reward, survive, track, ctrl, 1 if terminated else 0


@dataclasses.dataclass(frozen=True)
class PinnedTask(Task):
    """Reward and termination of ``Biped5AFC-v0`` (Walker2d's form: survive + tracking + control).

    Args:
      ctrl_cost_weight: w ≥ 0 of ``reward_ctrl`` (0: the term is 0 and left out of the sum).
      healthy_reward: ≥ 0, reward per step that ends with the biped up.
      fall_penalty: ≥ 0, subtracted on the step that ends the episode (a fall or a fault).
      theta_limit: > 0, rad: a link further than this from the vertical ends the episode.

    With every weight 0 the reward is ``reward_tracking`` alone (the first version's).
    """

    ctrl_cost_weight: float = DEFAULT_CTRL_COST_WEIGHT
    healthy_reward: float = DEFAULT_HEALTHY_REWARD
    fall_penalty: float = DEFAULT_FALL_PENALTY
    theta_limit: float = DEFAULT_THETA_LIMIT

    reward_terms = ("reward_survive", "reward_tracking", "reward_ctrl")  # info's order
    terminations = (("theta_limit", "_terminated_theta_limit"),)

    def __post_init__(self) -> None:
        check_fields(self, {"ctrl_cost_weight": False, "healthy_reward": False, "fall_penalty": False,
                            "theta_limit": True})

    @property
    def shaped(self) -> bool:
        """Whether the reward is more than ``reward_tracking`` alone: any weight non-zero (the
        survival term is then computed and added, ±0 where both its weights are 0)."""
        return bool(is_shaped(self.ctrl_cost_weight, self.healthy_reward, self.fall_penalty))

    # ------------------------------------------------------------------ the compiled fast path
    @functools.cached_property
    def fast_params(self) -> tuple[float, ...] | None:
        """The default task's weights and limit, in :func:`task_row`'s order, when this task is an
        unmodified PinnedTask (its class exactly, no attribute set on the instance beyond its
        fields): the envs then run :func:`task_row` (the single env on Python numbers, the vector
        env in the compiled :func:`task_rows`), else None (the
        methods, generic)."""
        if type(self) is not PinnedTask or set(vars(self)) - _FIELDS:
            return None
        return (self.ctrl_cost_weight, self.healthy_reward, self.fall_penalty, self.theta_limit)

    @functools.cached_property
    def fast_array(self) -> np.ndarray | None:
        """:attr:`fast_params` as the compiled kernel's (read-only) parameter array (all four)."""
        if self.fast_params is None:
            return None
        values = np.array(self.fast_params[:4], dtype=float)
        values.flags.writeable = False
        return values

    def fast_one(self, m: Any) -> tuple[float, dict[str, float], int]:
        """The fast path of one copy (``m`` its Python numbers; :attr:`fast_params` not None):
        (reward, the terms by name, 1 if the episode ends else 0) from :func:`task_row`: compiled
        (:func:`task_one`) for five motors, else interpreted with
        the Σ in ``m.xp`` (:data:`~biped_env.sim.task.ONE`)."""
        inv = m.inv_torque_limit_sq
        if len(inv) == 5:
            reward, survive, track, ctrl, code = task_one(
                self.fast_params, tuple(m.tracking_error), m.theta_extent, tuple(m.torque), tuple(inv),
                m.fault)
        else:
            ctrl_w, healthy, fall, limit = self.fast_params
            xp = m.xp
            reward, survive, track, ctrl, code = task_row(
                select, ctrl_w, healthy, fall, limit, xp.sum(xp.abs(m.tracking_error)), m.theta_extent,
                normalized_effort(m), len(inv), m.fault)
        return reward, {"reward_survive": survive, "reward_tracking": track, "reward_ctrl": ctrl}, code

    def fast_batch(self, m: Any, out: np.ndarray, codes: np.ndarray) -> int:
        """The fast path of a batch (``m`` its arrays; :attr:`fast_array` not None): the compiled
        :func:`task_rows` into ``out`` ((4, N): the reward, then the
        terms in ``reward_terms``' order) and ``codes`` ((N,) int, as :meth:`fast_one`'s);
        returns how many copies the task ends."""
        return task_rows(self.fast_array, m.tracking_error, m.theta_extent, m.torque,
                                     m.inv_torque_limit_sq, m.fault, out, codes)

    # ------------------------------------------------------------------ termination
    def _terminated_theta_limit(self, m: Any) -> Any:
        """A link beyond the sane range: maxₖ |θₖ| > theta_limit (rad)."""
        return fall_theta_limit(m.theta_extent, self.theta_limit)

    def get_termination(self, m: Any) -> Any:
        """(N,) bool: a link left the sane range (faults end a copy in the core, not here)."""
        return self._terminated_theta_limit(m)

    # ------------------------------------------------------------------ reward terms
    def _reward_tracking(self, m: Any) -> Any:
        """r_track = −(1/5)·Σₖ |θ̄ₖ − θₖ| (rad → reward), 0 on a fault (no fresh measurement).

        The episode mean of −r_track is the paper's ATE."""
        xp = m.xp
        return tracking_reward(xp.where, xp.sum(xp.abs(m.tracking_error)), _fault(m))  # Σ left to right

    def _reward_ctrl(self, m: Any) -> Any:
        """r_ctrl = −w·(1/nu)·Σⱼ (τⱼ/limitⱼ)² (dimensionless), 0 for w = 0 and on a fault."""
        xp = m.xp
        if not self.ctrl_cost_weight:  # (the law's 0, without computing the Σ)
            return xp.zeros(m.num)
        return pinned_ctrl_reward(xp.where, self.ctrl_cost_weight, normalized_effort(m),
                                  len(m.inv_torque_limit_sq), _fault(m))

    def _reward_survive(self, m: Any, terminated: Any) -> Any:
        """r_survive = healthy_reward for a step that ends up, −fall_penalty for the step that ends
        the episode (the termination, or a fault); 0 with every weight 0 (the tracking-only reward)."""
        xp = m.xp
        if not self.shaped:  # (the law's 0, as an array)
            return xp.zeros(m.num)
        return survive_reward(xp.where, True, terminated | _fault(m), self.healthy_reward, self.fall_penalty)

    def get_reward(self, m: Any, terminated: Any = None) -> tuple[Any, dict[str, Any]]:
        """reward = (r_track + r_ctrl) + r_survive, a term of weight 0 left out; the terms by name."""
        if terminated is None:
            terminated = self.get_termination(m)
        track = self._reward_tracking(m)
        ctrl = self._reward_ctrl(m)
        survive = self._reward_survive(m, terminated)
        reward = total_reward(track, ctrl, survive, self.ctrl_cost_weight, self.shaped)
        return reward, {"reward_survive": survive, "reward_tracking": track, "reward_ctrl": ctrl}


# the fields of a PinnedTask and its cached fast-path properties (not a modification of the task)
_FIELDS = {f.name for f in dataclasses.fields(PinnedTask)} | {"fast_params", "fast_array"}


def _fault(m: Any) -> Any:
    """The copies that faulted in this step, as the laws take them ((N,) bool, or False for
    none: the batch then skips ``where``'s pass over the rows)."""
    return m.fault if m.any_fault else False


# the compiled fast path (it imports this module's laws, defined above)


# ---------------------------------------------------------------------------- compiled
# The default task's fast path: task_row for every copy in one kernel, and for one copy.

_T5 = "UniTuple(float64, 5)"


@kernel(_sig("Tuple((float64, float64, float64, float64, int64))", "UniTuple(float64, 4)", _T5, "float64",
             _T5, _T5, "boolean"))
def task_one(params: tuple, tracking_error: tuple, theta_extent: float, torque: tuple, inv_limit_sq: tuple,
             fault: bool) -> tuple:
    """:func:`task_row` of one copy with five motors (the single env: its Python numbers, the rows
    as tuples; one call of a compiled function costs less than the laws interpreted): (reward,
    r_survive, r_tracking, r_ctrl, 1 if it ends); ``params`` as :func:`task_rows`'."""
    return task_row(select, params[0], params[1], params[2], params[3], abs_sum_row(tracking_error),
                    theta_extent, effort_row(torque, inv_limit_sq), len(inv_limit_sq), fault)


@kernel(_sig("int64", "ro(float64[::1])", "ro(float64[:, :])", "ro(float64[:])", "ro(float64[:, :])",
             "ro(float64[:])", "ro(boolean[::1])", "float64[:, ::1]", "int64[::1]"))
def task_rows(params: np.ndarray, tracking_error: np.ndarray, theta_extent: np.ndarray, torque: np.ndarray,
              inv_limit_sq: np.ndarray, fault: np.ndarray, out: np.ndarray, codes: np.ndarray) -> int:
    """:func:`task_row` of every copy: ``out[:, i]`` = (reward, r_survive, r_tracking, r_ctrl) of
    copy i, ``codes[i]`` 1 if its episode ends at the theta limit (else 0); returns how many end.
    ``params``: (ctrl_cost_weight, healthy_reward, fall_penalty, theta_limit); the measurements
    ``tracking_error`` (N, 5) rad, ``theta_extent`` (N,) rad, ``torque`` (N, nu) N·m."""
    count = len(inv_limit_sq)
    ended = 0
    for i in range(theta_extent.shape[0]):
        reward, survive, track, ctrl, code = task_row(
            select, params[0], params[1], params[2], params[3], abs_sum_row(tracking_error[i]),
            theta_extent[i], effort_row(torque[i], inv_limit_sq), count, fault[i])
        out[0, i], out[1, i], out[2, i], out[3, i] = reward, survive, track, ctrl
        codes[i] = code
        ended += code
    return ended
