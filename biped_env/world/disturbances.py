"""External disturbances: generalized torques on the paper's axes, or a push on the torso.

Every disturbance answers, at the start time t of a control step (held for that step):

* ``axis_torque(t)``: torques on the axes θ1…θ5 (N·m), shape (5,); the env applies them to the
  joints as u = Aᵀ·d (docs/model.md);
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

from biped_env.model.checks import finite_number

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
        self.amplitude = finite_number("amplitude", amplitude)
        self.start = finite_number("start", start, nonneg=True)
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
        self.period = finite_number("period", period, positive=True)
        self.duty = finite_number("duty", duty)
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
        self.frequency = finite_number("frequency", frequency, positive=True)
        self._out = np.zeros(N_AXES)

    def axis_torque(self, t: float) -> np.ndarray:
        if t < self.start:
            return self._zero
        np.multiply(self._on, math.sin(2.0 * math.pi * self.frequency * (t - self.start)),
                    out=self._out)
        return self._out


class SinusoidBatch:
    """Many :class:`Sinusoid` evaluated at once (the rollout backend's batched path).

    :meth:`advance` gives every copy what its :meth:`Sinusoid.axis_torque` gives at its own time,
    bit for bit: the phase 2π·f·(t − start) with the scalar code's operations in its order
    (numpy's elementwise products and differences round as Python's do), its sine from
    ``math.sin`` copy by copy (numpy's ``sin`` may differ from the C library's in the last bit),
    times the amplitudes. The parameters are read at construction and by :meth:`refresh`.
    """

    def __init__(self, sinusoids: Sequence[Sinusoid]) -> None:
        self.sinusoids = list(sinusoids)
        k = len(self.sinusoids)
        self._omega = np.zeros(k)  # rad/s: 2π·f
        self.start = np.zeros(k)  # s
        self.torque_on = np.zeros((k, N_AXES))  # N·m: the amplitude on the selected axes
        self._late = False  # some copy starts after t = 0
        for j in range(k):
            self.refresh(j)

    def refresh(self, k: int) -> None:
        """Read copy k's frequency, start and amplitude again (after a reset, which may change them)."""
        d = self.sinusoids[k]
        self._omega[k] = 2.0 * math.pi * d.frequency  # (2π·f grouped first, as axis_torque does)
        self.start[k] = d.start
        self.torque_on[k] = d._on
        self._late = bool(self.start.any())

    def advance(self, times: np.ndarray, out: np.ndarray) -> None:
        """Every copy's axis torques (N·m) at its time ``times`` (s) into ``out`` (a row each)."""
        self._torques(times, out, self._omega, self.start, self.torque_on)

    def advance_rows(self, rows: np.ndarray, times: np.ndarray, out: np.ndarray) -> None:
        """:meth:`advance` for copies ``rows`` (indices into the batch); ``times`` and ``out``
        cover ``rows``."""
        self._torques(times, out, self._omega[rows], self.start[rows], self.torque_on[rows])

    def _torques(self, times: np.ndarray, out: np.ndarray, omega: np.ndarray, start: np.ndarray,
                 on: np.ndarray) -> None:
        phase = omega * (times - start)  # rad: (2π·f)·(t − start), axis_torque's order
        sines = np.fromiter(map(math.sin, phase.tolist()), dtype=np.float64, count=len(phase))
        np.multiply(on, sines[:, None], out=out)
        if self._late:
            out[times < start] = 0.0  # (t ≥ 0 ≥ every start otherwise)

    # The batch protocol of NoiseBatch, for a disturbance without state of its own:
    def release(self, k: int) -> None:
        """Nothing to give back (a sinusoid has no state)."""

    def release_all(self) -> None:
        """Nothing to give back."""

    def shares_generator(self, k: int, rng: np.random.Generator) -> list[int]:
        """[]: a sinusoid draws nothing."""
        return []


class BandLimitedNoise(_Timed):
    """Seeded Gaussian noise low-passed at ``bandwidth`` Hz, rms ``amplitude`` N·m per axis.

    A first-order Gauss–Markov process sampled at the control period:
    x ← a·x + √(1 − a²)·σ·w, a = exp(−2π·bandwidth·Δt), w ~ N(0, 1) from the env's generator,
    started from its stationary distribution at ``reset``.
    """

    # The NoiseBatch that holds this process (its state, and normals drawn ahead from its
    # generator) while a batched env steps it, or None. Using the object directly (axis_torque,
    # reset, pickling) takes it back first, so it behaves as if it had drawn step by step.
    _lender: NoiseBatch | None = None

    def __init__(self, amplitude: float = 20.0, bandwidth: float = 5.0,
                 axes: Sequence[int] | None = None, start: float = 0.0) -> None:
        super().__init__(amplitude, axes, start)
        self.bandwidth = finite_number("bandwidth", bandwidth, positive=True)
        self._state = np.zeros(N_AXES)
        self._out = np.zeros(N_AXES)
        self._rng: np.random.Generator | None = None
        self._a = 0.0

    def __getstate__(self) -> dict:
        if self._lender is not None:
            self._lender.give_back(self)
        return self.__dict__

    def reset(self, rng: np.random.Generator, dt: float) -> None:
        if self._lender is not None:
            self._lender.give_back(self)
        self._rng = np.random.default_rng(rng.integers(2**63))
        self._a = math.exp(-2.0 * math.pi * self.bandwidth * dt)
        self._state[:] = self._rng.standard_normal(N_AXES)

    def axis_torque(self, t: float) -> np.ndarray:
        if self._lender is not None:
            self._lender.give_back(self)
        if self._rng is None:
            raise RuntimeError("BandLimitedNoise.reset(rng, dt) must be called before use")
        self._state *= self._a
        self._state += math.sqrt(1.0 - self._a**2) * self._rng.standard_normal(N_AXES)
        if t < self.start:
            return self._zero
        np.multiply(self._on, self._state, out=self._out)
        return self._out


# Control steps of normals a NoiseBatch draws ahead per copy (5 a step: 10 KiB), fewer beyond
# 1638 copies (16 MiB for all copies together), never under _NOISE_MIN_STEPS.
_NOISE_STEPS = 256
_NOISE_BYTES = 16 * 2**20
_NOISE_MIN_STEPS = 16


class NoiseBatch:
    """Many :class:`BandLimitedNoise` processes advanced at once (the rollout backend's batched path).

    Every copy keeps its own generator (its object's; a subclass may seed it otherwise, as
    :class:`biped_env.experiments.SeededNoise` does, as long as no other copy or the env shares
    it). The batch draws each copy's normals ahead, a block of ``steps`` control periods at a
    time: ``Generator.standard_normal`` fills an array in stream order, so 5·k normals at once are
    exactly k calls of ``standard_normal(5)``. Then one Gauss–Markov update for all copies,
    x ← a·x + √(1 − a²)·w, with :meth:`BandLimitedNoise.axis_torque`'s operations in its order:
    the axis torques are bit for bit the objects' own.

    From a copy's first step (after each reset) the batch holds its process: the state x, and
    its generator, ahead of the process by the unused part of the block. :meth:`release` gives
    both back exactly (x written to the object, the generator rewound to the first unused
    normal); the object calls it before any direct use (axis_torque, reset, pickling).

    The held blocks are in step: column ``p`` of every block is the coming step's normals. A copy
    taken on mid-block fills columns p… only, and one that skips a step is released (it is taken
    on again, in step, when it next steps), so all copies refill together, at the block's end.
    """

    def __init__(self, noises: Sequence[BandLimitedNoise], steps: int | None = None) -> None:
        self.noises = list(noises)
        k = len(self.noises)
        if steps is None:
            steps = min(_NOISE_STEPS, max(_NOISE_MIN_STEPS, _NOISE_BYTES // (8 * N_AXES * k)))
        self.steps = int(steps)
        self.start = np.array([d.start for d in self.noises])  # s
        self.torque_on = np.array([d._on for d in self.noises])  # N·m: rms on the selected axes
        self._late = bool(self.start.any())  # some copy starts after t = 0
        self.state = np.zeros((k, N_AXES))  # x of the held copies
        self._a = np.zeros((k, 1))  # a = exp(−2π·bandwidth·Δt) per copy
        self._gain = np.zeros((k, 1))  # √(1 − a²)
        self._tmp = np.zeros((k, N_AXES))
        self._block: np.ndarray | None = None  # (k, steps, 5) normals, allocated at the first step
        self._p = 0  # the coming step's column
        self._gens: list[np.random.Generator | None] = [None] * k  # None: not held
        self._anchors: list[dict | None] = [None] * k  # generator state before the fill
        self._from = [0] * k  # the column the fill began at
        self._free = set(range(k))  # copies not held (their objects own their processes)
        self._slot = {id(d): j for j, d in enumerate(self.noises)}

    # ------------------------------------------------------------------ state
    def __getstate__(self) -> dict:
        self.release_all()  # a pickle holds no normals drawn ahead (nor ids)
        state = self.__dict__.copy()
        del state["_slot"]
        state["_block"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._slot = {id(d): j for j, d in enumerate(self.noises)}

    def refresh(self, k: int) -> None:
        """Read copy k's start and amplitude again (after a reset, which may change them); its
        bandwidth and generator are read when it is next taken on."""
        d = self.noises[k]
        self.start[k] = d.start
        self.torque_on[k] = d._on
        self._late = bool(self.start.any())

    def shares_generator(self, k: int, rng: np.random.Generator) -> list[int]:
        """The copies (k among them) whose generator is copy k's, if another copy's or ``rng``
        (the env's) is it too; [] when copy k's is its own. Such copies cannot draw ahead."""
        gen = self.noises[k]._rng
        if gen is None:
            return []
        shared = [j for j, d in enumerate(self.noises) if d._rng is gen]
        return shared if len(shared) > 1 or gen is rng else []

    # ------------------------------------------------------------------ lending
    def give_back(self, noise: BandLimitedNoise) -> None:
        """Give ``noise`` its process back (see :meth:`release`)."""
        self.release(self._slot[id(noise)])

    def release(self, k: int) -> None:
        """Write copy k's state to its object and rewind its generator to the first unused
        normal (where drawing step by step leaves it); the batch takes it on again at its next step."""
        gen = self._gens[k]
        if gen is None:
            return
        d = self.noises[k]
        d._state[:] = self.state[k]
        used = N_AXES * (self._p - self._from[k])
        if used < N_AXES * (self.steps - self._from[k]):  # rewind, redraw the used normals
            gen.bit_generator.state = self._anchors[k]
            if used:
                gen.standard_normal(out=np.empty(used))
        self._gens[k] = self._anchors[k] = None
        self._free.add(k)
        d._lender = None

    def release_all(self) -> None:
        """:meth:`release` every copy."""
        for k in range(len(self.noises)):
            self.release(k)

    def _take(self, ks: Sequence[int], p: int) -> None:
        """Hold copies ``ks`` from column ``p``: their state, a and √(1 − a²) from their objects,
        their normals for columns p… from their generators."""
        if self._block is None:
            self._block = np.empty((len(self.noises), self.steps, N_AXES))
        for k in ks:
            d = self.noises[k]
            gen = d._rng
            if gen is None:
                raise RuntimeError("BandLimitedNoise.reset(rng, dt) must be called before use")
            a = d._a
            self.state[k] = d._state
            self._a[k] = a
            self._gain[k] = math.sqrt(1.0 - a**2)  # as axis_torque computes it
            self._anchors[k] = gen.bit_generator.state
            gen.standard_normal(out=self._block[k].reshape(-1)[N_AXES * p:])
            self._gens[k] = gen
            self._from[k] = p
            d._lender = self
        self._free.difference_update(ks)

    def _refill(self) -> int:
        """Every held copy's next block, from column 0 (all have used theirs up); returns 0."""
        for k, gen in enumerate(self._gens):
            if gen is not None:
                self._anchors[k] = gen.bit_generator.state
                gen.standard_normal(out=self._block[k].reshape(-1))
                self._from[k] = 0
        self._p = 0
        return 0

    # ------------------------------------------------------------------ stepping
    def advance(self, times: np.ndarray, out: np.ndarray) -> None:
        """Advance every copy's process by one control period; its axis torques (N·m) at the
        copies' times ``times`` (s) into ``out`` (one row per copy)."""
        p = self._p
        if p == self.steps:
            p = self._refill()
        if self._free:
            self._take(sorted(self._free), p)
        x, tmp = self.state, self._tmp
        # axis_torque's order: x ← a·x, then x ← x + √(1 − a²)·w (the product rounded first).
        x *= self._a
        np.multiply(self._gain, self._block[:, p], out=tmp)
        x += tmp
        self._p = p + 1
        np.multiply(self.torque_on, x, out=out)
        if self._late:
            out[times < self.start] = 0.0  # (the process runs before its start too)

    def advance_rows(self, rows: np.ndarray, times: np.ndarray, out: np.ndarray) -> None:
        """:meth:`advance` for copies ``rows`` (indices into the batch, increasing) only; the
        others are released (they take no step). ``times`` and ``out`` cover ``rows``."""
        stepping = set(rows.tolist())
        for k in range(len(self.noises)):
            if k not in stepping:
                self.release(k)
        if not stepping:
            return
        p = self._p
        if p == self.steps:
            p = self._refill()
        free = sorted(self._free & stepping)
        if free:
            self._take(free, p)
        x = self.state[rows]
        x *= self._a[rows]  # (the order of advance)
        x += self._gain[rows] * self._block[rows, p]
        self.state[rows] = x
        self._p = p + 1
        np.multiply(self.torque_on[rows], x, out=out)
        if self._late:
            out[times < self.start[rows]] = 0.0


class TorsoPush(Disturbance):
    """A horizontal push on the torso's CoM: ``force`` N along +x for ``duration`` s.

    Args:
      force: N (negative pushes backwards).
      start: s.
      duration: s.
    """

    def __init__(self, force: float = 200.0, start: float = 0.5, duration: float = 0.1) -> None:
        super().__init__()
        self.force = finite_number("force", force)
        self.start = finite_number("start", start, nonneg=True)
        self.duration = finite_number("duration", duration, positive=True)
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
        self.impulse = finite_number("impulse", impulse)
        self.duration = finite_number("duration", duration, positive=True)
        if (start is None) == (phase is None):
            raise ValueError("TorsoImpulse: give exactly one of start (s) and phase (0..1)")
        self.start = None if start is None else finite_number("start", start, nonneg=True)
        self.phase = None if phase is None else finite_number("phase", phase, nonneg=True)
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
