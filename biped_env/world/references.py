"""Reference trajectories θ̄(t), θ̇̄(t), θ̈̄(t) on the paper's axes (rad, rad/s, rad/s²).

A reference is any object with ``__call__(t) -> (theta, theta_dot, theta_ddot)``, each of shape
(5,). The paper's experiment (section 4) is a step at t = 0 from the home pose θ = 0 to
:data:`PAPER_TARGET` (:class:`StepReference`, the env's default).

Other documented options for the env's ``reference=``: :class:`MinimumJerk` (a smooth, quintic
move to the target over a given time: what a real robot is asked to do, since a step demands
an unbounded acceleration and, through Kp, a torque kick at t = 0), :class:`SinusoidReference`,
a 5-sequence (a step to that target) or any object with the call signature above.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Reference", "StepReference", "SinusoidReference", "MinimumJerk", "PAPER_TARGET",
           "as_reference", "times_evaluator"]

# θ̄1…θ̄5 of section 4 (rad).
PAPER_TARGET = (0.385, 0.370, 0.100, 0.260, 0.050)


@runtime_checkable
class Reference(Protocol):
    """θ̄, θ̇̄, θ̈̄ at time t (s). Returned arrays may be reused: copy them to keep them."""

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


def _vector5(name: str, value: object) -> np.ndarray:
    try:
        array = np.asarray(value)
        if array.dtype.kind not in "iufO":  # bools and strings are not angles
            raise TypeError(f"dtype {array.dtype}")
        array = array.astype(np.float64)
    except (TypeError, ValueError) as err:
        raise TypeError(f"{name} must be a sequence of 5 numbers, got {value!r}") from err
    if array.shape != (5,):
        raise ValueError(f"{name} must have 5 elements (one per axis), got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite, got {array}")
    return array


class StepReference:
    """θ̄ = ``target`` for t ≥ 0 (a step at t = 0 from the home pose); θ̇̄ = θ̈̄ = 0."""

    # The env writes a constant reference once per episode instead of every step.
    constant = True

    def __init__(self, target: Sequence[float] = PAPER_TARGET) -> None:
        self.target = _vector5("reference", target)
        self.target.flags.writeable = False
        self._zero = np.zeros(5)
        self._zero.flags.writeable = False

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.target, self._zero, self._zero


class SinusoidReference:
    """θ̄ = offset + amplitude·sin(2π·frequency·t) per axis, with its exact derivatives."""

    def __init__(self, amplitude: Sequence[float] = (0.1,) * 5,
                 frequency: float = 1.0, offset: Sequence[float] = PAPER_TARGET) -> None:
        self.amplitude = _vector5("amplitude", amplitude)
        self.offset = _vector5("offset", offset)
        if isinstance(frequency, bool) or not isinstance(frequency, (int, float)) or frequency <= 0:
            raise ValueError(f"frequency must be a positive number, got {frequency!r}")
        self.omega = 2.0 * math.pi * float(frequency)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, c = math.sin(self.omega * t), math.cos(self.omega * t)
        return (
            self.offset + self.amplitude * s,
            self.amplitude * self.omega * c,
            -self.amplitude * self.omega**2 * s,
        )


def _minimum_jerk(s, T):
    """p(s), p'(s)/T and p''(s)/T² of the minimum-jerk quintic (floats or arrays, element-wise:
    the same operations either way)."""
    s2 = s * s
    p = s2 * s * (10.0 + s * (-15.0 + 6.0 * s))
    dp = s2 * (30.0 + s * (-60.0 + 30.0 * s)) / T
    ddp = s * (60.0 + s * (-180.0 + 120.0 * s)) / (T * T)
    return p, dp, ddp


class MinimumJerk:
    """A minimum-jerk move from ``start`` (default the home pose θ = 0) to ``target`` over
    ``duration`` s, starting at t = 0, then holding ``target``. Exact derivatives:

        s = t/T,  p(s) = 10s³ − 15s⁴ + 6s⁵            (Flash & Hogan 1985: the quintic with
        θ̄  = θ₀ + (θ_T − θ₀)·p(s)                      zero velocity and acceleration at both
        θ̇̄  = (θ_T − θ₀)·(30s² − 60s³ + 30s⁴)/T          ends, minimising ∫ jerk² dt)
        θ̈̄  = (θ_T − θ₀)·(60s − 180s² + 120s³)/T²

    Peak rate 1.875·|Δθ|/T at s = ½; peak acceleration (10/√3)·|Δθ|/T² ≈ 5.77·|Δθ|/T² at
    s = ½ ∓ √3/6. Before t = 0: ``start``; after ``duration``: ``target``, at rest.
    """

    def __init__(self, target: Sequence[float] = PAPER_TARGET, duration: float = 0.5,
                 start: Sequence[float] = (0.0,) * 5) -> None:
        self.target = _vector5("target", target)
        self.start = _vector5("start", start)
        if (isinstance(duration, bool) or not isinstance(duration, (int, float, np.integer, np.floating))
                or not math.isfinite(duration) or duration <= 0):
            raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
        self.duration = float(duration)
        self._delta = self.target - self.start
        self._zero = np.zeros(5)
        for array in (self.target, self.start, self._delta, self._zero):
            array.flags.writeable = False

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if t <= 0.0:
            return self.start, self._zero, self._zero
        if t >= self.duration:
            return self.target, self._zero, self._zero
        p, dp, ddp = _minimum_jerk(t / self.duration, self.duration)
        d = self._delta
        return self.start + d * p, d * dp, d * ddp

    def at_times(self, times: np.ndarray) -> np.ndarray:
        """(θ̄, θ̇̄, θ̈̄) at each of ``times`` (s, shape (M,)) as rows (M, 15): the values of
        :meth:`__call__` to the bit (the same operations, element-wise), for a batch whose copies'
        clocks differ."""
        times = np.asarray(times, dtype=np.float64)
        T = self.duration
        p, dp, ddp = _minimum_jerk(times / T, T)
        d = self._delta
        out = np.empty((len(times), 15))
        np.add(self.start, d * p[:, None], out=out[:, :5])
        np.multiply(d, dp[:, None], out=out[:, 5:10])
        np.multiply(d, ddp[:, None], out=out[:, 10:])
        before, after = times <= 0.0, times >= T
        if before.any():
            out[before] = np.concatenate([self.start, self._zero, self._zero])
        if after.any():
            out[after] = np.concatenate([self.target, self._zero, self._zero])
        return out


def times_evaluator(reference: object) -> Callable[[np.ndarray], np.ndarray] | None:
    """``reference.at_times`` (θ̄ rows at many clocks in one call) where it evaluates the same
    ``__call__`` it came with; None otherwise (no such method, or a subclass that overrides
    ``__call__`` and so must be called clock by clock)."""
    at_times = getattr(reference, "at_times", None)
    if at_times is None:
        return None
    cls = type(reference)
    owner = next((c for c in cls.__mro__ if "at_times" in c.__dict__), None)
    return at_times if owner is not None and cls.__call__ is owner.__dict__.get("__call__") else None


def as_reference(value: object) -> Reference:
    """A Reference from a Reference, a 5-sequence (a step target) or None (the paper's step)."""
    if value is None:
        return StepReference()
    if isinstance(value, Reference) and not isinstance(value, (list, tuple, np.ndarray)):
        return value
    return StepReference(value)
