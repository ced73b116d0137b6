"""The gait library: optimised RABBIT gaits shipped as data (``assets/gaits/*.json``), read without
CasADi.

Each file is a gait of :func:`biped_env.world.gait.read_gait`'s format, made by
``python -m biped_env.gaits library`` (:mod:`biped_env.gaits.optimize`): a speed (m/s) and a
terrain slope (degrees). :func:`library_gait` picks the gait for a speed, or interpolates between
the two neighbouring gaits of the same slope:

    α(v) = (1 − w)·α(v₁) + w·α(v₂),  θ±(v) likewise,  w = (v − v₁)/(v₂ − v₁)

Impact invariance is linear in α₀ ↔ α₅ and in θ⁺ (so it survives the blend exactly); α₁'s
condition is not linear, so a blended gait is close to, not exactly on, a hybrid zero dynamics
orbit. Its orbit tables (the start state and the phase-acceleration feed-forward) are the same
blend of the neighbours' orbits sampled at the same fractions of their step: an approximation
of the blended constraints' own orbit, within the neighbours' difference.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from pathlib import Path

import numpy as np

from biped_env.world.gait import Gait, gait_from_data, read_gait

__all__ = ["LibraryEntry", "StopTransition", "blend", "gait_library", "library_dir", "library_gait",
           "speed_range", "standing_gait", "stop_transition"]

# Two library gaits are "the same slope" within this, degrees.
_SLOPE_TOL = 1e-6


@dataclasses.dataclass(frozen=True)
class LibraryEntry:
    """One library file: its target speed (m/s), slope (degrees) and path."""

    speed: float
    slope_deg: float
    path: Path


def library_dir() -> Path:
    """``assets/gaits`` of a source checkout, else the installed package data's."""
    checkout = Path(__file__).resolve().parents[2]
    if (checkout / "pyproject.toml").is_file() and (checkout / "assets").is_dir():
        return checkout / "assets" / "gaits"
    from importlib.resources import files

    return Path(str(files("biped_env.assets") / "gaits"))


@functools.lru_cache(maxsize=4)
def gait_library(directory: str | None = None) -> tuple[LibraryEntry, ...]:
    """The library's entries, sorted by slope then speed (each file's ``target`` block)."""
    folder = library_dir() if directory is None else Path(directory)
    entries = []
    if not folder.is_dir():
        return ()
    for path in sorted(folder.glob("*.json")):
        with open(path, encoding="utf-8") as handle:
            target = json.load(handle)["target"]
        entries.append(LibraryEntry(float(target["speed_mps"]), float(target["slope_deg"]), path))
    return tuple(sorted(entries, key=lambda e: (e.slope_deg, e.speed)))


@functools.lru_cache(maxsize=64)
def _read(path: Path) -> Gait:
    gait = read_gait(path)
    return dataclasses.replace(gait, source=f"library {path.name}")


def speed_range(slope_deg: float = 0.0, directory: str | None = None) -> tuple[float, float]:
    """The smallest and largest library speed (m/s) at ``slope_deg``; ValueError if none."""
    speeds = [e.speed for e in gait_library(directory) if abs(e.slope_deg - slope_deg) < _SLOPE_TOL]
    if not speeds:
        raise ValueError(f"gait: the library has no gait for the slope {slope_deg!r}°")
    return min(speeds), max(speeds)


def library_gait(speed: float, slope_deg: float = 0.0, directory: str | None = None) -> Gait:
    """The library gait for ``speed`` (m/s) at ``slope_deg``: the file of that speed, or the blend
    of the two neighbours (module doc).

    Raises:
      ValueError: naming ``gait`` (the env parameter this serves): a speed that is not a finite
        number, or outside the library's range at that slope.
    """
    if isinstance(speed, bool) or not isinstance(speed, (int, float, np.floating, np.integer)) \
            or not math.isfinite(speed):
        raise ValueError(f"gait: a speed must be a finite number of m/s, got {speed!r}")
    speed = float(speed)
    entries = [e for e in gait_library(directory) if abs(e.slope_deg - slope_deg) < _SLOPE_TOL]
    low, high = speed_range(slope_deg, directory)
    if not low - 1e-9 <= speed <= high + 1e-9:
        raise ValueError(f"gait: {speed!r} m/s is outside the gait library's speeds at slope {slope_deg:g}°, "
                         f"[{low:g}, {high:g}] m/s")
    for entry in entries:
        if abs(entry.speed - speed) < 1e-9:
            return _read(entry.path)
    upper = next(k for k, e in enumerate(entries) if e.speed > speed)
    a, b = entries[upper - 1], entries[upper]
    weight = (speed - a.speed) / (b.speed - a.speed)
    return blend(_read(a.path), _read(b.path), weight, speed)


