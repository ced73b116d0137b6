"""The ground the walking biped walks on: flat, sloped, stepped, rough, or a sum of those.

A terrain is a height profile z = h(x) (m; the walking plane is x–z, the robot starts with its
stance foot at x = 0 on h(0) = 0) built into the floor model as real MuJoCo geometry:

* :class:`Flat`: the model's floor plane, unchanged;
* :class:`Slope`: the floor plane tilted about +y by ``degrees`` (uphill positive in +x):
  h(x) = x·tan(slope);
* :class:`Steps`: at x = ``at[i]`` m the ground rises by ``heights[i]`` m (down if negative):
  boxes for the raised stretches on a plane at the lowest level;
* :class:`Rough`: a heightfield (``hfield``) with a smooth random profile of ``amplitude`` m peak
  to peak and ``wavelength`` m, flat over the first ``flat_start`` m; the profile is drawn at each
  reset from the env's seeded generator, so ``reset(seed=s)`` always gives the same ground;
* ``a + b``: the heights add (:class:`Composite`); built as one heightfield sampled every
  ``resolution`` m (a step edge becomes a ramp of that width).

Every geom the terrain adds carries the floor plane's material and contact settings (friction,
solref, solimp) and collides as the floor does (``conaffinity`` 3: the feet walk on it, links
touching it are a fall). :meth:`Terrain.height` is what the walking env measures hip height and
falls against, and what its cameras follow.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from biped_env.model.checks import finite_number

__all__ = ["Composite", "Flat", "Rough", "Slope", "Steps", "Terrain", "as_terrain"]

# The terrain's extent along x, m: behind the start and ahead of it (10 s at ≤ 1.5 m/s).
X_BEHIND, X_AHEAD = 2.0, 30.0
# Half-width of the terrain's boxes and heightfield across the walking plane, m.
HALF_WIDTH = 0.5
# Thickness of a heightfield's base below its lowest point, m.
_HFIELD_BASE = 0.05


class Terrain:
    """A height profile h(x) (m) and the MuJoCo geometry that realises it."""

    #: True when the ground is drawn from the env's generator at each reset (:class:`Rough`).
    seeded = False

    def height(self, x: Any) -> Any:
        """Ground height h(x), m (x in m; a float or an array)."""
        raise NotImplementedError

    def build(self, spec: mujoco.MjSpec, floor: Any) -> None:
        """Add this terrain's geometry to ``spec`` (``floor``: the model's floor plane geom)."""
        raise NotImplementedError

    def resample(self, model: mujoco.MjModel, rng: np.random.Generator) -> None:
        """Draw a new ground from ``rng`` into ``model`` (seeded terrains only)."""

    def __add__(self, other: Terrain) -> Composite:
        return Composite(self, as_terrain(other))

    def __eq__(self, other: object) -> bool:
        return type(self) is type(other) and vars(self) == vars(other)

    def __hash__(self) -> int:
        return hash((type(self).__name__, repr(sorted(vars(self).items()))))


def _like_floor(geom: Any, floor: Any) -> None:
    """Give ``geom`` the floor plane's material and contact settings."""
    geom.material = floor.material
    geom.contype, geom.conaffinity = floor.contype, floor.conaffinity
    geom.friction, geom.solref, geom.solimp = floor.friction, floor.solref, floor.solimp
    geom.condim, geom.priority, geom.margin, geom.gap = floor.condim, floor.priority, floor.margin, floor.gap


class Flat(Terrain):
    """Flat ground at z = 0: the model's floor plane as it is."""

    def height(self, x: Any) -> Any:
        return np.zeros_like(x, dtype=np.float64) if np.ndim(x) else 0.0

    def build(self, spec: mujoco.MjSpec, floor: Any) -> None:
        return None

    def __repr__(self) -> str:
        return "Flat()"


class Slope(Terrain):
    """A plane through the start, tilted by ``degrees`` (uphill positive in +x; |degrees| < 30)."""

    def __init__(self, degrees: float) -> None:
        d = finite_number("degrees", degrees)
        if abs(d) >= 30.0:
            raise ValueError(f"degrees must be within ±30, got {degrees!r}")
        self.degrees = d

    @property
    def angle(self) -> float:
        """The slope, rad."""
        return math.radians(self.degrees)

    def height(self, x: Any) -> Any:
        slope = math.tan(self.angle)
        return np.asarray(x, dtype=np.float64) * slope if np.ndim(x) else x * slope

    def build(self, spec: mujoco.MjSpec, floor: Any) -> None:
        # Rotate the plane's normal (0, 0, 1) about +y by −slope: n = (−sin a, 0, cos a), h = x·tan a.
        half = -0.5 * self.angle
        floor.quat = [math.cos(half), 0.0, math.sin(half), 0.0]

    def __repr__(self) -> str:
        return f"Slope({self.degrees!r})"


