"""The contract of a simulation core, declared once: what both worlds' cores implement.

A core holds N copies of one MuJoCo model and steps them together. The envs (single and vector)
talk to a core only through this contract; :class:`biped_env.pinned.core.BipedSim` and
:class:`biped_env.walking.core.WalkSim` implement it.

Shared here, written once:

* the action contract (:meth:`SimCore.check_actions`): real, finite numbers of the right shape,
  or a ValueError naming ``action`` before anything is touched;
* divergence bookkeeping (:meth:`SimCore._diverge`; ``diverged``, ``reasons``, ``n_diverged``):
  a copy ends through a fault of the simulation (:meth:`SimCore._fault`: a MuJoCo warning, a
  non-finite observation; flagged in ``fault`` for the step's task) or through its task's
  termination (:meth:`SimCore.end`, called by the env); either way it is not stepped again until
  it is reset;
* the clocks (:meth:`SimCore.times`, :meth:`SimCore.time_of`; a MuJoCo-warning fault reports the
  fault's time, not MuJoCo's reset clock);
* gravity and pickling (views into MjData or buffers are dropped and rebuilt on unpickling).

Each core supplies: ``reset(i, rng)``, ``step(actions, rngs, …)``, ``clock(i)`` (copy i's
physics time, s), ``measurements()`` (the batch's measurements for a task, arrays) and
``measurement_one()`` (copy 0's, Python numbers: the single env's) and ``_bind_views()``
(re-create the views after unpickling). The cores compute no reward: the env combines their
measurements through its task (:mod:`biped_env.sim.task`).
"""

from __future__ import annotations

import abc
import functools
import math
import numbers
from typing import Any, ClassVar

import mujoco
import numpy as np

from biped_env.model.params import GRAVITY
from biped_env.sim import kernels

__all__ = ["SimCore", "data_state", "restore_data"]


class SimCore(abc.ABC):
    """N copies of one model, stepped together.

    Attributes every core sets in its ``__init__``:
      num: the number of copies N. dt: control period, s. model: the compiled MjModel.
      diverged: (N,) bool; reasons: per copy, why it ended (or None); n_diverged: how many.
      fault: (N,) bool, the copies whose simulation failed in the last step (any_fault: any of
        them, a bool); fault_time: (N,) s, the time of a MuJoCo-warning fault.
      _action_shape, _batch_shape: the shapes ``check_actions`` accepts (one copy, a batch).
      _min_limit: the smallest torque limit, N·m (below it nothing is clipped).
    """

    #: attributes that are views (of MjData, the observation buffer, a rollout's outputs):
    #: dropped on pickling and rebuilt by :meth:`_bind_views`.
    _VIEWS: ClassVar[tuple[str, ...]] = ()

    num: int
    dt: float
    model: mujoco.MjModel
    diverged: np.ndarray
    reasons: list[str | None]
    n_diverged: int
    fault: np.ndarray
    any_fault: bool
    fault_time: np.ndarray

    # ------------------------------------------------------------------ what a core supplies
    @abc.abstractmethod
    def reset(self, i: int, rng: np.random.Generator) -> None:
        """Start copy i's episode (its state drawn from ``rng``)."""

    @abc.abstractmethod
    def step(self, actions: np.ndarray, rngs: Any, *args: Any, **kwargs: Any) -> Any:
        """Advance every copy by one control period with ``actions`` from :meth:`check_actions`."""

    @abc.abstractmethod
    def clock(self, i: int) -> float:
        """Copy i's physics time, s."""

    @abc.abstractmethod
    def measurements(self) -> Any:
        """The last step's measurements of every copy, for the task ((N, …) arrays)."""

    @abc.abstractmethod
    def measurement_one(self) -> Any:
        """The last step's measurements of copy 0 as Python numbers (the single env's task)."""

    @abc.abstractmethod
    def _bind_views(self) -> None:
        """(Re-)create the views listed in ``_VIEWS``."""

    # ------------------------------------------------------------------ actions
    def check_actions(self, actions: Any, batched: bool = False) -> np.ndarray:
        """Float64 actions of shape (N, nu) (``batched``, or N > 1) or (nu,) (N = 1), else a
        ValueError naming ``action``. Never touches the simulation state."""
        if type(actions) is np.ndarray and actions.dtype == np.float64:
            a = actions
        else:
            try:
                raw = np.asarray(actions)
                # Real numbers only: complex, strings, dates etc. would cast lossily or by accident.
                if raw.dtype.kind not in "biufO":
                    raise TypeError(f"dtype {raw.dtype}")
                if raw.dtype.kind == "O":  # an object array casts "5" to 5.0: each entry checked
                    _check_real_objects(raw)
                a = raw.astype(np.float64)
            except (TypeError, ValueError) as err:
                raise ValueError(f"action must be real numbers, got {actions!r}") from err
        expected = self._batch_shape if batched else self._action_shape
        if a.shape != expected:
            raise ValueError(f"Action dimension mismatch: action must have shape {expected}, got {a.shape}")
        if a.ndim == 1:  # one copy: Python floats beat numpy's reductions on 5 numbers
            values = a.tolist()
            # Python floats overflow to inf without a warning: the sum is finite iff every value
            # is, unless it overflows; then check them one by one.
            if not math.isfinite(sum(values)) and not all(map(math.isfinite, values)):
                raise ValueError(f"action must be finite (no NaN or inf), got {a}")
            # Every value within the smallest limit: nothing to clip.
            self._within_limits = max(values) <= self._min_limit and min(values) >= -self._min_limit
        else:
            verdict = kernels.scan_actions(a, self._min_limit)
            if verdict == kernels.ACTIONS_NONFINITE:
                raise ValueError(f"action must be finite (no NaN or inf), got {a}")
            self._within_limits = verdict == kernels.ACTIONS_WITHIN
        return a

    # ------------------------------------------------------------------ divergence
    def _diverge(self, i: int, reason: str) -> None:
        """Copy i's episode ended (``reason``: a fault, or its task's termination)."""
        self.diverged[i] = True
        self.reasons[i] = reason
        self.n_diverged += 1

    def _fault(self, i: int, reason: str) -> None:
        """Copy i's simulation failed in this step (``reason``: "mujoco_warning",
        "nonfinite_observation"): it ends whatever its task says, and the task sees the fault."""
        self._diverge(i, reason)
        self.fault[i] = True
        self.any_fault = True

    def _clear_faults(self) -> None:
        """At the start of a step: no copy has faulted in it yet."""
        if self.any_fault:
            self.fault[:] = False
            self.any_fault = False

    def _mark_stepped(self, skip: np.ndarray | None) -> bool:
        """Set ``self.stepped`` (N,) to the copies this step advances: every copy that has not
        ended and is not in ``skip`` (a mask, or None). True when that is every copy."""
        stepped = self.stepped
        everyone = self.n_diverged == 0 and skip is None
        if everyone:
            if not self._all_stepped:
                stepped[:] = True
                self._all_stepped = True
        else:
            np.logical_not(self.diverged, out=stepped)
            if skip is not None:
                stepped &= ~skip
            self._all_stepped = False
        return everyone

    def end(self, rows: Any, reasons: Any) -> None:
        """The task ended copies ``rows`` (indices; ``reasons`` one str each, e.g. "theta_limit"):
        they are not stepped again until reset (the vector env's held copies with hold_ended)."""
        for i, reason in zip(rows, reasons, strict=True):
            self._diverge(int(i), reason)

    # ------------------------------------------------------------------ clocks
    def times(self) -> np.ndarray:
        """Simulation time of each copy, s, shape (N,) (see :meth:`time_of`)."""
        return np.array([self.time_of(i) for i in range(self.num)])

    def time_of(self, i: int) -> float:
        """Simulation time of copy i, s: its clock, or at a MuJoCo-warning fault the fault's
        time (MuJoCo resets its clock there)."""
        return float(self.fault_time[i]) if self.reasons[i] == "mujoco_warning" else self.clock(i)

    def gravity(self) -> float:
        """m/s² (MuJoCo's option, along −z)."""
        return float(-self.model.opt.gravity[2]) or GRAVITY

    # ------------------------------------------------------------------ pickling
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for attr in self._VIEWS:
            state.pop(attr, None)
        for attr in _DATA_LISTS:  # each MjData as its arrays: MuJoCo would pickle the model with each
            if attr in state:
                state[attr] = [data_state(d) for d in state[attr]]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._restore_datas()
        self._bind_views()

    def _restore_datas(self) -> None:
        """After unpickling: each MjData rebuilt on the one shared model from its arrays."""
        for attr in _DATA_LISTS:
            saved = self.__dict__.get(attr)
            if saved and isinstance(saved[0], dict):
                setattr(self, attr, [restore_data(self.model, arrays) for arrays in saved])


