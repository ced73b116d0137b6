"""External disturbances: generalized torques on the paper's axes, or a push on the torso.

Every disturbance answers, at the start time t of a control step (held for that step):

* ``axis_torque(t)``: torques on the axes θ1…θ5 (N·m), shape (5,); the env applies them to the
  joints as u = Aᵀ·d (NOTES.md §1);
* ``torso_force(t)``: a force on the torso's centre of mass (N, world frame, (fx, fy, fz)),
  or None.

The paper's disturbance (section 4) is :func:`paper_disturbance`: pulses of 50 N·m on every axis,
period 0.5 s, on for 10 % of each period, from t = 0. Random disturbances draw from a generator
that the env passes to ``reset`` (derived from its seeded ``np_random``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "Disturbance",
    "PulseTrain",
    "StepDisturbance",
    "Sinusoid",
    "BandLimitedNoise",
    "TorsoPush",
    "TorsoImpulse",
    "Combined",
    "paper_disturbance",
]

N_AXES = 5
# Tolerance on the phase of periodic disturbances (fraction of a period), so that a pulse
# edge that falls exactly on a control sample is not moved by one sample by rounding.
_PHASE_EPS = 1e-9
# constant_until() stops this fraction of a period short of an edge (well clear of _PHASE_EPS).
_EDGE_MARGIN = 1e-6


def _number(name: str, value: object, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and value <= 0:
        raise ValueError(f"{name} must be positive, got {value!r}")
    if nonneg and value < 0:
        raise ValueError(f"{name} must be non-negative, got {value!r}")
    return value


def _axis_mask(axes: Sequence[int] | None) -> np.ndarray:
    """A 0/1 vector over the five axes (0-based indices; None = all)."""
    mask = np.zeros(N_AXES)
    if axes is None:
        mask[:] = 1.0
        return mask
    for axis in axes:
        if isinstance(axis, bool) or not isinstance(axis, (int, np.integer)) or not 0 <= axis < N_AXES:
            raise ValueError(f"axes must be indices in 0..{N_AXES - 1}, got {axis!r}")
        mask[axis] = 1.0
    return mask


class Disturbance:
    """Base class: no torque, no force. Subclasses override what they produce."""

    def __init__(self) -> None:
        self._zero = np.zeros(N_AXES)

    def reset(self, rng: np.random.Generator, dt: float) -> None:
        """Start of an episode; ``dt`` is the control period (s)."""

    def axis_torque(self, t: float) -> np.ndarray:
        """Torques on the paper's axes at time t (N·m), shape (5,). Do not modify it."""
        return self._zero

    def torso_force(self, t: float) -> np.ndarray | None:
        """Force on the torso's CoM at time t (N, world frame), or None."""
        return None

    def constant_until(self, t: float) -> float:
        """A time (s) before which the output stays what it is at t; the env then skips asking.

        The default promises nothing (returns t). Only deterministic disturbances override it.
        """
        return t

    def observe_phase(self, t: float, step: int, phase: float) -> None:
        """The walking env's gait state at the start of each control step (``Biped5Walk-v0``
        calls it before asking for torques and forces): time t (s), the number of touchdowns
        since reset ``step`` and the phase s of the current step. A no-op unless a disturbance
        is triggered by the gait (:class:`TorsoImpulse` with ``phase``)."""


class _Timed(Disturbance):
    def __init__(self, amplitude: float, axes: Sequence[int] | None, start: float) -> None:
        super().__init__()
        self.amplitude = _number("amplitude", amplitude)
        self.start = _number("start", start, nonneg=True)
        self.axes = None if axes is None else tuple(int(a) for a in axes)
        self._on = self.amplitude * _axis_mask(axes)


class PulseTrain(_Timed):
    """Rectangular pulses: ``amplitude`` N·m for ``duty``·``period`` s of every period.

    Args:
      amplitude: N·m on each selected axis.
      period: s.
      duty: fraction of each period the pulse is on, in (0, 1].
      axes: 0-based axis indices (None = all five).
      start: time of the first rising edge, s.
    """

    def __init__(
        self,
        amplitude: float = 50.0,
        period: float = 0.5,
        duty: float = 0.1,
        axes: Sequence[int] | None = None,
        start: float = 0.0,
    ) -> None:
        super().__init__(amplitude, axes, start)
        self.period = _number("period", period, positive=True)
        self.duty = _number("duty", duty)
        if not 0.0 < self.duty <= 1.0:
            raise ValueError(f"duty must be in (0, 1], got {duty!r}")

    def is_on(self, t: float) -> bool:
        """Whether the pulse is on at time t (s)."""
        if t < self.start - _PHASE_EPS * self.period:
            return False
        cycles = (t - self.start) / self.period
        phase = cycles - math.floor(cycles + _PHASE_EPS)
        return phase < self.duty - _PHASE_EPS

    def axis_torque(self, t: float) -> np.ndarray:
        return self._on if self.is_on(t) else self._zero

    def constant_until(self, t: float) -> float:
        """Just before the next edge (rising or falling) after t."""
        if t < self.start:
            edge = self.start
        else:
            cycle = math.floor((t - self.start) / self.period + _PHASE_EPS)
            rise = self.start + cycle * self.period
            fall = rise + self.duty * self.period
            edge = fall if self.is_on(t) else rise + self.period
        return edge - _EDGE_MARGIN * self.period


