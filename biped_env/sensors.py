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


def _quantize(x: np.ndarray, resolution: float | None) -> None:
    if resolution is not None:
        np.divide(x, resolution, out=x)
        np.round(x, out=x)
        np.multiply(x, resolution, out=x)


def _add_noise(x: np.ndarray, std: float, rngs: Sequence[np.random.Generator]) -> None:
    """Row r of x gets noise from rngs[r] (one generator per simulated copy)."""
    if std > 0.0:
        for row, rng in zip(x, rngs, strict=True):
            row += std * rng.standard_normal(row.shape)


class SensorChain:
    """Applies a :class:`SensorConfig` in place to a batch of measurement rows.

    Arrays passed in have a leading dimension of copies; ``rngs`` gives one generator per row.
    It holds the accelerometer filter state (``shape``: copies × readings), so copying the env
    copies it.
    """

    def __init__(self, config: SensorConfig, control_dt: float, shape: tuple[int, int]) -> None:
        self.config = config
        self.ideal = config.ideal
        self._beta = (
            None
            if config.accel_bandwidth is None
            else 1.0 - math.exp(-2.0 * math.pi * config.accel_bandwidth * control_dt)
        )
        self._accel_state = np.zeros(shape)
        self._primed = np.zeros(shape[0], dtype=bool)

    def reset(self, i: int) -> None:
        """Forget copy i's filter state; its next reading initialises it."""
        self._accel_state[i] = 0.0
        self._primed[i] = False

    def accelerometer(self, x: np.ndarray, rngs: Sequence[np.random.Generator], rows: slice) -> None:
        """Process raw accelerometer readings (m/s²) of copies ``rows`` in place."""
        cfg = self.config
        _add_noise(x, cfg.accel_noise, rngs)
        if self._beta is not None:
            state, primed = self._accel_state[rows], self._primed[rows]
            if not primed.all():
                state[~primed] = x[~primed]
                self._primed[rows] = True
            state += self._beta * (x - state)  # y ← y + β(x − y)
            x[:] = state
        _quantize(x, cfg.accel_resolution)

    def current(self, x: np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        """Process measured motor currents (A) in place."""
        _add_noise(x, self.config.current_noise, rngs)
        _quantize(x, self.config.current_resolution)

    def encoder(self, theta: np.ndarray, theta_dot: np.ndarray,
                rngs: Sequence[np.random.Generator]) -> None:
        """Process link angles (rad) and rates (rad/s) in place."""
        cfg = self.config
        _add_noise(theta, cfg.encoder_noise, rngs)
        _quantize(theta, cfg.encoder_resolution)
        _add_noise(theta_dot, cfg.encoder_rate_noise, rngs)
