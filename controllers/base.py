"""The controller interface shared by PD, AFC-CA and computed torque, and the outer loop eq. (2)–(4).

Every controller is a policy:

* ``ctrl = XController.from_env(env_or_plant, **params)`` builds it from what the environment
  publishes (:class:`biped_env.model.plant.PlantConstants`), never from ``MjData``;
* ``ctrl.reset()`` clears its internal state (call it at every ``env.reset``);
* ``action = ctrl(obs)`` maps an observation dict to the env action (joint torques, N·m).

The laws are written **batch-native**: every observation array may carry a leading batch
dimension, shape (N, 5) instead of (5,), and the scalar gains (Kp, Kd, K_in, filter constant) may
be arrays of shape (N,), one value per configuration, so that one controller drives N environments
of a vector env at once. The single-env case is the N-less one. Parameters live in frozen
dataclasses whose ``__post_init__`` raises ValueError naming the invalid field.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import operator
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from biped_env.model.plant import PlantConstants, plant_constants
from controllers import kernels

__all__ = ["Controller", "Gain", "ImpactHold", "OuterLoopParams", "RELABEL", "as_gain", "column", "get_obs",
           "get_obs_many"]

# A gain is one number, or an array of shape (N,) with one value per batch member.
Gain = float | np.ndarray

# Default PD bandwidth λ (1/s), section 4: Kp = λ² = 900 /s², Kd = 2λ = 60 /s (eq. 3–4).
DEFAULT_BANDWIDTH = 30.0


def as_gain(name: str, value: Any, *, positive: bool = True, allow_zero: bool = False) -> Gain:
    """Validate a gain: a finite number or a 1-D array of them (one per batch member).

    Returns a float or a read-only float64 array. Raises ValueError naming ``name``.
    """
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a number or a 1-D array of numbers, got {value!r}")
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a number or a 1-D array of numbers, got {value!r}") from err
    if array.ndim > 1 or array.size == 0:
        raise ValueError(f"{name} must be a number or a 1-D array (one value per batch member), "
                         f"got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive:
        bad = array < 0 if allow_zero else array <= 0
        if bad.any():
            raise ValueError(f"{name} must be {'non-negative' if allow_zero else 'positive'}, got {value!r}")
    if array.ndim == 0:
        return float(array)
    array = array.copy()
    array.flags.writeable = False
    return array


def column(gain: Gain) -> Gain:
    """A gain shaped to broadcast against (N, 5) arrays: (N,) → (N, 1); a float is unchanged."""
    return gain[:, None] if isinstance(gain, np.ndarray) else gain


_FLOAT64 = np.dtype(np.float64)
_IS_NDARRAY = functools.partial(operator.is_, np.ndarray)
_IS_FLOAT64 = functools.partial(operator.is_, _FLOAT64)
_DTYPE, _SHAPE, _LAST = operator.attrgetter("dtype"), operator.attrgetter("shape"), operator.itemgetter(-1)


def get_obs(obs: Mapping[str, Any], key: str, n: int) -> np.ndarray:
    """``obs[key]`` as float64 of shape (..., n); KeyError/ValueError naming ``key``."""
    try:
        value = obs[key]
    except KeyError:
        raise KeyError(f"observation lacks the key {key!r}") from None
    except (TypeError, IndexError) as err:
        raise ValueError(f"observation must be a dict of arrays (needs {key!r}), got {type(obs).__name__}") \
            from err
    if type(value) is np.ndarray and value.dtype is _FLOAT64 and value.ndim and value.shape[-1] == n:
        return value  # what the envs give: no conversion, no copy
    array = np.asarray(value, dtype=np.float64)
    if array.ndim == 0 or array.shape[-1] != n:
        raise ValueError(f"observation[{key!r}] must have shape (..., {n}), got {array.shape}")
    return array


def get_obs_many(obs: Mapping[str, Any], keys: tuple[str, ...], n: int) -> list[np.ndarray]:
    """:func:`get_obs` of several keys, in order (one call on the hot path: float64 arrays of
    the right width pass through unchecked, anything else takes :func:`get_obs`)."""
    try:
        values = list(map(obs.__getitem__, keys))
        # (the checks of get_obs, looped in C: exactly ndarray, float64, last axis n)
        if (all(map(_IS_NDARRAY, map(type, values))) and all(map(_IS_FLOAT64, map(_DTYPE, values)))
                and all(map(n.__eq__, map(_LAST, map(_SHAPE, values))))):
            return values
    except (KeyError, TypeError, IndexError, AttributeError):
        pass
    return [get_obs(obs, key, n) for key in keys]  # converts, or raises the error naming the key


OUTER_LOOP_KEYS = ("theta", "theta_dot", "theta_ref", "theta_dot_ref", "theta_ddot_ref")


@dataclasses.dataclass(frozen=True)
class OuterLoopParams:
    """The PD outer loop of eq. (2)–(4).

    Attributes:
      bandwidth: λ (1/s); Kp = λ² (eq. 4) and Kd = 2λ (eq. 3), critically damped. Section 4: 30/s.
      kp: overrides Kp (1/s²) when given.
      kd: overrides Kd (1/s) when given.
    """

    bandwidth: Gain = DEFAULT_BANDWIDTH
    kp: Gain | None = None
    kd: Gain | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "bandwidth", as_gain("bandwidth", self.bandwidth))
        for name in ("kp", "kd"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, as_gain(name, value, allow_zero=True))

    @property
    def gain_p(self) -> Gain:
        """Kp (1/s²): λ² (eq. 4) unless overridden."""
        return self.bandwidth**2 if self.kp is None else self.kp

    @property
    def gain_d(self) -> Gain:
        """Kd (1/s): 2λ (eq. 3) unless overridden."""
        return 2.0 * self.bandwidth if self.kd is None else self.kd


class Controller:
    """Base class: holds the plant constants and the outer loop; subclasses implement ``axis_torque``
    or their own ``__call__`` (PD and AFC-CA: one call of their law in :mod:`controllers.kernels`).

    Attributes:
      plant: the PlantConstants the controller was built from.
      params: the frozen parameter dataclass.
    """

    params_type: ClassVar[type] = OuterLoopParams

    def __init__(self, plant: PlantConstants, params: Any = None) -> None:
        if not isinstance(plant, PlantConstants):
            raise TypeError(f"plant must be a PlantConstants, got {type(plant).__name__}")
        if params is None:
            params = self.params_type()
        if not isinstance(params, self.params_type):
            raise TypeError(f"params must be a {self.params_type.__name__}, got {type(params).__name__}")
        self.plant = plant
        self.params = params
        self.n = plant.n_axes
        self.reset()

    @classmethod
    def from_env(cls, env_or_plant: object, **params: Any) -> Controller:
        """Build the controller from an env (wrapped or not) or a PlantConstants.

        ``params`` are the fields of ``cls.params_type``; an unknown name raises TypeError.
        """
        plant = plant_constants(env_or_plant)
        names = {field.name for field in dataclasses.fields(cls.params_type)}
        unknown = sorted(set(params) - names)
        if unknown:
            raise TypeError(f"{cls.__name__}: unrecognized parameters {unknown}; valid: {sorted(names)}")
        return cls(plant, cls.params_type(**params))

    def reset(self) -> None:
        """Clear the internal state (none in the base class)."""

    def auxiliary_acceleration(self, obs: Mapping[str, Any]) -> np.ndarray:
        """a = θ̈̄ + Kd(θ̇̄ − θ̇) + Kp(θ̄ − θ) (rad/s²), eq. (2) (:func:`controllers.kernels.outer_loop`);
        shape: the observation's batch shape broadcast with the gains', (..., n)."""
        values, shape = self.law_inputs(obs, OUTER_LOOP_KEYS)
        rows = values[0].reshape(-1, self.n)
        a = np.empty(rows.shape)
        kernels.outer_loop(rows, *(v.reshape(rows.shape) for v in values[1:]), self.packed_gains(shape), a)
        return a.reshape(shape)

    def law_inputs(self, obs: Mapping[str, Any], keys: tuple[str, ...],
                   columns: tuple[str, ...] = ()) -> tuple[list[np.ndarray], tuple[int, ...]]:
        """The observation arrays ``keys`` (…, n) and ``columns`` (…, 1) as the laws of
        :mod:`controllers.kernels` take them, and the batch shape (…, n) they and the gains
        broadcast to. The input validation: KeyError/ValueError naming the observation key, or
        ValueError where the observation's batch and the gains' do not broadcast.

        The arrays are float64 (converted where not) and broadcast to that shape: one observation
        (n,) stays (n,); anything with a batch becomes rows (rows, n) (and (rows, 1))."""
        values = get_obs_many(obs, keys, self.n)  # float64, last axis n, or the error naming the key
        extra = [get_obs(obs, key, 1) for key in columns]
        try:
            shape = np.broadcast_shapes(*map(_SHAPE, values), *(v.shape[:-1] + (self.n,) for v in extra),
                                        self._gain_shape)
        except ValueError:
            shapes = {key: v.shape for key, v in zip(keys + columns, values + extra, strict=True)}
            raise ValueError(f"the observation's arrays {shapes} and the gains (batch shape "
                             f"{self._gain_shape}) do not broadcast to one batch") from None
        if len(shape) == 1:
            return [v if v.shape == shape else np.broadcast_to(v, shape) for v in values] + extra, shape
        rows = (math.prod(shape[:-1]), self.n)
        arrays = [np.broadcast_to(v, shape).reshape(rows) for v in values]
        arrays += [np.broadcast_to(v, shape[:-1] + (1,)).reshape(rows[0], 1) for v in extra]
        return arrays, shape

    def _gains(self) -> tuple[Gain, ...]:
        """The element-wise gains the laws read: Kp, Kd, then :meth:`_gains_to_shape`'s."""
        return (self._kp, self._kd, *self._gains_to_shape())

    @functools.cached_property
    def _gain_shape(self) -> tuple[int, ...]:
        """The shape the gains broadcast to: (n,), or (N, n) for a batch of N configurations."""
        return np.broadcast_shapes((self.n,), *(np.shape(g) for g in self._gains()))

    def _gains_to_shape(self) -> tuple[Gain, ...]:
        """Further gains the laws read element-wise (none here)."""
        return ()

    @functools.cached_property
    def _kp(self) -> Gain:
        return column(self.params.gain_p)  # Kp = λ² (eq. 4), shaped for a batch

    @functools.cached_property
    def _kd(self) -> Gain:
        return column(self.params.gain_d)  # Kd = 2λ (eq. 3), shaped for a batch

    def packed_gains(self, shape: tuple[int, ...]) -> np.ndarray:
        """The element-wise gains (Kp, Kd, then those of :meth:`_gains_to_shape`) broadcast to
        observations of ``shape`` (…, n) and stacked into one read-only (G, rows, n) array for the
        laws of :mod:`controllers.kernels` (rows: the product of the batch dimensions, 1 for
        one observation), once per shape. ValueError where a gain has another batch size."""
        cache = self.__dict__.setdefault("_packed_gains", {})
        packed = cache.get(shape)
        if packed is None:
            rows = (math.prod(shape[:-1]), shape[-1])
            packed = np.stack([np.broadcast_to(g, shape).reshape(rows) for g in self._gains()])
            packed.flags.writeable = False
            cache[shape] = packed
        return packed

    @functools.cached_property
    def _actuated(self) -> np.ndarray:
        """The actuated joints' indices (int64) for the laws of :mod:`controllers.kernels`."""
        return np.array(self.plant.actuated_joints, dtype=np.int64)

    @functools.cached_property
    def _maps(self) -> np.ndarray:
        """The axis map for the laws of :mod:`controllers.kernels`: (0, 0, 0) for a serial chain
        (running sums), else (2, n, n) [A, A⁻ᵀ]."""
        axes = self.plant.axes
        if axes.chain:
            return np.zeros((0, 0, 0))
        return np.stack([axes.matrix, np.linalg.inv(axes.matrix).T])

    def action(self, axis_torque: np.ndarray) -> np.ndarray:
        """The env action (joint torques, N·m, shape (..., n_actions)) for axis torques T: u = Aᵀ·T."""
        return np.ascontiguousarray(self.plant.action_from_axis_torque(axis_torque), dtype=np.float64)

    def __call__(self, obs: Mapping[str, Any]) -> np.ndarray:
        """The action for ``obs``: u = Aᵀ·T of :meth:`axis_torque`."""
        return self.action(self.axis_torque(obs))

    def axis_torque(self, obs: Mapping[str, Any]) -> np.ndarray:
        """T (N·m on the axes), shape (..., n): the control law (subclasses)."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.params})"


def check_choice(name: str, value: Any, choices: tuple[str, ...]) -> None:
    """ValueError naming ``name`` unless ``value`` is one of ``choices``."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}")


