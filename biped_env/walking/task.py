"""The task of ``Biped5Walk-v0``: walk forward at the gait's speed without falling (Walker2d's form).

:class:`WalkTask` combines what :class:`biped_env.walking.core.WalkSim` measures after each step
(:class:`biped_env.walking.core.WalkMeasurements`) into the reward and the falls, one method per
term (the shared rules: :mod:`biped_env.sim.task`). The env builds it from its reward keyword
arguments, or takes one: ``gym.make("Biped5Walk-v0", task=WalkTask(fall_pitch=0.6))``.

Measurements read (N copies; one copy: floats and lists, ``m.xp`` the namespace):

============================ ========= ======================================================
``m.forward_velocity``       (N,)      the hip's Δx/dt over the step, m/s
``m.target_speed``           float     the gait's speed v*, m/s
``m.hip_height``             (N,)      the hip's height above the floor, m
``m.pitch``                  (N,)      the torso's pitch, rad
``m.contacts``               (N,)      MuJoCo's contacts after the step (``ncon``)
``m.foot_contacts``          (N,)      the feet's contacts (their contact sensors' sum)
``m.torque``                 (N, 4)    the torques the motors were commanded (clipped), N·m
``m.inv_torque_limit_sq``    (4,)      1/limit², 1/(N·m)²
``m.fault``, ``m.any_fault`` (N,) bool a MuJoCo warning in this step
============================ ========= ======================================================
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import numpy as np

from biped_env.accel import inline, kernel
from biped_env.accel import signature as _sig
from biped_env.sim.task import (
    Task,
    check_fields,
    checked_weight,
    ctrl_reward,
    effort_row,
    normalized_effort,
    select,
)

__all__ = ["DEFAULT_FALL_HEIGHT", "DEFAULT_FALL_PITCH", "WalkTask"]

# ------------------------------------------------------------------ constants (units)
# Fall limits: hip height (m; 0.74 m on the gait) and torso pitch (rad; ≈ 0.2 rad on the gait).
DEFAULT_FALL_HEIGHT = 0.55
DEFAULT_FALL_PITCH = 1.0
DEFAULT_FORWARD_REWARD_WEIGHT = 1.0  # reward per step at the gait's speed
DEFAULT_HEALTHY_REWARD = 1.0  # reward per step alive
DEFAULT_CTRL_COST_WEIGHT = 0.1  # dimensionless, on the mean squared torque over its limit


# ------------------------------------------------------------------ the laws (one copy, or broadcast)
# Each default term once (the rules: biped_env.sim.task): WalkTask's methods call them on the
# measurements (``where`` = m.xp.where), the single env's fast path on one copy's Python numbers
# and the compiled batch kernel (task_rows, below) per copy (``where`` = select).
@inline
def fall_hip_height(hip_height: Any, fall_height: float) -> Any:
    """The hip too low: hip height (m) < fall_height (m)."""
    return hip_height < fall_height


@inline
def fall_torso_pitch(pitch: Any, fall_pitch: float) -> Any:
    """The torso too far over: |pitch| > fall_pitch (rad)."""
    return abs(pitch) > fall_pitch


@inline
def fall_body_contact(contacts: Any, foot_contacts: Any) -> Any:
    """A body other than a foot on the floor: more contacts than the feet's."""
    return contacts > foot_contacts


@inline
def forward_reward(where: Any, weight: float, velocity: Any, target: float, fault: Any) -> Any:
    """r_forward = w · min(ẋ, v*) / v* (ẋ the hip's Δx/dt, v* the target speed, m/s), 0 on a fault."""
    return where(fault, 0.0, weight * where(velocity < target, velocity, target) / target)


@inline
def survive_reward(where: Any, terminated: Any, fault: Any, healthy_reward: float) -> Any:
    """r_survive = healthy_reward every step the robot has not fallen (0 on the fall, a fault)."""
    return where(terminated | fault, 0.0, healthy_reward)


@inline
def total_reward(forward: Any, survive: Any, ctrl: Any) -> Any:
    """reward = r_forward + r_survive + r_ctrl, left to right."""
    return forward + survive + ctrl


@inline
def task_row(where: Any, forward_reward_weight: float, healthy_reward: float, ctrl_cost_weight: float,
             fall_height: float, fall_pitch: float, target: float, velocity: float, hip_height: float,
             pitch: float, contacts: float, foot_contacts: float, effort: float, count: int,
             fault: bool) -> tuple[float, float, float, float, int]:
    """The default task of one copy from its measurements (``effort`` = Σⱼ (τⱼ/limitⱼ)², ``count``
    = nu): (reward, r_forward, r_survive, r_ctrl, the first fall that holds: 1 + its index in
    :attr:`WalkTask.terminations`, 0 for none) — :meth:`WalkTask.get_termination` and
    :meth:`WalkTask.get_reward`, term by term."""
    code = 0
    if fall_hip_height(hip_height, fall_height):
        code = 1
    elif fall_torso_pitch(pitch, fall_pitch):
        code = 2
    elif fall_body_contact(contacts, foot_contacts):
        code = 3
    forward = forward_reward(where, forward_reward_weight, velocity, target, fault)
    survive = survive_reward(where, code != 0, fault, healthy_reward)
    ctrl = ctrl_reward(where, ctrl_cost_weight, effort, count, fault)
    return total_reward(forward, survive, ctrl), forward, survive, ctrl, code