class PulseBatch:
    """Many PulseTrains evaluated at once (the batched env's fast path for pulse sweeps).

    ``on(times)`` gives, for every pulse train, :meth:`PulseTrain.is_on` at its own time with the
    same floating-point operations, so the batch switches on exactly the samples a single env does.
    """

    def __init__(self, pulses: Sequence[PulseTrain]) -> None:
        self.pulses = list(pulses)
        self.start = np.array([p.start for p in self.pulses])
        self.period = np.array([p.period for p in self.pulses])
        self.duty = np.array([p.duty for p in self.pulses])
        self.torque_on = np.array([p._on for p in self.pulses])  # (N, 5), N·m

    def on(self, times: np.ndarray) -> np.ndarray:
        """(N,) bool: which pulses are on at their copies' times (s)."""
        started = times >= self.start - _PHASE_EPS * self.period
        cycles = (times - self.start) / self.period
        phase = cycles - np.floor(cycles + _PHASE_EPS)
        return started & (phase < self.duty - _PHASE_EPS)

    def constant_until(self, times: np.ndarray, on: np.ndarray) -> float:
        """The earliest :meth:`PulseTrain.constant_until` over the copies (s)."""
        return float(self._until(times, on).min())

    def slack(self, times: np.ndarray, on: np.ndarray) -> float:
        """min over the copies of (constant_until − time), s: for how long yet no pulse switches,
        each copy on its own clock (also when the clocks differ, e.g. after a partial reset)."""
        return float((self._until(times, on) - times).min())

    def _until(self, times: np.ndarray, on: np.ndarray) -> np.ndarray:
        """(N,) :meth:`PulseTrain.constant_until` of every copy at its own time (s)."""
        cycle = np.floor((times - self.start) / self.period + _PHASE_EPS)
        rise = self.start + cycle * self.period
        edge = np.where(times < self.start, self.start,
                        np.where(on, rise + self.duty * self.period, rise + self.period))
        return edge - _EDGE_MARGIN * self.period


class StepDisturbance(_Timed):
    """A constant ``amplitude`` N·m on the selected axes from ``start`` s on."""

    def __init__(self, amplitude: float = 50.0, axes: Sequence[int] | None = None,
                 start: float = 0.0) -> None:
        super().__init__(amplitude, axes, start)

    def axis_torque(self, t: float) -> np.ndarray:
        return self._on if t >= self.start else self._zero

    def constant_until(self, t: float) -> float:
        return self.start if t < self.start else math.inf


class Sinusoid(_Timed):
    """``amplitude``·sin(2π·frequency·(t − start)) N·m on the selected axes from ``start`` s."""

    def __init__(self, amplitude: float = 50.0, frequency: float = 2.0,
                 axes: Sequence[int] | None = None, start: float = 0.0) -> None:
        super().__init__(amplitude, axes, start)
        self.frequency = _number("frequency", frequency, positive=True)
        self._out = np.zeros(N_AXES)

    def axis_torque(self, t: float) -> np.ndarray:
        if t < self.start:
            return self._zero
        np.multiply(self._on, math.sin(2.0 * math.pi * self.frequency * (t - self.start)),
                    out=self._out)
        return self._out


class BandLimitedNoise(_Timed):
    """Seeded Gaussian noise low-passed at ``bandwidth`` Hz, rms ``amplitude`` N·m per axis.

    A first-order Gauss–Markov process sampled at the control period:
    x ← a·x + √(1 − a²)·σ·w, a = exp(−2π·bandwidth·Δt), w ~ N(0, 1) from the env's generator,
    started from its stationary distribution at ``reset``.
    """

    def __init__(self, amplitude: float = 20.0, bandwidth: float = 5.0,
                 axes: Sequence[int] | None = None, start: float = 0.0) -> None:
        super().__init__(amplitude, axes, start)
        self.bandwidth = _number("bandwidth", bandwidth, positive=True)
        self._state = np.zeros(N_AXES)
        self._out = np.zeros(N_AXES)
        self._rng: np.random.Generator | None = None
        self._a = 0.0

    def reset(self, rng: np.random.Generator, dt: float) -> None:
        self._rng = np.random.default_rng(rng.integers(2**63))
        self._a = math.exp(-2.0 * math.pi * self.bandwidth * dt)
        self._state[:] = self._rng.standard_normal(N_AXES)

    def axis_torque(self, t: float) -> np.ndarray:
        if self._rng is None:
            raise RuntimeError("BandLimitedNoise.reset(rng, dt) must be called before use")
        self._state *= self._a
        self._state += math.sqrt(1.0 - self._a**2) * self._rng.standard_normal(N_AXES)
        if t < self.start:
            return self._zero
        np.multiply(self._on, self._state, out=self._out)
        return self._out


