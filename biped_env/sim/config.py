"""Checked settings of the simulation core: the one place the env keyword arguments are validated.

:func:`make_sim_config` checks every setting and names the offending parameter (TypeError /
ValueError); :class:`SimConfig` holds the result, shared by every copy in a batch.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
from collections.abc import Mapping, Sequence

import numpy as np

from biped_env.model.actuators import ActuatorParams
from biped_env.model.foot import DEFAULT_FOOT, FootParams, as_foot
from biped_env.model.mjcf import ModelConfig
from biped_env.model.params import RABBIT, BipedParams
from biped_env.sim.sensors import SensorConfig
from biped_env.world.disturbances import Disturbance, paper_disturbance
from biped_env.world.references import Reference, as_reference

__all__ = [
    "DEFAULT_TORQUE_LIMIT",
    "PAPER_DISTURBANCE",
    "SimConfig",
    "as_disturbance",
    "copies",
    "make_sim_config",
]

# Default motor torque limit (N·m) = the action bounds. The paper's experiment asks for up to
# ≈3.7 kN·m at the ankle at t = 0 (Kp·θ̄ through diag(H) and Aᵀ); this limit leaves it
# unsaturated (tests/test_env.py checks it). A realistic limit is the ``torque_limit`` kwarg.
DEFAULT_TORQUE_LIMIT = 1.0e4
# Sentinel: the paper's disturbance (a fresh one per env). ``disturbance=None`` turns it off.
PAPER_DISTURBANCE = "paper"
_MAX_FRAME_SKIP = 2**31 - 1  # physics steps per control step: MuJoCo's nstep is a C int


def checked_number(name: str, value: object, *, minimum: float = 0.0, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value) or value < minimum or (strict and value == minimum):
        kind = "positive" if strict else "non-negative"
        raise ValueError(f"{name} must be {kind} and finite, got {value!r}")
    return value


def frame_skip(timestep: float, control_period: float | None) -> int:
    if control_period is None:
        return 1
    period = checked_number("control_period", control_period, strict=True)
    ratio = period / timestep
    skip = int(round(ratio))
    if skip < 1 or abs(ratio - skip) > 1e-9 * max(1.0, ratio) or skip > _MAX_FRAME_SKIP:
        raise ValueError(
            f"control_period ({period} s) must be a whole number (1 to 2³¹ − 1) of physics "
            f"timesteps ({timestep} s)"
        )
    return skip


def torque_limits(value: float | Sequence[float], n: int) -> np.ndarray:
    kind_error = TypeError(f"torque_limit must be a number or {n} numbers (N·m), got {value!r}")
    try:
        raw = None if isinstance(value, (str, bytes)) else np.asarray(value)
        if raw is None or raw.dtype.kind not in "iufO":  # bools and strings are not torques
            raise kind_error
        values = raw.astype(np.float64)  # object arrays: Python ints beyond int64, or junk
    except (TypeError, ValueError, OverflowError) as err:  # (ragged sequences raise ValueError)
        raise kind_error from err
    try:
        limit = np.broadcast_to(values, (n,)).copy()
    except ValueError as err:
        raise ValueError(f"torque_limit must be a positive number or {n} of them, got {value!r}") from err
    if not np.all(np.isfinite(limit)) or np.any(limit <= 0):
        raise ValueError(f"torque_limit must be positive and finite, got {value!r}")
    return limit


def as_disturbance(value: Disturbance | str | None) -> Disturbance | None:
    """The paper's pulses for "paper", None for None, else a Disturbance (checked)."""
    if isinstance(value, str):
        if value != PAPER_DISTURBANCE:
            raise ValueError(f"disturbance must be a Disturbance, None or 'paper', got {value!r}")
        return paper_disturbance()
    if value is not None and not isinstance(value, Disturbance):
        raise TypeError(
            f"disturbance must be a biped_env.world.disturbances.Disturbance or None, got {value!r}"
        )
    return value


@dataclasses.dataclass(frozen=True, eq=False)
class SimConfig:
    """Validated settings shared by every copy in a batch (see the env's Arguments table). The
    reward and termination are not the core's: they are the env's task (:mod:`biped_env.pinned.task`)."""

    model: ModelConfig
    frame_skip: int
    torque_limit: float | Sequence[float]
    reference: Reference
    sensor: SensorConfig
    reset_noise_scale: float
    foot: FootParams | None = DEFAULT_FOOT  # None: no ground-reaction info


def make_sim_config(
    *,
    params: BipedParams = RABBIT,
    timestep: float = 0.001,
    control_period: float | None = None,
    torque_limit: float | Sequence[float] = DEFAULT_TORQUE_LIMIT,
    current_limit: float | None = None,
    current_lag: float | None = None,
    actuated_ankle: bool = True,
    reference: Reference | Sequence[float] | None = None,
    sensor_noise: SensorConfig | Mapping[str, float] | None = None,
    reset_noise_scale: float = 0.0,
    xml_file: str | os.PathLike | None = None,
    actuators: ActuatorParams | str | None = None,
    foot: FootParams | bool | None = DEFAULT_FOOT,
) -> SimConfig:
    """Check every setting and name the offending parameter (TypeError / ValueError)."""
    foot = as_foot(foot)
    model = ModelConfig(params=params, timestep=timestep, actuated_ankle=actuated_ankle,
                        current_limit=current_limit, current_lag=current_lag, xml_file=xml_file,
                        actuators=actuators, foot=DEFAULT_FOOT if foot is None else foot)
    return SimConfig(
        model=model,
        frame_skip=frame_skip(timestep, control_period),
        torque_limit=torque_limit,
        reference=as_reference(reference),
        sensor=SensorConfig.from_any(sensor_noise),
        reset_noise_scale=checked_number("reset_noise_scale", reset_noise_scale),
        foot=foot,
    )


def copies(disturbance: Disturbance | str | None, n: int) -> list[Disturbance | None]:
    """n independent copies of a disturbance setting (each env owns its object)."""
    base = as_disturbance(disturbance)
    return [None if base is None else copy.deepcopy(base) for _ in range(n)]