@dataclasses.dataclass(frozen=True)
class WalkTask(Task):
    """Reward and falls of ``Biped5Walk-v0``.

    Args:
      forward_reward_weight: ≥ 0, weight of ``reward_forward``.
      healthy_reward: ≥ 0, reward per step the robot has not fallen.
      ctrl_cost_weight: ≥ 0, weight of ``reward_ctrl``.
      fall_height: ≥ 0, m: a hip below it is a fall.
      fall_pitch: > 0, rad: a torso pitched further is a fall.
      target_speed: > 0, m/s, the speed up to which progress pays; None: the gait's.
    """

    forward_reward_weight: float = DEFAULT_FORWARD_REWARD_WEIGHT
    healthy_reward: float = DEFAULT_HEALTHY_REWARD
    ctrl_cost_weight: float = DEFAULT_CTRL_COST_WEIGHT
    fall_height: float = DEFAULT_FALL_HEIGHT
    fall_pitch: float = DEFAULT_FALL_PITCH
    target_speed: float | None = None

    reward_terms = ("reward_forward", "reward_survive", "reward_ctrl")  # info's order
    terminations = (("hip_height", "_fall_hip_height"), ("torso_pitch", "_fall_torso_pitch"),
                    ("body_contact", "_fall_body_contact"))

    def __post_init__(self) -> None:
        check_fields(self, {"forward_reward_weight": False, "healthy_reward": False,
                            "ctrl_cost_weight": False, "fall_height": False, "fall_pitch": True})
        if self.target_speed is not None:
            object.__setattr__(self, "target_speed", checked_weight("target_speed", self.target_speed,
                                                                    strict=True))

    # ------------------------------------------------------------------ the compiled fast path
    @functools.cached_property
    def fast_params(self) -> tuple[float, ...] | None:
        """The default task's weights and limits, in :func:`task_row`'s order (the target speed
        apart: ``target_speed``, None for the gait's), when this task is an unmodified WalkTask
        (its class exactly, no attribute set on the instance beyond its fields): the envs then run
        :func:`task_row` compiled (below: ``task_one`` for the
        single env, ``task_rows`` for the vector env), else None (the methods, generic)."""
        if type(self) is not WalkTask or set(vars(self)) - _FIELDS:
            return None
        return (self.forward_reward_weight, self.healthy_reward, self.ctrl_cost_weight, self.fall_height,
                self.fall_pitch)

    @functools.cached_property
    def fast_array(self) -> np.ndarray | None:
        """:attr:`fast_params` as the compiled kernel's (read-only) parameter array."""
        if self.fast_params is None:
            return None
        values = np.array(self.fast_params, dtype=float)
        values.flags.writeable = False
        return values

    def fast_one(self, m: Any) -> tuple[float, dict[str, float], int]:
        """The fast path of one copy (``m`` its Python numbers; :attr:`fast_params` not None):
        (reward, the terms by name, 1 + the index in ``terminations`` of the first that holds, or
        0) from :func:`task_row`, in the compiled :func:`task_one`
        (interpreted with ``BIPED5AFC_JIT=0``)."""
        reward, forward, survive, ctrl, code = task_one(
            self.fast_params, m.target_speed if self.target_speed is None else self.target_speed,
            m.forward_velocity, m.hip_height, m.pitch, m.contacts, m.foot_contacts, tuple(m.torque),
            tuple(m.inv_torque_limit_sq), m.fault)
        return reward, {"reward_forward": forward, "reward_survive": survive, "reward_ctrl": ctrl}, code

    def fast_batch(self, m: Any, out: np.ndarray, codes: np.ndarray) -> int:
        """The fast path of a batch (``m`` its arrays; :attr:`fast_array` not None): the compiled
        :func:`task_rows` into ``out`` ((4, N): the reward, then the
        terms in ``reward_terms``' order) and ``codes`` ((N,) int, as :meth:`fast_one`'s);
        returns how many copies the task ends."""
        target = m.target_speed if self.target_speed is None else self.target_speed
        return task_rows(self.fast_array, target, m.forward_velocity, m.hip_height, m.pitch,
                                     m.contacts, m.foot_contacts, m.torque, m.inv_torque_limit_sq, m.fault,
                                     out, codes)

    # ------------------------------------------------------------------ falls (termination)
    def _fall_hip_height(self, m: Any) -> Any:
        """The hip too low: hip height < fall_height (m)."""
        return fall_hip_height(m.hip_height, self.fall_height)

    def _fall_torso_pitch(self, m: Any) -> Any:
        """The torso too far over: |pitch| > fall_pitch (rad)."""
        return fall_torso_pitch(m.pitch, self.fall_pitch)

    def _fall_body_contact(self, m: Any) -> Any:
        """A body other than a foot on the floor: more contacts than the feet's."""
        return fall_body_contact(m.contacts, m.foot_contacts)

    def get_termination(self, m: Any) -> Any:
        """(N,) bool: a fall (hip height, torso pitch or a body contact; faults end a copy in the
        core, not here)."""
        return self._fall_hip_height(m) | self._fall_torso_pitch(m) | self._fall_body_contact(m)

    # ------------------------------------------------------------------ reward terms
    def _reward_forward(self, m: Any) -> Any:
        """r_forward = forward_reward_weight · min(ẋ, v*) / v* (ẋ = Δx/dt of the hip, m/s)."""
        target = m.target_speed if self.target_speed is None else self.target_speed
        return forward_reward(m.xp.where, self.forward_reward_weight, m.forward_velocity, target,
                              _fault(m))

    def _reward_survive(self, m: Any, terminated: Any) -> Any:
        """r_survive = healthy_reward every step the robot has not fallen (0 on the fall, a fault)."""
        return survive_reward(m.xp.where, terminated, _fault(m), self.healthy_reward)

    def _reward_ctrl(self, m: Any) -> Any:
        """r_ctrl = −ctrl_cost_weight · (1/4) Σⱼ (τⱼ/limitⱼ)² (0 on a fault)."""
        return ctrl_reward(m.xp.where, self.ctrl_cost_weight, normalized_effort(m),
                           len(m.inv_torque_limit_sq), _fault(m))

    def get_reward(self, m: Any, terminated: Any = None) -> tuple[Any, dict[str, Any]]:
        """reward = r_forward + r_survive + r_ctrl (left to right); the terms by name."""
        if terminated is None:
            terminated = self.get_termination(m)
        forward = self._reward_forward(m)
        survive = self._reward_survive(m, terminated)
        ctrl = self._reward_ctrl(m)
        return total_reward(forward, survive, ctrl), {"reward_forward": forward, "reward_survive": survive,
                                                      "reward_ctrl": ctrl}