class TorsoPush(Disturbance):
    """A horizontal push on the torso's CoM: ``force`` N along +x for ``duration`` s.

    Args:
      force: N (negative pushes backwards).
      start: s.
      duration: s.
    """

    def __init__(self, force: float = 200.0, start: float = 0.5, duration: float = 0.1) -> None:
        super().__init__()
        self.force = _number("force", force)
        self.start = _number("start", start, nonneg=True)
        self.duration = _number("duration", duration, positive=True)
        self._vector = np.array([self.force, 0.0, 0.0])

    def torso_force(self, t: float) -> np.ndarray | None:
        if self.start <= t < self.start + self.duration:
            return self._vector
        return None


class TorsoImpulse(Disturbance):
    """A push on the torso's CoM of a given impulse (N·s), at a time or at a phase of the gait.

    The force impulse/duration (N, along +x; negative = backward) acts for ``duration`` s, i.e.
    for round(duration/dt) control steps, so the impulse delivered is exact. It starts either at
    time ``start`` (s) or, for the walking env, in step ``step`` (0 = the first step after reset,
    counted in touchdowns) at the first control step whose phase s reaches ``phase``.

    Args:
      impulse: N·s (+ forward, − backward).
      duration: s (> 0; short against the step period for an impulse-like push).
      start: s; None with ``phase`` given.
      phase: in [0, 1]; None with ``start`` given.
      step: the step in which a phase-triggered push comes (≥ 0).
    """

    def __init__(self, impulse: float = 10.0, duration: float = 0.02, start: float | None = None,
                 phase: float | None = None, step: int = 2) -> None:
        super().__init__()
        self.impulse = _number("impulse", impulse)
        self.duration = _number("duration", duration, positive=True)
        if (start is None) == (phase is None):
            raise ValueError("TorsoImpulse: give exactly one of start (s) and phase (0..1)")
        self.start = None if start is None else _number("start", start, nonneg=True)
        self.phase = None if phase is None else _number("phase", phase, nonneg=True)
        if self.phase is not None and self.phase > 1.0:
            raise ValueError(f"phase must be in [0, 1], got {phase!r}")
        if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or step < 0:
            raise ValueError(f"step must be a non-negative integer, got {step!r}")
        self.step = int(step)
        self._vector = np.array([self.impulse / self.duration, 0.0, 0.0])
        self._t0: float | None = self.start
        self._half_dt = 0.0
        self._end_offset = self.duration

    def reset(self, rng: np.random.Generator, dt: float) -> None:
        steps = max(1, round(self.duration / dt))
        self._vector[0] = self.impulse / (steps * dt)  # exactly ``impulse`` over whole steps
        self._t0 = self.start
        self._half_dt = 0.5 * dt
        self._end_offset = steps * dt - self._half_dt

    def observe_phase(self, t: float, step: int, phase: float) -> None:
        if self._t0 is None and self.phase is not None and step == self.step and phase >= self.phase:
            self._t0 = t

    @property
    def start_time(self) -> float | None:
        """When the push began (s), None before."""
        return self._t0

    def torso_force(self, t: float) -> np.ndarray | None:
        t0 = self._t0
        if t0 is not None and t0 - self._half_dt <= t < t0 + self._end_offset:
            return self._vector
        return None


class Combined(Disturbance):
    """The sum of several disturbances."""

    def __init__(self, *parts: Disturbance) -> None:
        super().__init__()
        for part in parts:
            if not isinstance(part, Disturbance):
                raise TypeError(f"Combined takes Disturbance objects, got {type(part).__name__}")
        self.parts = parts
        self._torque = np.zeros(N_AXES)
        self._force = np.zeros(3)

    def reset(self, rng: np.random.Generator, dt: float) -> None:
        for part in self.parts:
            part.reset(rng, dt)

    def observe_phase(self, t: float, step: int, phase: float) -> None:
        for part in self.parts:
            part.observe_phase(t, step, phase)

    def axis_torque(self, t: float) -> np.ndarray:
        self._torque[:] = 0.0
        for part in self.parts:
            self._torque += part.axis_torque(t)
        return self._torque

    def torso_force(self, t: float) -> np.ndarray | None:
        forces = [f for f in (part.torso_force(t) for part in self.parts) if f is not None]
        if not forces:
            return None
        self._force[:] = 0.0
        for force in forces:
            self._force += force
        return self._force


def paper_disturbance(amplitude: float = 50.0) -> PulseTrain:
    """Section 4: pulses of 50 N·m on all five axes, period 0.5 s, duty 10 %, from t = 0."""
    return PulseTrain(amplitude=amplitude, period=0.5, duty=0.1, axes=None, start=0.0)