class Steps(Terrain):
    """At x = ``at[i]`` m the ground rises by ``heights[i]`` m (+ up, − down); ``at`` increasing and
    positive (the robot starts at x = 0 on level 0)."""

    def __init__(self, heights: Sequence[float], at: Sequence[float]) -> None:
        try:
            h = [finite_number(f"heights[{i}]", v) for i, v in enumerate(heights)]
            a = [finite_number(f"at[{i}]", v) for i, v in enumerate(at)]
        except TypeError as err:
            if "must be a number" in str(err):
                raise
            raise TypeError(f"heights and at must be sequences of numbers, got {heights!r}, {at!r}") from None
        if not h or len(h) != len(a):
            raise ValueError(f"heights and at must have the same, non-zero length, got {len(h)} and {len(a)}")
        if a[0] <= 0 or any(b <= c for c, b in zip(a, a[1:], strict=False)):
            raise ValueError(f"at must be positive and strictly increasing, got {list(a)}")
        if a[-1] >= X_AHEAD:
            raise ValueError(f"at must lie within the terrain's {X_AHEAD} m, got {a[-1]}")
        self.heights, self.at = tuple(h), tuple(a)

    def levels(self) -> np.ndarray:
        """Ground level of each stretch, m: before at[0], between at[0] and at[1], …, after at[-1]."""
        return np.concatenate([[0.0], np.cumsum(self.heights)])

    def height(self, x: Any) -> Any:
        idx = np.searchsorted(np.asarray(self.at), x, side="right")
        out = self.levels()[idx]
        return out if np.ndim(x) else float(out)

    def build(self, spec: mujoco.MjSpec, floor: Any) -> None:
        levels = self.levels()
        low = float(levels.min())
        floor.pos = [0.0, 0.0, low]
        edges = [-X_BEHIND, *self.at, X_AHEAD]
        for k, level in enumerate(levels):
            rise = float(level) - low
            if rise <= 0.0:
                continue
            box = spec.worldbody.add_geom()
            box.name = f"terrain_step_{k}"
            box.type = mujoco.mjtGeom.mjGEOM_BOX
            box.size = [0.5 * (edges[k + 1] - edges[k]), HALF_WIDTH, 0.5 * rise]
            box.pos = [0.5 * (edges[k] + edges[k + 1]), 0.0, low + 0.5 * rise]
            _like_floor(box, floor)

    def __repr__(self) -> str:
        return f"Steps(heights={list(self.heights)!r}, at={list(self.at)!r})"


class _Field(Terrain):
    """A terrain built as one heightfield sampled every ``resolution`` m along x."""

    resolution = 0.005

    def _profile(self, x: np.ndarray) -> np.ndarray:
        return self.height(x)

    def _grid(self) -> np.ndarray:
        n = int(round((X_AHEAD + X_BEHIND) / self.resolution)) + 1
        return np.linspace(-X_BEHIND, X_AHEAD, n)

    def _bounds(self) -> tuple[float, float]:
        """Lowest and highest ground the field can take, m."""
        z = self._profile(self._grid())
        return float(z.min()), float(z.max())

    def build(self, spec: mujoco.MjSpec, floor: Any) -> None:
        x = self._grid()
        low, high = self._bounds()
        span = max(high - low, 1e-6)
        field = spec.add_hfield()
        field.name = "terrain"
        field.nrow, field.ncol = 2, x.size
        # MuJoCo's hfield: elevation = size[2]·data (data in [0, 1]) above a base size[3] thick.
        field.size = [0.5 * (X_AHEAD + X_BEHIND), HALF_WIDTH, span, _HFIELD_BASE]
        field.userdata = np.tile((self._profile(x) - low) / span, 2).tolist()
        geom = spec.worldbody.add_geom()
        geom.name = "terrain_field"
        geom.type = mujoco.mjtGeom.mjGEOM_HFIELD
        geom.hfieldname = "terrain"
        geom.pos = [0.5 * (X_AHEAD - X_BEHIND), 0.0, low]
        _like_floor(geom, floor)
        floor.pos = [0.0, 0.0, low - _HFIELD_BASE]  # the plane stays below as a backstop
        self._span, self._low = span, low

    def _write(self, model: mujoco.MjModel) -> None:
        hid = model.hfield("terrain").id
        adr, n = model.hfield_adr[hid], model.hfield_nrow[hid] * model.hfield_ncol[hid]
        data = (self._profile(self._grid()) - self._low) / self._span
        model.hfield_data[adr: adr + n] = np.tile(np.clip(data, 0.0, 1.0), 2)


