"""A declarative experimental condition: what the environment is, never what controls it.

A :class:`Scenario` is a frozen, hashable value (so jobs that share it batch together and its
fields enter the job id). It builds the env (or N copies of it in one vector env) from its fields;
the controller is always built from the *nominal* robot's constants, so ``plant_mass_scale`` ≠ 1
is a plant/model mismatch.

Fields split in two: the **model** (sensor noise, mismatch, actuators, torque limit, duration,
extra env kwargs) must be the same for every copy of one vector env; the **disturbance** may
differ per copy (the vector env takes one Disturbance per copy), so jobs that differ only in
their disturbance still run in one batch (:meth:`Scenario.model_key`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from biped_env.world.disturbances import BandLimitedNoise

__all__ = ["Scenario", "SeededNoise", "DISTURBANCES", "DISTURBANCE_FIELDS", "REFERENCES", "noise_config"]

# Disturbance kinds a Scenario knows (see Scenario.disturbance).
DISTURBANCES = ("paper", "none", "sinusoid", "push", "noise")
# Reference kinds (see Scenario.reference).
REFERENCES = ("step", "minimum_jerk")
# The fields that only describe the disturbance (free to differ inside one batch), and the name.
DISTURBANCE_FIELDS = ("name", "disturbance", "amplitude", "frequency", "bandwidth", "push_force")
# Push timing (s): from 0.5 s for 0.1 s, the start of the second pulse-free window.
PUSH_START, PUSH_DURATION = 0.5, 0.1
# Pulses of the paper (section 4): period 0.5 s, on for 10 % of it, from t = 0.
PULSE_PERIOD, PULSE_DUTY = 0.5, 0.1


def noise_config(scale: float):
    """``biped_env.sim.sensors.REALISTIC_NOISE`` with every noise standard deviation and quantization
    step × ``scale`` (0 → ideal sensors, None); the accelerometer's anti-alias filter is kept."""
    from biped_env.sim.sensors import REALISTIC_NOISE

    if scale == 0:
        return None
    if scale == 1:
        return REALISTIC_NOISE
    fields = {}
    for field in dataclasses.fields(REALISTIC_NOISE):
        value = getattr(REALISTIC_NOISE, field.name)
        if field.name.endswith(("_noise", "_resolution")) and value is not None:
            value = value * scale
        fields[field.name] = value
    return dataclasses.replace(REALISTIC_NOISE, **fields)


