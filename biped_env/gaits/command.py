"""What ``Biped5Walk-v0``'s ``gait=`` and ``speed_command=`` accept (no CasADi).

* ``gait=``: None (the shipped gait, ``assets/rabbit_gait_0p75.json``), a speed in m/s (the
  library gait for it, or the blend of its neighbours: :func:`biped_env.gaits.library_gait`), a
  gait file's path, or a :class:`~biped_env.world.gait.Gait`.
* ``speed_command=``: a callable t ↦ m/s, a list of (time s, speed m/s) pairs (a step function: each
  speed holds from its time on), or a :class:`SpeedCommand`. At every touchdown the walking core
  reads the command at that time and moves the virtual constraints through the flat-ground
  library: the next step's gait is the library's blend for a speed that approaches the command
  by at most ``max_change`` m/s per step (gait-library switching, Westervelt & Grizzle), clipped
  to the library's range. A command of 0 m/s is a stop: the gaits move to the library's stop
  speed (:func:`biped_env.gaits.library.stop_transition`, 0.5 m/s), then one stop step
  (:mod:`biped_env.gaits.transition`) ends in double support and a constant standing reference
  holds the pose; a stopped walker stays stopped (there is no start from standing yet).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from biped_env.world.gait import Gait, read_gait

__all__ = ["DEFAULT_MAX_CHANGE", "SpeedCommand", "resolve_gait", "resolve_speed_command"]

# The largest change of the gait's speed from one step to the next, m/s (the library's spacing).
DEFAULT_MAX_CHANGE = 0.05


def _is_number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))


def resolve_gait(value: Any) -> Gait | None:
    """The :class:`Gait` for ``gait=`` (None stays None: the shipped gait); ValueError naming
    ``gait`` otherwise."""
    if value is None or isinstance(value, Gait):
        return value
    if _is_number(value):
        from biped_env.gaits.library import library_gait

        return library_gait(float(value))
    if isinstance(value, (str, os.PathLike)):
        return read_gait(value)
    raise ValueError(f"gait must be None, a speed in m/s, a gait file's path or a Gait, got {value!r}")


class SpeedCommand:
    """A commanded speed over time and the per-step rate limit of the gait that follows it.

    Args:
      command: a callable t (s) ↦ speed (m/s), or (time, speed) pairs, times increasing from 0
        (each speed holds from its time on; before the first time, the first speed).
      max_change: m/s per step, > 0 (:data:`DEFAULT_MAX_CHANGE`).
    """

    def __init__(self, command: Callable[[float], float] | Sequence[tuple[float, float]],
                 max_change: float = DEFAULT_MAX_CHANGE) -> None:
        if not _is_number(max_change) or not math.isfinite(max_change) or max_change <= 0:
            raise ValueError(f"speed_command: max_change must be a positive number of m/s, "
                             f"got {max_change!r}")
        self.max_change = float(max_change)
        if callable(command):
            self._fn, self.pairs = command, None
        else:
            pairs = self._pairs(command)
            times = [t for t, _ in pairs]
            speeds = [v for _, v in pairs]
            self.pairs = pairs

            def lookup(t: float) -> float:
                k = int(np.searchsorted(times, t, side="right")) - 1
                return speeds[max(k, 0)]

            self._fn = lookup
        self(0.0)  # a bad callable fails here, at make time

    @staticmethod
    def _pairs(command: Any) -> list[tuple[float, float]]:
        try:
            pairs = [(t, v) for t, v in command]
        except (TypeError, ValueError):
            raise ValueError("speed_command must be a callable t -> m/s or a list of (time, speed) pairs, "
                             f"got {command!r}") from None
        if not pairs:
            raise ValueError("speed_command: the list of (time, speed) pairs is empty")
        previous = -math.inf
        out = []
        for t, v in pairs:
            if not (_is_number(t) and _is_number(v)) or not (math.isfinite(t) and math.isfinite(v)):
                raise ValueError(f"speed_command: each pair must be two finite numbers, got {(t, v)!r}")
            if t < 0 or t <= previous:
                raise ValueError(f"speed_command: times must be ≥ 0 and increasing, "
                                 f"got {t!r} after {previous!r}")
            if v < 0:
                raise ValueError(f"speed_command: speeds must be ≥ 0 (0: stop), got {v!r} m/s at t = {t!r} s")
            previous = t
            out.append((float(t), float(v)))
        return out

    def __call__(self, t: float) -> float:
        """The commanded speed at t (s), m/s (0: stop); ValueError naming ``speed_command`` if not a
        finite number ≥ 0."""
        value = self._fn(t)
        if not _is_number(value) or not math.isfinite(value) or value < 0:
            raise ValueError(f"speed_command returned {value!r} at t = {t:g} s: it must be a finite number "
                             "of m/s, ≥ 0 (0: stop)")
        return float(value)

    def next_speed(self, current: float, t: float, low: float, high: float,
                   stop: float | None = None) -> float:
        """The next step's gait speed: toward the command at t, by at most ``max_change``, within
        [low, high] (m/s); a command of 0 (stop) heads for ``stop`` (the stop step's gait speed)
        where given."""
        command = self(t)
        target = stop if command == 0.0 and stop is not None else min(max(command, low), high)
        return current + max(-self.max_change, min(self.max_change, target - current))


def resolve_speed_command(value: Any) -> SpeedCommand | None:
    """The :class:`SpeedCommand` for ``speed_command=`` (None: no command)."""
    if value is None or isinstance(value, SpeedCommand):
        return value
    if callable(value) or isinstance(value, (list, tuple)):
        return SpeedCommand(value)
    raise ValueError(f"speed_command must be None, a callable t -> m/s, a list of (time, speed) pairs or a "
                     f"SpeedCommand, got {value!r}")