class Rough(_Field):
    """Smooth random ground of ``amplitude`` m peak to peak and ``wavelength`` m, flat (h = 0) for
    the first ``flat_start`` m and blended in over one wavelength; drawn at each reset."""

    seeded = True

    def __init__(self, amplitude: float, wavelength: float, flat_start: float = 0.5) -> None:
        self.amplitude = finite_number("amplitude", amplitude, nonneg=True)
        self.wavelength = finite_number("wavelength", wavelength, positive=True)
        self.flat_start = finite_number("flat_start", flat_start, nonneg=True)
        if self.wavelength < 4 * self.resolution:
            raise ValueError(f"wavelength must be ≥ {4 * self.resolution} m (the field's resolution × 4), "
                             f"got {wavelength!r}")
        self._knots = np.zeros(self._n_knots())

    def _n_knots(self) -> int:
        return int(math.ceil((X_AHEAD + X_BEHIND) / (0.5 * self.wavelength))) + 2

    def draw(self, rng: np.random.Generator) -> None:
        """New knot heights from ``rng``: uniform, scaled to ``amplitude`` peak to peak."""
        knots = rng.uniform(-0.5, 0.5, self._n_knots())
        spread = np.ptp(knots)
        self._knots = knots * (self.amplitude / spread) if spread > 0 else knots * 0.0

    def height(self, x: Any) -> Any:
        xs = np.asarray(x, dtype=np.float64)
        # Knots every half wavelength, joined by cosine interpolation (smooth, no overshoot).
        u = (xs + X_BEHIND) / (0.5 * self.wavelength)
        k = np.clip(np.floor(u).astype(int), 0, self._knots.size - 2)
        f = np.clip(u - k, 0.0, 1.0)
        w = 0.5 - 0.5 * np.cos(math.pi * f)
        z = self._knots[k] * (1 - w) + self._knots[k + 1] * w
        # Flat at the start, blended in over one wavelength: the robot starts on level ground.
        blend = np.clip((xs - self.flat_start) / self.wavelength, 0.0, 1.0)
        z = z * (0.5 - 0.5 * np.cos(math.pi * blend))
        return z if np.ndim(x) else float(z)

    def _bounds(self) -> tuple[float, float]:
        return -0.5 * self.amplitude, 0.5 * self.amplitude

    def resample(self, model: mujoco.MjModel, rng: np.random.Generator) -> None:
        self.draw(rng)
        self._write(model)

    def __repr__(self) -> str:
        return f"Rough(amplitude={self.amplitude!r}, wavelength={self.wavelength!r})"

    def __eq__(self, other: object) -> bool:
        return (type(other) is Rough and (self.amplitude, self.wavelength, self.flat_start)
                == (other.amplitude, other.wavelength, other.flat_start))

    def __hash__(self) -> int:
        return hash(("Rough", self.amplitude, self.wavelength, self.flat_start))


class Composite(_Field):
    """The sum of terrains' heights, as one heightfield (``Slope(2) + Steps([-0.02], [1.5])``)."""

    def __init__(self, *parts: Terrain) -> None:
        flat: list[Terrain] = []
        for part in parts:
            part = as_terrain(part)
            flat.extend(part.parts if isinstance(part, Composite) else [part])
        self.parts = tuple(p for p in flat if not isinstance(p, Flat))
        self.seeded = any(p.seeded for p in self.parts)

    def height(self, x: Any) -> Any:
        total = sum((p.height(x) for p in self.parts), 0.0 * np.asarray(x, dtype=np.float64))
        return total if np.ndim(x) else float(total)

    def _bounds(self) -> tuple[float, float]:
        low, high = super()._bounds()
        extra = sum(0.5 * p.amplitude for p in self.parts if isinstance(p, Rough))
        return low - extra, high + extra

    def resample(self, model: mujoco.MjModel, rng: np.random.Generator) -> None:
        for part in self.parts:
            if isinstance(part, Rough):
                part.draw(rng)
        self._write(model)

    def __repr__(self) -> str:
        return " + ".join(map(repr, self.parts)) or "Flat()"

    def __eq__(self, other: object) -> bool:
        return type(other) is Composite and self.parts == other.parts

    def __hash__(self) -> int:
        return hash(("Composite", self.parts))


def as_terrain(value: Terrain | None) -> Terrain:
    """``value`` as a Terrain (None = :class:`Flat`); TypeError naming ``terrain`` otherwise."""
    if value is None:
        return Flat()
    if not isinstance(value, Terrain):
        raise TypeError(f"terrain must be a biped_env.terrain.Terrain (Flat, Slope, Steps, Rough or a sum), "
                        f"got {value!r}")
    return value