def time_constant_factor(dt: float, tau: Gain) -> Gain:
    """β = 1 − exp(−Δt/τ): the exact discretisation of a first-order low-pass at period Δt."""
    if isinstance(tau, np.ndarray):
        return -np.expm1(-dt / tau)
    return -math.expm1(-dt / tau)


# The walking env (Biped5Walk-v0) swaps the legs at every touchdown, and the axes with them:
# θ⁺ = (θ5, θ4, θ3, θ2, θ1)⁻. An axis quantity a controller keeps across a touchdown is relabelled
# by this index.
RELABEL = (4, 3, 2, 1, 0)


class ImpactHold:
    """The walking outer loop's touchdown bookkeeping, shared by controllers that keep state.

    The law (:func:`controllers.kernels.afc_step`) reads what the walking env publishes,
    ``obs["stance"]`` (0/1) and ``obs["time_in_step"]`` (s since the last touchdown), and tells,
    per batch member, whether the stance leg swapped since the last call and whether the member
    is within ``hold`` s after a touchdown (not after a reset); it keeps its state here.

    Attributes:
      hold: s, the window after a touchdown (0 = none).
      state: None before the first call after a reset, then one (2, N) float64 array (N = 1
        for one env): the stance leg of each member at the last call, and whether it has landed
        since its reset (0/1); the law updates it in place.
    """

    def __init__(self, hold: float) -> None:
        self.hold = float(hold)
        self.reset()

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Forget the touchdown history (of all members, or of those in ``mask``)."""
        if mask is None or getattr(self, "state", None) is None:
            self.state: np.ndarray | None = None
            return
        rows = np.asarray(mask, dtype=bool)
        self.state = np.where(rows, 0.0, self.state)  # a reset starts on leg 0, not landed


def applied_axis_torque(plant: PlantConstants, action: np.ndarray) -> np.ndarray:
    """The axis torques T = A⁻ᵀ·u (N·m, shape (..., 5)) the motors apply for ``action``.

    ``action`` (N·m, shape (..., n_actions)) is clipped to the published limits
    (``plant.torque_limit``, the action bounds the env clips to); a passive joint applies 0.
    What an observer-based controller that trusts its own command (DOB, ADRC) knows it applied.
    """
    joint = np.zeros(action.shape[:-1] + (plant.n_axes,))
    joint[..., list(plant.actuated_joints)] = np.clip(action, -plant.torque_limit, plant.torque_limit)
    return plant.axis_torque_from_joint(joint)