def _check_real_objects(raw: np.ndarray) -> None:
    """TypeError unless every entry of the object array ``raw`` is a real number (a Python or
    numpy int, float or bool; not a string, bytes, complex or anything else)."""
    for value in raw.flat:
        if isinstance(value, (str, bytes, complex, np.complexfloating)) or not isinstance(
                value, (numbers.Real, np.bool_, np.number)):
            raise TypeError(f"entry {value!r} is not a real number")


# The cores' lists of MjData (one per copy; the rollout backend's per-thread scratch ones).
_DATA_LISTS = ("datas", "_thread_datas")


@functools.cache
def _data_fields(names: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(n for n in names if not n.startswith("_"))


def data_state(d: mujoco.MjData) -> dict[str, Any]:
    """Every array of ``d`` by name (copies; the model is not included), its time and its
    warning counters: what :func:`restore_data` needs to continue the simulation bit for bit.
    MuJoCo's own pickle of an MjData carries a copy of its model (megabytes with textures)."""
    arrays: dict[str, Any] = {"time": d.time, "warning.number": d.warning.number.copy(),
                              "warning.lastinfo": d.warning.lastinfo.copy()}
    for name in _data_fields(tuple(dir(d))):
        if name == "plugin_data":  # pointers into this process's plugin instances
            continue
        value = getattr(d, name)
        if isinstance(value, np.ndarray):
            arrays[name] = value.copy()
    return arrays


def restore_data(model: mujoco.MjModel, arrays: dict[str, Any]) -> mujoco.MjData:
    """A new MjData of ``model`` holding :func:`data_state`'s arrays. The arrays sized by the last
    step's contacts and constraints (MuJoCo's arena) are skipped: every step recomputes them."""
    d = mujoco.MjData(model)
    d.time = arrays["time"]
    d.warning.number[:] = arrays["warning.number"]
    d.warning.lastinfo[:] = arrays["warning.lastinfo"]
    for name, value in arrays.items():
        if "." in name or name == "time":
            continue
        target = getattr(d, name)
        if target.shape == value.shape:
            target[...] = value
    return d