def blend(first: Gait, second: Gait, weight: float, speed: float | None = None) -> Gait:
    """(1 − weight)·first + weight·second (module doc); ``speed`` (m/s) labels the result."""
    w = float(weight)

    def mix(x, y):
        return (1.0 - w) * np.asarray(x) + w * np.asarray(y)

    if first.orbit_t.shape != second.orbit_t.shape:
        raise ValueError("gait: gaits with different orbit samplings cannot be blended")
    duration = float(mix(first.step_duration, second.step_duration))
    length = float(mix(first.step_length, second.step_length))
    orbit_q = mix(first.orbit_q, second.orbit_q)
    orbit_dq = mix(first.orbit_dq, second.orbit_dq)
    label = speed if speed is not None else length / duration
    return Gait(
        alpha=mix(first.alpha, second.alpha), theta_plus=float(mix(first.theta_plus, second.theta_plus)),
        theta_minus=float(mix(first.theta_minus, second.theta_minus)), step_duration=duration,
        step_length=length, speed=float(label),
        poincare_slope=float(mix(first.poincare_slope, second.poincare_slope)),
        q_start=orbit_q[0].copy(), dq_start=orbit_dq[0].copy(),
        orbit_t=np.linspace(0.0, duration, first.orbit_t.size), orbit_q=orbit_q, orbit_dq=orbit_dq,
        orbit_ddq=mix(first.orbit_ddq, second.orbit_ddq), orbit_tau=mix(first.orbit_tau, second.orbit_tau),
        orbit_grf=mix(first.orbit_grf, second.orbit_grf),
        slope_deg=float(mix(first.slope_deg, second.slope_deg)),
        name=f"blend of {first.name!r} and {second.name!r} ({w:.3f})",
        source=f"interpolated {label:.4g} m/s",
    )


@dataclasses.dataclass(frozen=True)
class StopTransition:
    """The stop (``assets/gaits/transitions/stop_v*.json``, :mod:`biped_env.gaits.transition`).

    Attributes:
      speed: the flat library gait's speed it leaves, m/s.
      step: the stop step, a Gait (its orbit block: the one step from that gait's touchdown).
      standing: the constant reference held after it (:func:`standing_gait`).
      path: its file.
    """

    speed: float
    step: Gait
    standing: Gait
    path: Path


def standing_gait(standing_q: np.ndarray, theta_p: float, samples: int = 41) -> Gait:
    """A constant reference: the outputs y = standing_q[3:7] (hip_st, knee_st, hip_sw, knee_sw, rad)
    for every phase (α_k = y for all k, so B(s) = y and B′ = B″ = 0), θ⁺ = ``theta_p`` (the pose's
    θ_p, rad) and θ⁻ = θ⁺ + 1 rad, so a standing robot sits at s = 0 and no touchdown (s > 0.5)
    comes; its "orbit" is the pose at rest (``standing_q``: the floor model's q, m and rad)."""
    q = np.asarray(standing_q, dtype=np.float64)
    y = q[3:7]
    zeros7, zeros4 = np.zeros((samples, 7)), np.zeros((samples, 4))
    return Gait(alpha=np.tile(y[:, None], (1, 6)), theta_plus=float(theta_p),
                theta_minus=float(theta_p) + 1.0, step_duration=1.0, step_length=0.0, speed=0.0,
                poincare_slope=0.0, q_start=q.copy(), dq_start=np.zeros(7),
                orbit_t=np.linspace(0.0, 1.0, samples), orbit_q=np.tile(q, (samples, 1)), orbit_dq=zeros7,
                orbit_ddq=zeros7.copy(), orbit_tau=zeros4, orbit_grf=np.zeros((samples, 2)),
                name="standing", source="standing pose")


@functools.lru_cache(maxsize=4)
def stop_transition(directory: str | None = None) -> StopTransition | None:
    """The library's stop (the first ``stop_v*.json`` of ``transitions/``), or None if it has none."""
    folder = library_dir() / "transitions" if directory is None else Path(directory)
    files = sorted(folder.glob("stop_v*.json")) if folder.is_dir() else []
    if not files:
        return None
    path = files[0]
    with open(path, encoding="utf-8") as handle:
        data = json.load(handle)
    info = data["transition"]
    step = gait_from_data(data, source=f"library transitions/{path.name}")
    standing = standing_gait(np.array(info["standing_q"]), float(info["standing_theta_p"]))
    return StopTransition(speed=float(info["from_speed_mps"]), step=step, standing=standing, path=path)