# the fields of a WalkTask and its cached fast-path properties (not a modification of the task)
_FIELDS = {f.name for f in dataclasses.fields(WalkTask)} | {"fast_params", "fast_array"}


def _fault(m: Any) -> Any:
    """The copies that faulted in this step, as the laws take them ((N,) bool, or False for
    none: the batch then skips ``where``'s pass over the rows)."""
    return m.fault if m.any_fault else False


# the compiled fast path (it imports this module's laws, defined above)


# ---------------------------------------------------------------------------- compiled
# The default task's fast path: task_row for every copy in one kernel, and for one copy.

_V = "ro(float64[:])"
_T4 = "UniTuple(float64, 4)"


@kernel(_sig("Tuple((float64, float64, float64, float64, int64))", "UniTuple(float64, 5)", "float64",
             "float64", "float64", "float64", "float64", "float64", _T4, _T4, "boolean"))
def task_one(params: tuple, target: float, velocity: float, hip_height: float, pitch: float, contacts: float,
             foot_contacts: float, torque: tuple, inv_limit_sq: tuple, fault: bool) -> tuple:
    """:func:`task_row` of one copy (the single env: its Python numbers, the four torques and
    1/limit² as tuples; one call of a compiled function costs less than the laws interpreted):
    (reward, r_forward, r_survive, r_ctrl, fall code); ``params`` as :func:`task_rows`'."""
    return task_row(select, params[0], params[1], params[2], params[3], params[4], target, velocity,
                    hip_height, pitch, contacts, foot_contacts, effort_row(torque, inv_limit_sq),
                    len(inv_limit_sq), fault)


@kernel(_sig("int64", "ro(float64[::1])", "float64", _V, _V, _V, _V, _V, "ro(float64[:, :])",
             "ro(float64[:])", "ro(boolean[::1])", "float64[:, ::1]", "int64[::1]"))
def task_rows(params: np.ndarray, target: float, velocity: np.ndarray, hip_height: np.ndarray,
              pitch: np.ndarray, contacts: np.ndarray, foot_contacts: np.ndarray, torque: np.ndarray,
              inv_limit_sq: np.ndarray, fault: np.ndarray, out: np.ndarray, codes: np.ndarray) -> int:
    """:func:`task_row` of every copy: ``out[:, i]`` = (reward, r_forward, r_survive, r_ctrl) of copy
    i, ``codes[i]`` its fall (1 + index in ``WalkTask.terminations``, 0 for none); returns how many
    copies fell. ``params``: (forward_reward_weight, healthy_reward, ctrl_cost_weight, fall_height,
    fall_pitch); ``target`` the speed v*, m/s; the measurements (N,) (``torque`` (N, nu), N·m)."""
    count = len(inv_limit_sq)
    fallen = 0
    for i in range(velocity.shape[0]):
        reward, forward, survive, ctrl, code = task_row(
            select, params[0], params[1], params[2], params[3], params[4], target, velocity[i], hip_height[i],
            pitch[i], contacts[i], foot_contacts[i], effort_row(torque[i], inv_limit_sq), count, fault[i])
        out[0, i], out[1, i], out[2, i], out[3, i] = reward, forward, survive, ctrl
        codes[i] = code
        fallen += code != 0
    return fallen
