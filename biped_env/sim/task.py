"""What both worlds' tasks share: the base class, the two array namespaces a task computes in,
the control cost, and the checks of a task's parameters.

A **task** turns the measurements a simulation core publishes after each step into the reward
and the termination (dm_control's ``Task.get_reward``/``get_termination``; one method per term
as MuJoCo Playground's ``_reward_*``): :class:`biped_env.pinned.task.PinnedTask` and
:class:`biped_env.walking.task.WalkTask`. The core never computes a reward, and the env calls
the task after the core's step, so a user swaps the reward weights or the termination with
``gym.make(id, task=MyTask(...))`` without touching the core.

**Batches and one copy, one law.** A task is written once, on a measurement object ``m`` of N
copies, in ``m.xp``, the array namespace of the measurements (as the Array API's ``xp``):

* for a batch (the vector envs), every field is a NumPy array with a leading axis N and
  ``m.xp`` is :data:`BATCH` (NumPy's functions);
* for one copy (the single envs), a field is a Python float or bool, and a row of a (N, k) field
  a list of k floats; ``m.xp`` is :data:`ONE`, the same functions on Python numbers. NumPy on
  (1,)-arrays costs ≈ 0.5–2 µs per operation, ~15 µs for a task, against ~1 µs on floats; the
  walking env's whole step is ~35 µs.

Both namespaces do the same IEEE operations in the same order (``tests/test_reward.py`` checks
them against each other bit for bit): :func:`~_BatchOps.sum` adds a row from left to right
(NumPy's ``add.reduce`` over the last axis of up to 7 numbers, Python's ``reduce(add, row)``),
:func:`~_BatchOps.where` is ``a if c else b`` element by element. Write a term with Python's
operators (``+ - * / < > |``, ``abs``) and ``xp``'s functions only; not ``~`` (on a Python bool
it is −2: use ``xp.logical_not``), nor ``and``/``or`` (they do not broadcast).

**The default terms, written once; a fast path.** Each term of the default tasks is a small
function of one copy's numbers, declared ``@inline`` (:func:`ctrl_reward` here, the others beside
their task), whose conditionals go through a ``where`` it is given, so that it also broadcasts:
the task's methods call it with ``m.xp.where`` (the generic path above, for any task), the
compiled kernels ``task_rows``, ``task_one`` of :mod:`biped_env.pinned.task` and :mod:`biped_env.walking.task`
with :func:`select`, per copy (the Σ over a row there: :func:`abs_sum_row`, :func:`effort_row`,
the namespaces' order). The envs run those kernels (``task.fast_one`` for one copy,
``task.fast_batch`` for a batch; interpreted with ``BIPED5AFC_JIT=0``) where the task's
``fast_params`` is not None: an unmodified default task, its class exactly (a subclass, even one
overriding nothing, takes the generic path) and no attribute set on the instance beyond its
fields. ``tests/test_task_fast.py`` checks both paths bit for bit.

**Faults.** A MuJoCo warning (an unstable, reset state) or a non-finite observation is the
core's business, not the task's: the core ends the copy itself (``termination_reason``
"mujoco_warning" or "nonfinite_observation") whatever the task says, and its measurements are the
last valid ones. The task sees it in ``m.fault`` ((N,) bool; ``m.any_fault``: whether any copy
faulted in this step, a Python bool) and prices that step (the default tasks: as a fall).
"""

from __future__ import annotations

import operator
from functools import reduce
from typing import Any, ClassVar

import numpy as np

from biped_env.accel import inline
from biped_env.sim.config import checked_number

__all__ = ["BATCH", "ONE", "Task", "abs_sum_row", "check_task", "ctrl_reward", "effort_row",
           "normalized_effort", "select", "task_from_kwargs", "UNSET"]