class SeededNoise(BandLimitedNoise):
    """Band-limited torque noise from a generator of its own, seeded from the job's seed.

    The env's generator (sensor noise, reset noise) is left untouched, so a job and its
    undisturbed twin see the same sensor noise and the twin is the plain "none" run.
    """

    def __init__(self, seed: int, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.seed = int(seed)

    def reset(self, rng: np.random.Generator, dt: float) -> None:
        super().reset(np.random.default_rng([self.seed, _NOISE_STREAM]), dt)


# Stream id that separates the torque noise's generator from other uses of the same seed.
_NOISE_STREAM = 0x6E6F697365


def _plain(value: Any) -> bool:
    if value is None or isinstance(value, (bool, int, float, str)):
        return True
    return isinstance(value, tuple) and all(_plain(v) for v in value)


def check_field(owner: str, name: str, value: Any, positive: bool = False, nonneg: bool = False) -> None:
    """A scenario field ``owner.name`` (e.g. "Scenario.duration") is a finite real number (not a
    bool), > 0 with ``positive``, ≥ 0 with ``nonneg``; else ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{owner}.{name} must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise ValueError(f"{owner}.{name} must be positive, got {value!r}")
    if nonneg and value < 0:
        raise ValueError(f"{owner}.{name} must be non-negative, got {value!r}")


def _finite(name: str, value: Any, positive: bool = False, nonneg: bool = False) -> None:
    check_field("Scenario", name, value, positive, nonneg)


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One experimental condition.

    Attributes:
      name: label in tables.
      disturbance: "paper" (pulses of ``amplitude`` N·m on every axis, period 0.5 s, 10 % duty:
        section 4), "none", "sinusoid" (``amplitude`` N·m at ``frequency`` Hz on all axes),
        "push" (``push_force`` N on the torso CoM, along +x, for 0.1 s from 0.5 s) or "noise"
        (band-limited Gaussian torque noise, rms ``amplitude`` N·m per axis, ``bandwidth`` Hz,
        drawn from the env's seeded generator).
      amplitude: pulse or sinusoid amplitude / noise rms, N·m (paper: 50).
      frequency: Hz (sinusoid only).
      bandwidth: Hz (noise only).
      push_force: N (push only).
      noise: sensor noise: False/0 = ideal sensors, True/1 = ``REALISTIC_NOISE``, a number s =
        every noise standard deviation and quantization step × s (:func:`noise_config`).
      duration: s.
      plant_mass_scale: the simulated robot's link masses and inertias × this factor, while the
        controllers are built from the nominal robot's constants (plant/model mismatch).
      actuators: an actuator preset of ``biped_env.model.actuators`` ("paper", "rabbit") or None
        (the env's default).
      torque_limit: joint torque limit, N·m, or None (the env's / the actuators' default).
      reference: "step" (the paper's step to θ̄ at t = 0) or "minimum_jerk" (the same target
        reached along ``biped_env.world.references.MinimumJerk`` over ``reference_duration`` s).
      reference_duration: s (minimum_jerk only).
      env: other ``Biped5AFCEnv`` keyword arguments as sorted (name, value) pairs of plain values
        (numbers, strings, None), e.g. (("reset_noise_scale", 0.01),).
    """

    name: str = "paper"
    disturbance: str = "paper"
    amplitude: float = 50.0
    frequency: float = 2.0
    push_force: float = 400.0
    noise: bool | float = False
    duration: float = 2.0
    plant_mass_scale: float = 1.0
    bandwidth: float = 5.0
    actuators: str | None = None
    torque_limit: float | None = None
    reference: str = "step"
    reference_duration: float = 0.5
    env: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        if self.disturbance not in DISTURBANCES:
            raise ValueError(f"Scenario.disturbance must be one of {', '.join(DISTURBANCES)}, "
                             f"got {self.disturbance!r}")
        for name in ("amplitude", "frequency", "push_force"):
            _finite(name, getattr(self, name))
        _finite("bandwidth", self.bandwidth, positive=True)
        _finite("duration", self.duration, positive=True)
        _finite("plant_mass_scale", self.plant_mass_scale, positive=True)
        if not isinstance(self.noise, bool):
            _finite("noise", self.noise, nonneg=True)
        if self.torque_limit is not None:
            _finite("torque_limit", self.torque_limit, positive=True)
        if self.actuators is not None and not isinstance(self.actuators, str):
            raise ValueError(f"Scenario.actuators must be a preset name or None, got {self.actuators!r}")
        if isinstance(self.env, dict):
            object.__setattr__(self, "env", tuple(sorted(self.env.items())))
        if not isinstance(self.env, tuple) or not all(
                isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str) for item in self.env):
            raise ValueError(f"Scenario.env must be (name, value) pairs, got {self.env!r}")
        for name, value in self.env:
            if not _plain(value):
                raise ValueError(f"Scenario.env[{name!r}] must be a number, string, None or a tuple of "
                                 f"them (a value that prints the same in every process), got {value!r}")
        if self.reference not in REFERENCES:
            raise ValueError(f"Scenario.reference must be one of {REFERENCES}, got {self.reference!r}")
        _finite("reference_duration", self.reference_duration, positive=True)
        clash = {k for k, _ in self.env} & {"params", "sensor_noise", "disturbance", "actuators",
                                            "torque_limit", "reference"}
        if clash:
            raise ValueError(f"Scenario.env: set {sorted(clash)} through the Scenario's own fields")

    # ------------------------------------------------------------------ what batches together
    def model_key(self) -> Scenario:
        """This scenario without its disturbance: scenarios with equal keys share one vector env."""
        return dataclasses.replace(self, **{f.name: f.default for f in dataclasses.fields(self)
                                            if f.name in DISTURBANCE_FIELDS})

    def undisturbed(self) -> Scenario:
        """The twin without the disturbance, for the disturbance-induced error: this model with
        "none" (:meth:`model_key`), shared by all the disturbances of one model. It draws the same
        sensor-noise samples, because no disturbance draws from the env's generator (the torque
        noise has a generator of its own, :meth:`make_disturbance`)."""
        return dataclasses.replace(self.model_key(), name="undisturbed", disturbance="none")

    @property
    def sensor_noise_scale(self) -> float:
        return float(self.noise)

    # ------------------------------------------------------------------ building envs
    def make_disturbance(self, seed: int = 0):
        """A fresh Disturbance object of this scenario (None for "none"); ``seed`` seeds the
        torque noise of "noise" (its own generator, independent of the env's)."""
        from biped_env.world import disturbances

        kind = self.disturbance
        if kind == "paper":
            return disturbances.paper_disturbance(self.amplitude)
        if kind == "none":
            return None
        if kind == "sinusoid":
            return disturbances.Sinusoid(amplitude=self.amplitude, frequency=self.frequency)
        if kind == "noise":
            return SeededNoise(seed, amplitude=self.amplitude, bandwidth=self.bandwidth)
        return disturbances.TorsoPush(force=self.push_force, start=PUSH_START, duration=PUSH_DURATION)

    def disturbance_windows(self) -> list[tuple[float, float]]:
        """The (start, end) s of each discrete disturbance event (pulses, push); [] otherwise."""
        from biped_env.metrics import pulse_windows

        if self.disturbance == "paper":
            return pulse_windows(0.0, PULSE_PERIOD, PULSE_DUTY, self.duration)
        if self.disturbance == "push" and PUSH_START < self.duration:
            return [(PUSH_START, PUSH_START + PUSH_DURATION)]
        return []

    def env_kwargs(self, nominal: bool = False) -> dict[str, Any]:
        """Keyword arguments of ``Biped5AFCEnv`` (without the disturbance) for this scenario;
        ``nominal``: the robot the controllers are designed for."""
        from biped_env.model.params import RABBIT

        params = RABBIT if nominal or self.plant_mass_scale == 1.0 else RABBIT.scaled(self.plant_mass_scale)
        kwargs: dict[str, Any] = {"params": params, "sensor_noise": noise_config(self.sensor_noise_scale)}
        if self.actuators is not None:
            kwargs["actuators"] = self.actuators
        if self.torque_limit is not None:
            kwargs["torque_limit"] = self.torque_limit
        if self.reference == "minimum_jerk":
            from biped_env.world.references import PAPER_TARGET, MinimumJerk

            kwargs["reference"] = MinimumJerk(PAPER_TARGET, duration=self.reference_duration)
        kwargs.update(self.env)
        return kwargs

    def make_env(self, nominal: bool = False):
        """One env of this scenario (``nominal``: the robot the controllers are designed for)."""
        from biped_env.pinned.env import Biped5AFCEnv

        return Biped5AFCEnv(disturbance=self.make_disturbance(), **self.env_kwargs(nominal))

    def make_vec_env(self, num_envs: int, disturbances: list | None = None, info_level: str = "full",
                     **vector_kwargs: Any):
        """``num_envs`` copies of this scenario in one batched vector env (no time limit);
        ``disturbances``: one Disturbance (or None) per copy instead of this scenario's;
        ``info_level`` and ``vector_kwargs`` (``autoreset_mode``, ``hold_ended``, ``backend``,
        …): see :class:`biped_env.pinned.vector.Biped5AFCVectorEnv` ("metrics" for sweeps)."""
        from biped_env.pinned.vector import Biped5AFCVectorEnv

        if disturbances is None:
            disturbances = [self.make_disturbance() for _ in range(num_envs)]
        return Biped5AFCVectorEnv(num_envs, disturbance=disturbances, info_level=info_level,
                                  **vector_kwargs, **self.env_kwargs(nominal=False))

    def nominal_plant(self):
        """The PlantConstants the controllers are built from (the nominal robot)."""
        from biped_env.pinned.vector import Biped5AFCVectorEnv

        return Biped5AFCVectorEnv(1, disturbance=None, **self.env_kwargs(nominal=True)).plant

    def describe(self) -> str:
        """A human-readable one-liner."""
        kind = self.disturbance
        text = {
            "paper": f"pulses {self.amplitude:g} N·m, 0.5 s period, 10 % duty",
            "none": "no disturbance",
            "sinusoid": f"sinusoid {self.amplitude:g} N·m at {self.frequency:g} Hz",
            "push": f"torso push {self.push_force:g} N for 0.1 s at 0.5 s",
            "noise": f"band-limited torque noise {self.amplitude:g} N·m rms, {self.bandwidth:g} Hz",
        }[kind]
        if self.plant_mass_scale != 1.0:
            text += f", robot mass ×{self.plant_mass_scale:g} (controllers tuned on the nominal robot)"
        if self.actuators is not None:
            text += f", actuators {self.actuators}"
        if self.torque_limit is not None:
            text += f", torque limit {self.torque_limit:g} N·m"
        if self.reference == "minimum_jerk":
            text += f", minimum-jerk reference over {self.reference_duration:g} s"
        if self.noise is True or self.noise == 1:
            text += ", realistic sensor noise"
        elif self.noise:
            text += f", {self.sensor_noise_scale:g}× realistic sensor noise"
        return text
