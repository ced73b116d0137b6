"""Sensor imperfections: Gaussian noise, quantization and an accelerometer low-pass.

All are off by default (the paper's sensors are ideal). Each reading passes, in this order:

1. Gaussian noise, drawn from the environment's seeded ``np_random`` (MuJoCo's MJCF ``noise=``
   attribute is metadata only: MuJoCo itself adds no noise);
2. for the accelerometers, a first-order low-pass at ``accel_bandwidth`` Hz, discretised exactly
   at the control period (y ← y + β(x − y), β = 1 − exp(−2π f_c Δt));
3. quantization to the sensor's resolution (ADC), x ← resolution · round(x / resolution).

The link angular accelerations are derived afterwards from the processed accelerometer readings,
so accelerometer noise reaches ``theta_ddot_meas`` amplified by 1/spacing.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import numpy as np

from biped_env.sim import kernels

__all__ = ["SensorConfig", "SensorChain", "REALISTIC_NOISE"]


@dataclasses.dataclass(frozen=True)
class SensorConfig:
    """Sensor imperfections; every field defaults to "ideal".

    Attributes:
      accel_noise: accelerometer noise standard deviation, m/s² (per axis of each reading).
      accel_bandwidth: accelerometer low-pass cut-off, Hz; None = no filter.
      accel_resolution: accelerometer quantum, m/s²; None = no quantization.
      current_noise: current-sensor noise standard deviation, A.
      current_resolution: current-sensor quantum, A.
      encoder_noise: encoder angle noise standard deviation, rad.
      encoder_resolution: encoder quantum, rad (e.g. 2π/4096 for a 12-bit encoder).
      encoder_rate_noise: noise on the measured link rates, rad/s.
    """

    accel_noise: float = 0.0
    accel_bandwidth: float | None = None
    accel_resolution: float | None = None
    current_noise: float = 0.0
    current_resolution: float | None = None
    encoder_noise: float = 0.0
    encoder_resolution: float | None = None
    encoder_rate_noise: float = 0.0

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            optional = field.default is None
            if value is None and optional:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise TypeError(
                    f"sensor_noise['{field.name}'] must be a number, got {type(value).__name__}"
                )
            lower_ok = value > 0 if optional else value >= 0
            if not math.isfinite(value) or not lower_ok:
                bound = "positive" if optional else "non-negative"
                raise ValueError(f"sensor_noise['{field.name}'] must be {bound} and finite, got {value!r}")

    @classmethod
    def from_any(cls, value: SensorConfig | Mapping[str, float] | None) -> SensorConfig:
        """Accept a SensorConfig, a mapping of its fields, or None (ideal sensors)."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            names = {field.name for field in dataclasses.fields(cls)}
            unknown = sorted(set(value) - names)
            if unknown:
                raise ValueError(
                    f"sensor_noise: unknown keys {unknown}; valid keys are {sorted(names)}"
                )
            return cls(**value)
        raise TypeError(
            f"sensor_noise must be a SensorConfig, a dict or None, got {type(value).__name__}"
        )

    @property
    def ideal(self) -> bool:
        """True when no imperfection is switched on."""
        return self == SensorConfig()


# Realistic levels for the robustness study: a MEMS accelerometer with ~400 µg/√Hz noise density
# over a 500 Hz band (≈0.09 m/s² rms; we take 0.1 m/s²), a 200 Hz anti-alias filter, a 12-bit
# current ADC over ±100 A-ish range (≈0.05 A quantum, 0.02 A noise) and a 4096-count encoder.
REALISTIC_NOISE = SensorConfig(
    accel_noise=0.1,
    accel_bandwidth=200.0,
    current_noise=0.02,
    current_resolution=0.05,
    encoder_noise=0.0,
    encoder_resolution=2 * math.pi / 4096,
    encoder_rate_noise=0.01,
)


_NO_READINGS = np.empty((0, 0))  # (kernels.sensor_chain: a sensor not processed in this call)
_NO_FLAGS = np.empty(0, dtype=bool)
_NO_NORMALS = np.empty((0, 0))  # (no noise: no normals read)