class _BatchOps:
    """The array namespace of a batch: NumPy, on (N,) and (N, k) arrays."""

    name = "numpy"
    abs = staticmethod(np.abs)
    multiply = staticmethod(np.multiply)
    square = staticmethod(np.square)  # x·x, exactly
    logical_not = staticmethod(np.logical_not)
    where = staticmethod(np.where)  # a where the condition holds, else b, element by element

    @staticmethod
    def sum(x: np.ndarray) -> np.ndarray:
        """Σ over the last axis, left to right: ``np.add.reduce`` adds up to 7 numbers in turn
        (from 8 on it sums pairwise; a running sum then keeps the order)."""
        if x.shape[-1] < 8:
            return np.add.reduce(x, axis=-1)
        return np.add.accumulate(x, axis=-1)[..., -1]

    @staticmethod
    def vecdot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Σⱼ aⱼ·bⱼ over the last axis, left to right (:meth:`sum` of the products)."""
        return _BatchOps.sum(np.multiply(a, b))

    @staticmethod
    def max(x: np.ndarray) -> np.ndarray:
        """The largest entry of each row (over the last axis)."""
        return np.maximum.reduce(x, axis=-1)

    @staticmethod
    def zeros(n: int) -> np.ndarray:
        return np.zeros(n)


class _ScalarOps:
    """The array namespace of one copy: Python floats and bools, a row a list of floats."""

    name = "python"

    @staticmethod
    def abs(x: Any) -> Any:
        return list(map(abs, x)) if type(x) is list else abs(x)

    @staticmethod
    def multiply(a: Any, b: Any) -> Any:
        if type(a) is list:
            return list(map(operator.mul, a, b)) if type(b) is list else [v * b for v in a]
        return a * b

    @staticmethod
    def square(x: Any) -> Any:
        return list(map(operator.mul, x, x)) if type(x) is list else x * x

    @staticmethod
    def logical_not(x: Any) -> bool:
        return not x

    @staticmethod
    def where(condition: Any, a: Any, b: Any) -> Any:
        return a if condition else b

    @staticmethod
    def sum(x: list[float]) -> float:
        return reduce(operator.add, x)  # ((x0 + x1) + x2) + …, as NumPy's add.reduce

    @staticmethod
    def vecdot(a: list[float], b: list[float]) -> float:
        return reduce(operator.add, map(operator.mul, a, b))

    @staticmethod
    def max(x: list[float]) -> float:
        return max(x)

    @staticmethod
    def zeros(n: int) -> float:
        return 0.0


BATCH = _BatchOps()
ONE = _ScalarOps()


def normalized_effort(m: Any) -> Any:
    """Σⱼ (τⱼ/limitⱼ)² of the applied torques τ (N·m), computed as Σⱼ τⱼ²·(1/limitⱼ²) from left to
    right: the control cost of both worlds (dimensionless, (N,)); :func:`effort_row` for one row."""
    xp = m.xp
    return xp.vecdot(xp.square(m.torque), m.inv_torque_limit_sq)


# ------------------------------------------------------------------ the laws, on one copy
# A default term is written once, as a function of one copy's numbers (Python floats and bools, or
# numba's in a compiled kernel) that also broadcasts over (N,) arrays: its conditionals go through
# ``where`` (the caller's: ``m.xp.where`` in a task's method, :func:`select` in a compiled kernel),
# so a task's method, the single env's fast path and the compiled batch kernel all run this source.
@inline
def select(condition: Any, a: Any, b: Any) -> Any:
    """``a`` where ``condition`` holds, else ``b``: :data:`ONE`'s ``where``, the kernels' (one copy)."""
    return a if condition else b


@inline
def effort_row(torque: Any, inv_limit_sq: Any) -> float:
    """Σⱼ τⱼ²·(1/limitⱼ²) of one copy's torques (N·m, a 1-d array), left to right: :func:`normalized_effort`
    in a compiled kernel (the same operations in its order: NumPy's add.reduce of up to 7
    numbers, :data:`ONE`'s reduce)."""
    total = torque[0] * torque[0] * inv_limit_sq[0]
    for j in range(1, len(inv_limit_sq)):
        total = total + torque[j] * torque[j] * inv_limit_sq[j]
    return total


@inline
def abs_sum_row(row: Any) -> float:
    """Σₖ |xₖ| of one copy's row (a 1-d array), left to right: ``xp.sum(xp.abs(x))`` in a compiled
    kernel (the same operations in the order of either namespace)."""
    total = abs(row[0])
    for k in range(1, len(row)):
        total = total + abs(row[k])
    return total


@inline
def ctrl_reward(where: Any, weight: float, effort: Any, count: int, fault: Any) -> Any:
    """r_ctrl = −w·(1/nu)·Σⱼ (τⱼ/limitⱼ)² (``effort`` the Σ, ``count`` = nu), 0 on a fault."""
    return where(fault, 0.0, effort * (-weight / count))


class _Unset:
    """The default of an env's reward keyword argument: the task's own default."""

    def __repr__(self) -> str:
        return "<task default>"

    def __reduce__(self) -> str:
        return "UNSET"


UNSET: Any = _Unset()


class Task:
    """The base of a task: the reward and the termination from a step's measurements.

    Subclasses set ``reward_terms`` (the names of the terms, the keys of ``info``, in that
    order) and ``terminations`` (pairs (reason, method name): the conditions of
    :meth:`get_termination`, in order; the first that holds names ``info["termination_reason"]``),
    and implement :meth:`get_termination` and :meth:`get_reward`.
    """

    reward_terms: ClassVar[tuple[str, ...]] = ()
    terminations: ClassVar[tuple[tuple[str, str], ...]] = ()

    def get_termination(self, m: Any) -> Any:
        """(N,) bool: the copies whose episode this step ends (a Python bool for one copy)."""
        raise NotImplementedError

    def get_reward(self, m: Any, terminated: Any = None) -> tuple[Any, dict[str, Any]]:
        """(reward, terms): the (N,) reward and ``{name: (N,) term}`` (they sum to the reward),
        given the step's termination (None: computed here)."""
        raise NotImplementedError

    def termination_reasons(self, m: Any, rows: Any) -> list[str]:
        """For each copy in ``rows`` (indices into the batch; [0] for one copy), the reason of
        the first condition in ``terminations`` that holds ("terminated" if none does)."""
        held = [(reason, np.atleast_1d(getattr(self, method)(m))) for reason, method in self.terminations]
        return [next((reason for reason, cond in held if cond[i]), "terminated") for i in rows]


def check_task(task: Any) -> Any:
    """``task`` if it has ``get_reward``, ``get_termination`` and ``reward_terms`` (a :class:`Task`
    or any object of that shape), else a TypeError naming ``task``."""
    if not (callable(getattr(task, "get_reward", None)) and callable(getattr(task, "get_termination", None))
            and isinstance(getattr(task, "reward_terms", None), tuple)):
        raise TypeError(f"task must be a task object with get_reward, get_termination and reward_terms "
                        f"(e.g. biped_env.pinned.task.PinnedTask), got {task!r}")
    return task


def task_from_kwargs(task: Any, default: type, given: dict[str, Any]) -> Any:
    """The env's task: ``task``, or ``default(**given)`` from the env's reward keyword arguments
    (those not :data:`UNSET`). Both at once is a ValueError naming them."""
    given = {key: value for key, value in given.items() if value is not UNSET}
    if task is None:
        return default(**given)
    if given:
        raise ValueError(f"task= and {', '.join(f'{key}=' for key in given)} were both given: set the "
                         f"reward through the task alone (e.g. {default.__name__}({next(iter(given))}=...))")
    return check_task(task)


def checked_weight(name: str, value: Any, *, strict: bool = False) -> float:
    """A task parameter: a finite number ≥ 0 (> 0 if ``strict``), else TypeError/ValueError naming it."""
    return checked_number(name, value, strict=strict)


def check_fields(instance: Any, names: dict[str, bool]) -> None:
    """Check and normalise (to float) a frozen dataclass's fields ``names`` (name → strict)."""
    for name, strict in names.items():
        object.__setattr__(instance, name, checked_weight(name, getattr(instance, name), strict=strict))

