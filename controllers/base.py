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
    (the numpy law; PD and AFC-CA also a compiled ``_compiled_call``) or their own ``__call__``.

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
        """a = θ̈̄ + Kd(θ̇̄ − θ̇) + Kp(θ̄ − θ) (rad/s²), eq. (2); shape (..., 5)."""
        theta, theta_dot, ref, ref_dot, ref_ddot = get_obs_many(obs, OUTER_LOOP_KEYS, self.n)
        kp, kd = self.shaped_gains(theta.shape)[:2]
        a = np.subtract(ref_dot, theta_dot)
        a = np.multiply(kd, a, out=a) if a.shape == kd.shape else kd * a
        a += ref_ddot  # (a has the broadcast shape of the gains and the observation)
        position = np.subtract(ref, theta)
        position = np.multiply(kp, position, out=position) if position.shape == kp.shape else kp * position
        return np.add(a, position)  # eq. (2)

    def shaped_gains(self, shape: tuple[int, ...]) -> tuple[np.ndarray, ...]:
        """The element-wise gains (Kp, Kd, then those of :meth:`_gains_to_shape`) broadcast to
        observation arrays of ``shape`` and materialised, once per shape: a product of two arrays
        of one shape is numpy's fastest path (same values as the broadcast product)."""
        cache = self.__dict__.setdefault("_shaped_gains", {})
        gains = cache.get(shape)
        if gains is None:
            gains = tuple(np.array(np.broadcast_to(g, np.broadcast_shapes(np.shape(g), shape)))
                          for g in (self._kp, self._kd, *self._gains_to_shape()))
            cache[shape] = gains
        return gains

    def _gains_to_shape(self) -> tuple[Gain, ...]:
        """Further gains :meth:`shaped_gains` materialises (none here)."""
        return ()

    @functools.cached_property
    def _kp(self) -> Gain:
        return column(self.params.gain_p)  # Kp = λ² (eq. 4), shaped for a batch

    @functools.cached_property
    def _kd(self) -> Gain:
        return column(self.params.gain_d)  # Kd = 2λ (eq. 3), shaped for a batch

    def packed_gains(self, rows: int) -> np.ndarray | None:
        """:meth:`shaped_gains` for ``rows`` observation rows of five axes, stacked into one
        read-only (G, rows, 5) array for the compiled laws (:mod:`controllers.kernels`), once per
        row count; None where a gain has another batch size (a batch of gains on one
        observation, or a mismatch: the numpy path broadcasts it or raises)."""
        cache = self.__dict__.setdefault("_packed_gains", {})
        if rows in cache:
            return cache[rows]
        shape = (rows, 5)
        try:
            gains = self.shaped_gains(shape)
        except ValueError:  # gains of another batch size
            gains = ()
        packed = None
        if gains and all(map(shape.__eq__, map(_SHAPE, gains))):
            packed = np.stack(gains)
            packed.flags.writeable = False
        cache[rows] = packed
        return packed

    @functools.cached_property
    def _actuated(self) -> np.ndarray | None:
        """The actuated joints' indices (int64) for the kernels, or None where the axis map is
        not a serial chain (the kernels' u = Aᵀ·T is the chain's running sum)."""
        if not self.plant.axes.chain or self.n != 5:
            return None
        return np.array(self.plant.actuated_joints, dtype=np.int64)

    def action(self, axis_torque: np.ndarray) -> np.ndarray:
        """The env action (joint torques, N·m, shape (..., n_actions)) for axis torques T: u = Aᵀ·T."""
        return np.ascontiguousarray(self.plant.action_from_axis_torque(axis_torque), dtype=np.float64)

    # The law a compiled call computes (set by PD and AFC-CA to their own axis_torque): a subclass
    # that overrides axis_torque takes the numpy path with its own law.
    _compiled_axis_torque: ClassVar[Any] = None

    def __call__(self, obs: Mapping[str, Any]) -> np.ndarray:
        """The action for ``obs``: one compiled call where the controller has one and it takes
        these observations (:meth:`_compiled_call`), else u = Aᵀ·T of :meth:`axis_torque`."""
        if self._compiled:
            action = self._compiled_call(obs)
            if action is not None:
                return action
        return self.action(self.axis_torque(obs))

    @functools.cached_property
    def _compiled(self) -> bool:
        """Whether calls try :meth:`_compiled_call`: a serial chain and the law it computes."""
        law = type(self)._compiled_axis_torque
        return law is not None and self._actuated is not None and type(self).axis_torque is law

    def _compiled_call(self, obs: Mapping[str, Any]) -> np.ndarray | None:
        """The action in one compiled call, or None (nothing changed) for what the kernel does
        not take: the numpy path then computes it or raises the error that names the key."""
        return None

    def axis_torque(self, obs: Mapping[str, Any]) -> np.ndarray:
        """T (N·m on the axes), shape (..., 5): the control law (subclasses)."""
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

    It reads what the walking env publishes, ``obs["stance"]`` (0/1) and ``obs["time_in_step"]``
    (s since the last touchdown), and tells, per batch member, whether the stance leg swapped
    since the last call and whether the member is within ``hold`` s after a touchdown (not after
    a reset). The pinned env has no such keys: :meth:`update` is then never called.

    Args:
      hold: s, the window after a touchdown (0 = none).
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

    def update(self, obs: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        """(swapped, holding): bool arrays of the batch shape.

        The state (attribute ``state``) is one (2, N) float64 array, N = 1 for one env: the stance
        leg of each member at the last call, and whether it has landed since its reset (0/1);
        None before the first call. The compiled AFC-CA law updates the same array in place
        (:func:`controllers.kernels.afc_step`)."""
        stance = np.asarray(obs["stance"], dtype=np.float64)[..., 0]
        time_in_step = np.asarray(obs["time_in_step"], dtype=np.float64)[..., 0]
        flat = stance.reshape(-1)
        if self.state is None or self.state.shape[1:] != flat.shape:
            swapped = np.zeros(flat.shape, dtype=bool)
            landed = swapped
        else:
            swapped = flat != self.state[0]
            landed = (self.state[1] != 0.0) | swapped
        self.state = np.stack([flat, landed.astype(np.float64)])
        holding = landed & (time_in_step.reshape(-1) < self.hold)
        return swapped.reshape(stance.shape), holding.reshape(stance.shape)


def applied_axis_torque(plant: PlantConstants, action: np.ndarray) -> np.ndarray:
    """The axis torques T = A⁻ᵀ·u (N·m, shape (..., 5)) the motors apply for ``action``.

    ``action`` (N·m, shape (..., n_actions)) is clipped to the published limits
    (``plant.torque_limit``, the action bounds the env clips to); a passive joint applies 0.
    What an observer-based controller that trusts its own command (DOB, ADRC) knows it applied.
    """
    joint = np.zeros(action.shape[:-1] + (plant.n_axes,))
    joint[..., list(plant.actuated_joints)] = np.clip(action, -plant.torque_limit, plant.torque_limit)
    return plant.axis_torque_from_joint(joint)