# Standard normals pre-drawn per copy at a time (32 KiB per copy): about 100 control periods of
# the realistic noise (40 readings a period), so a refill is rare next to the per-step work.
_BLOCK = 4096
# Bytes all copies' blocks may take together; beyond 512 copies each gets a shorter block (not
# under _MIN_BLOCK normals, 4 KiB).
_BLOCK_BYTES = 16 * 2**20
_MIN_BLOCK = 512


class SensorChain:
    """Applies a :class:`SensorConfig` in place to a batch of measurement rows.

    Arrays passed in have a leading dimension of copies; ``rngs`` gives one generator per row.
    It holds the accelerometer filter state (``shape``: copies × readings), so copying the env
    copies it.

    Noise is drawn ahead: copy i's generator fills a block of :data:`_BLOCK` standard normals
    (fewer beyond 512 copies: 16 MiB in all) at its first noisy reading, and the readings take the
    next values of the block in the order they are processed. ``Generator.standard_normal`` fills
    an array sequentially from the bit stream, so every reading gets exactly the numbers that
    drawing per reading would give it, whatever the order of the calls, the rows they cover or the
    copies that skip a step. The block belongs to the generator it came from (a reading with
    another generator first puts the old one back) and is part of the chain's state (pickled and
    copied with it). In between, the generator itself is ahead of the readings by the unused part
    of its block; :meth:`reset` (called before any reset draw) or :meth:`sync` put it back exactly
    where per-reading drawing would have left it.
    """

    def __init__(self, config: SensorConfig, control_dt: float, shape: tuple[int, int]) -> None:
        self.config = config
        self.ideal = config.ideal
        self._beta = (
            None
            if config.accel_bandwidth is None
            else 1.0 - math.exp(-2.0 * math.pi * config.accel_bandwidth * control_dt)
        )
        n = shape[0]
        self._accel_state = np.zeros(shape)
        self._primed = np.zeros(n, dtype=bool)
        self._n = n
        # Pre-drawn noise, copy i: _block[i, :_len[i]] holds standard normals of generator
        # _gens[i]; _pos[i] of them are used. The first _lead[i] were drawn before the state
        # _anchors[i] (carried over by a refill), the rest from it. No block: _gens[i] is None and
        # _pos[i] = _len[i] = 0. Allocated at the first noisy reading, _size normals a copy.
        self._size = min(_BLOCK, max(_MIN_BLOCK, _BLOCK_BYTES // (8 * n)))
        self._block: np.ndarray | None = None
        self._pos = np.zeros(n, dtype=np.int64)
        self._len = np.zeros(n, dtype=np.int64)
        self._lead = [0] * n
        self._gens: list[np.random.Generator | None] = [None] * n
        self._anchors: list[dict | None] = [None] * n
        self._owner: dict[int, int] = {}  # id(generator) → the copy whose block it fills
        # process_all's view of the config: the stds and quanta (0 = none), the normals a copy
        # takes per step (θ, θ̇, accelerometers, currents that get noise)
        self._config_row = np.array([config.encoder_noise, config.encoder_resolution or 0.0,
                                     config.encoder_rate_noise, config.accel_noise,
                                     config.accel_resolution or 0.0, config.current_noise,
                                     config.current_resolution or 0.0])
        self._per_step = 5 * ((config.encoder_noise > 0) + (config.encoder_rate_noise > 0)
                              + (config.current_noise > 0)) + shape[1] * (config.accel_noise > 0)

    # ------------------------------------------------------------------ state
    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["_owner"]  # keyed by id(): rebuilt for the unpickled generators
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._owner = {id(g): i for i, g in enumerate(self._gens) if g is not None}

    def reset(self, i: int) -> None:
        """Forget copy i's filter state and noise block (its generator put back, see :meth:`sync`);
        its next reading initialises the filter. Call it before the reset draws from the generator."""
        self._accel_state[i] = 0.0
        self._primed[i] = False
        self._release(i)

    def sync(self, i: int | None = None) -> None:
        """Put copy i's generator (every copy's with None) back exactly where drawing the noise
        reading by reading would have left it, and drop its pre-drawn block."""
        for j in range(self._n) if i is None else (i,):
            self._release(j)

    def _release(self, i: int) -> None:
        """Drop copy i's block, its generator rewound to the first unused value."""
        gen = self._gens[i]
        if gen is None:
            return
        pos, length = int(self._pos[i]), int(self._len[i])
        if pos < length:  # rewind to the block's anchor and redraw the used values
            gen.bit_generator.state = self._anchors[i]
            used = pos - self._lead[i]
            if used > 0:
                gen.standard_normal(out=np.empty(used))
        del self._owner[id(gen)]
        self._gens[i] = self._anchors[i] = None
        self._pos[i] = self._len[i] = self._lead[i] = 0

    def _fill(self, i: int, gen: np.random.Generator) -> None:
        """(Re)fill copy i's block from ``gen``, keeping the unused values if it is the same one."""
        if self._block is None:
            self._block = np.empty((self._n, self._size))
        row = self._block[i]
        if self._gens[i] is gen:  # the rest of the block comes first
            pos, length = int(self._pos[i]), int(self._len[i])
            lead = length - pos
            row[:lead] = row[pos:length].copy()
        else:
            self._release(i)
            other = self._owner.get(id(gen))
            if other is not None:  # the generator moved from another copy
                self._release(other)
            self._gens[i] = gen
            self._owner[id(gen)] = i
            lead = 0
        self._anchors[i] = gen.bit_generator.state
        gen.standard_normal(out=row[lead:])
        self._lead[i] = lead
        self._pos[i] = 0
        self._len[i] = self._size

    # ------------------------------------------------------------------ noise
    def _normals(self, x: np.ndarray, std: float, rngs: Sequence[np.random.Generator],
                 rows: slice | None) -> tuple[np.ndarray, np.ndarray]:
        """Where the noise of x's rows comes from, for :func:`~biped_env.sim.kernels.sensor_chain`:
        (normals, pos), row r's next standard normals normals[r, pos[r]:] (views of the copies'
        blocks, which the kernel advances past the ones it takes, or drawn now).

        ``rows``: the copies x holds (None: all copies if x has one row per copy, else found
        from the generators)."""
        m, k = x.shape
        if std <= 0.0:
            return _NO_NORMALS, np.zeros(m, dtype=np.int64)
        if k > self._size or len(rngs) != m:
            return self._draw_now(x, rngs)
        if rows is None:
            if m == self._n:
                start = 0
            elif m == 1:
                start = self._owner.get(id(rngs[0]))
                if start is None:  # no block yet and no row index: draw directly
                    return self._draw_now(x, rngs)
            else:
                return self._draw_now(x, rngs)
        else:
            start, stop, step = rows.indices(self._n)
            if step != 1 or stop - start != m:
                return self._draw_now(x, rngs)
        stop = start + m
        if m == 1:  # one copy: its block
            gen = rngs[0]
            if self._pos.item(start) + k > self._len.item(start) or self._gens[start] is not gen:
                self._fill(start, gen)
            return self._block[start:stop], self._pos[start:stop]
        gens = rngs if type(rngs) is list else list(rngs)
        if self._gens[start:stop] != gens:  # (identity: generators define no ==)
            if len(set(map(id, gens))) != m:  # one generator for several rows: in row order
                return self._draw_now(x, rngs)
            for r, gen in enumerate(gens):
                if self._gens[start + r] is not gen:
                    self._fill(start + r, gen)
        full = self._pos[start:stop] + k > self._len[start:stop]
        if full.any():
            for r in np.flatnonzero(full).tolist():
                self._fill(start + r, gens[r])
        return self._block[start:stop], self._pos[start:stop]

    def _draw_now(self, x: np.ndarray, rngs: Sequence[np.random.Generator]) -> tuple[np.ndarray, np.ndarray]:
        """Per-row drawing (rows the chain cannot place): each generator put back first, then
        row r's normals drawn from rngs[r] now, in row order."""
        for gen in rngs:
            i = self._owner.get(id(gen))
            if i is not None:
                self._release(i)
        normals = np.empty(x.shape)
        for row, rng in zip(normals, rngs, strict=True):
            rng.standard_normal(out=row)
        return normals, np.zeros(len(x), dtype=np.int64)

    def _reading(self, x: np.ndarray, slot: int, std: float, rngs: Sequence[np.random.Generator],
                 rows: slice | None) -> None:
        """One sensor's readings x (in its unit; ``slot`` its place among sensor_chain's θ, θ̇,
        a, I) through the chain's one law, :func:`~biped_env.sim.kernels.sensor_chain`, in place:
        noise (``std``), for the accelerometers the low-pass, and quantization."""
        if x.ndim != 2:
            raise ValueError(f"readings must be (copies, values), got shape {x.shape}")
        normals, pos = self._normals(x, std, rngs, rows)
        arrays = [_NO_READINGS] * 4
        arrays[slot] = x
        filtered = slot == 2 and self._beta is not None  # the accelerometers' low-pass, its state
        state, primed = ((self._accel_state[rows], self._primed[rows]) if filtered
                         else (_NO_READINGS, _NO_FLAGS))
        kernels.sensor_chain(np.arange(len(x), dtype=np.int64), *arrays, normals, pos, self._config_row,
                             self._beta or 0.0, filtered, state, primed)

    # ------------------------------------------------------------------ sensors
    def process(self, theta: np.ndarray, theta_dot: np.ndarray, accel: np.ndarray, current: np.ndarray,
                rngs: Sequence[np.random.Generator], rows: np.ndarray) -> bool:
        """:meth:`encoder`, :meth:`accelerometer` and :meth:`current` of copies ``rows`` in one
        compiled pass (:func:`biped_env.sim.kernels.sensor_chain`): the same readings and the same
        chain state afterwards. Arrays: (N, 5) θ (rad), θ̇ (rad/s), (N, 30) accelerometers (m/s²),
        (N, 5) currents (A), one row per copy, ``rngs`` one generator per copy; ``rows`` (int64)
        the copies to process.

        Returns False, having done nothing, where it does not apply (arrays that are not one
        row per copy, a generator shared by copies): the per-sensor methods then take over."""
        n = self._n
        if len(theta) != n or len(rngs) != n or self._per_step > self._size:
            return False
        if self._per_step:
            gens = rngs if type(rngs) is list else list(rngs)
            if self._gens != gens:  # (identity: generators define no ==)
                if len(set(map(id, gens))) != n:
                    return False
                for i in rows.tolist():
                    if self._gens[i] is not gens[i]:
                        self._fill(i, gens[i])
            short = self._pos[rows] + self._per_step > self._len[rows]
            if short.any():  # a refill keeps the unused normals first: the same stream
                for i in rows[short].tolist():
                    self._fill(i, gens[i])
            normals = self._block
        else:  # quantization only: no normals
            normals = np.empty((n, 0))
        kernels.sensor_chain(rows, theta, theta_dot, accel, current, normals, self._pos, self._config_row,
                             self._beta or 0.0, self._beta is not None, self._accel_state, self._primed)
        return True

    def accelerometer(self, x: np.ndarray, rngs: Sequence[np.random.Generator], rows: slice) -> None:
        """Process raw accelerometer readings (m/s²) of copies ``rows`` in place."""
        self._reading(x, 2, self.config.accel_noise, rngs, rows)

    def current(self, x: np.ndarray, rngs: Sequence[np.random.Generator],
                rows: slice | None = None) -> None:
        """Process measured motor currents (A) of copies ``rows`` (see :meth:`encoder`) in place."""
        self._reading(x, 3, self.config.current_noise, rngs, rows)

    def encoder(self, theta: np.ndarray, theta_dot: np.ndarray,
                rngs: Sequence[np.random.Generator], rows: slice | None = None) -> None:
        """Process link angles (rad) and rates (rad/s) of copies ``rows`` in place (None: all
        copies when there is a row per copy, else the rows are found from the generators)."""
        cfg = self.config
        self._reading(theta, 0, cfg.encoder_noise, rngs, rows)
        self._reading(theta_dot, 1, cfg.encoder_rate_noise, rngs, rows)
