"""Walking scenarios and their records: sweeps of ``Biped5Walk-v0`` in the sweep library.

A :class:`WalkScenario` is the walking world's :class:`~biped_env.experiments.scenario.Scenario`:
a frozen, hashable value of the conditions (terrain, gait, disturbance, sensor noise, plant
mismatch, motors, duration) that builds N copies of ``Biped5Walk-v0`` in one batched vector env
(:class:`biped_env.walking.vector.Biped5WalkVectorEnv`, ``backend="auto"``). Jobs put it where a
pinned job puts its Scenario; :func:`biped_env.experiments.run` and the TOML files
(``world = "walking"`` in ``[scenario]``) take both, and every sweep guarantee (backends bit for
bit, resume, error records) holds for it unchanged, because batching, ids, journals and backends
never look inside a scenario.

Controller kinds: the keys of ``controllers.REGISTRY``, and ``"fp+<kind>"`` for that controller
wrapped in the ALIP foot-placement layer (``controllers.FootPlacement.from_env(env, inner=...)``,
its parameters at their defaults; the job's parameters are the inner controller's).

Records (:func:`biped_env.experiments.walk_records.record_walk_batch`), by metric group:

- ``"tracking"`` (the gait): ``outcome`` walked / stalled / fell (the walking benchmark's:
  fell = the env terminated; stalled = upright, but an interval of :data:`STALL_GAP` = 2 s
  without a touchdown, from the start, between touchdowns or from the last one to the end;
  ``outcome_time`` the fall's time or the stall's start, s), ``steps`` (touchdowns),
  ``mean_speed`` (hip displacement / time, m/s) and ``speed_error`` (− the gait's speed), the
  settled steps' length and period (mean and standard deviation, m and s: the steps after the
  first two, when there are more than four, as the walking benchmark), ``cost_of_transport``
  (:func:`biped_env.metrics.cost_of_transport`) and ``constraint_ate`` (mean |θ̄ − θ| of the
  observation over the control steps: the virtual constraints' tracking error, rad);
- ``"effort"``: RMS and peak joint torque (N·m), ∫Στ² dt, time at the torque limit (s), and
  the stance foot's slip: the horizontal travel of each stance foot from its touchdown to its
  lift-off (m; ``foot_slip`` the sum of |travel| over the steps, ``foot_slip_max`` the largest);
- ``"disturbance"``: the deviation from the undisturbed twin (same controller, gains, model,
  sensor noise, ground and seed), **per step and phase-aligned**: in step k of each run the
  true link angles θ at the phases s = 0.05, 0.15, …, 0.95 (linear between control steps), and
  deviation_k = mean over phases and axes of |θ_disturbed − θ_twin| (rad). ``deviation_step1``
  … ``deviation_step8`` are the steps from the one in which the disturbance begins (the push's
  step; step 0 for pulses and noise), ``deviation_peak``/``deviation_mean`` over all of them,
  ``recovery_steps`` how many steps until the deviation stays below :data:`RECOVERY_BAND`
  (NaN: never; 0: it never left it), ``common_steps`` the steps both runs have.

Units: m, s, rad, N·m. Missing numbers are NaN.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from biped_env.experiments.scenario import check_field

__all__ = ["WalkScenario", "WORLD", "TERRAINS", "WALK_DISTURBANCES", "WALK_DISTURBANCE_FIELDS",
           "WALK_METRICS", "STALL_GAP", "RECOVERY_BAND", "DEVIATION_PHASES", "DEVIATION_STEPS",
           "FOOT_PLACEMENT", "is_walk", "split_kind", "walk_metric_columns", "validate_walk_job"]

WORLD = "walking"
TERRAINS = ("flat", "slope", "steps", "rough")
WALK_DISTURBANCES = ("none", "push", "paper", "noise")
# The fields that only describe the disturbance (free to differ inside one batch), and the name.
WALK_DISTURBANCE_FIELDS = ("name", "disturbance", "impulse", "push_phase", "push_step", "push_duration",
                           "amplitude", "bandwidth")
# The metric groups a walking job may record (see the module doc).
WALK_METRICS = ("tracking", "effort", "disturbance")
# s: an interval this long without a touchdown, upright, is a stall (the walking benchmark's
# STALL_GAP, benchmarks/walk/experiment.py; ≈ 4 orbit steps of 0.482 s).
STALL_GAP = 2.0
# rad: a disturbance is recovered from once the phase-aligned deviation from the twin stays below
# this (≈ 0.57°, 1.5 % of the gait's 0.65 rad inter-leg angle at touchdown).
RECOVERY_BAND = 0.01
# The phases at which each step's θ is compared with the twin's, and the steps given a column.
DEVIATION_PHASES = tuple(round(0.05 + 0.1 * j, 2) for j in range(10))
DEVIATION_STEPS = 8
# A controller kind "fp+<kind>": <kind> inside the foot-placement layer (controllers.WRAPPERS["fp"]).
FOOT_PLACEMENT = "fp+"
# The steps left out of the step-length/period statistics (the walking benchmark's settled slice:
# from step 2 when there are more than 4).
SETTLED_FROM, SETTLED_MIN = 2, 4


def is_walk(scenario: Any) -> bool:
    """Whether ``scenario`` is a walking one."""
    return isinstance(scenario, WalkScenario)


def split_kind(kind: str) -> tuple[bool, str]:
    """(foot placement?, the registry kind) of a job kind: "fp+afc" → (True, "afc")."""
    if isinstance(kind, str) and kind.startswith(FOOT_PLACEMENT):
        return True, kind[len(FOOT_PLACEMENT):]
    return False, kind


def _finite(name: str, value: Any, positive: bool = False, nonneg: bool = False) -> None:
    check_field("WalkScenario", name, value, positive, nonneg)


@dataclasses.dataclass(frozen=True)
class WalkScenario:
    """One walking condition (``Biped5Walk-v0``; the controllers know the nominal robot).

    Attributes:
      name: label in tables.
      world: "walking" (what a sweep file's ``[scenario] world = "walking"`` selects).
      terrain: "flat", "slope" (``slope`` degrees, uphill +), "steps" (one step of
        ``step_height`` m, + up / − down, at x = ``step_at`` m) or "rough" (``rough_amplitude``
        m peak to peak, ``rough_wavelength`` m; redrawn at each reset from the copy's seed, so a
        job and its twin walk the same ground); ``biped_env.world.terrain``.
      gait: None (the shipped gait, 0.774 m/s) or a speed, m/s (the gait library's: docs/gaits.md).
      disturbance: "none"; "push" (a torso impulse of ``impulse`` N·s, + forward, over
        ``push_duration`` s, at phase ``push_phase`` of step ``push_step``:
        ``biped_env.world.disturbances.TorsoImpulse``, as the walking benchmark pushes); "paper"
        (the paper's pulses of ``amplitude`` N·m on every axis, period 0.5 s, 10 % duty); "noise"
        (band-limited torque noise, rms ``amplitude`` N·m per axis, ``bandwidth`` Hz, from a
        generator seeded by the job's seed).
      noise: sensor noise: 0/False ideal, 1/True ``REALISTIC_NOISE``, s = every noise × s.
      plant_mass_scale: the simulated robot's masses and inertias × this (the controllers keep the
        nominal model).
      actuators: a preset of ``biped_env.model.actuators`` or None (the env's, "rabbit").
      torque_limit: N·m or None (the env's, 150 N·m).
      duration: s.
      env: other ``Biped5WalkEnv`` keyword arguments as sorted (name, value) pairs of plain values.
    """

    name: str = "walk"
    world: str = WORLD
    terrain: str = "flat"
    slope: float = 0.0
    step_height: float = 0.03
    step_at: float = 1.5
    rough_amplitude: float = 0.02
    rough_wavelength: float = 0.5
    gait: float | None = None
    disturbance: str = "none"
    impulse: float = 10.0
    push_phase: float = 0.5
    push_step: int = 2
    push_duration: float = 0.02
    amplitude: float = 10.0
    bandwidth: float = 5.0
    noise: bool | float = False
    plant_mass_scale: float = 1.0
    actuators: str | None = None
    torque_limit: float | None = None
    duration: float = 5.0
    env: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        from biped_env.experiments.scenario import _plain

        if self.world != WORLD:
            raise ValueError(f"WalkScenario.world must be {WORLD!r}, got {self.world!r}")
        if not isinstance(self.name, str):
            raise ValueError(f"WalkScenario.name must be a string, got {self.name!r}")
        if self.terrain not in TERRAINS:
            raise ValueError(f"WalkScenario.terrain must be one of {', '.join(TERRAINS)}, "
                             f"got {self.terrain!r}")
        if self.disturbance not in WALK_DISTURBANCES:
            raise ValueError(f"WalkScenario.disturbance must be one of {', '.join(WALK_DISTURBANCES)}, "
                             f"got {self.disturbance!r}")
        for name in ("slope", "step_height", "impulse", "amplitude"):
            _finite(name, getattr(self, name))
        for name in ("step_at", "rough_wavelength", "push_duration", "bandwidth", "duration",
                     "plant_mass_scale"):
            _finite(name, getattr(self, name), positive=True)
        _finite("rough_amplitude", self.rough_amplitude, nonneg=True)
        _finite("push_phase", self.push_phase, nonneg=True)
        if self.push_phase > 1:
            raise ValueError(f"WalkScenario.push_phase must be in [0, 1], got {self.push_phase!r}")
        if isinstance(self.push_step, bool) or not isinstance(self.push_step, int) or self.push_step < 0:
            raise ValueError(f"WalkScenario.push_step must be a non-negative integer, got {self.push_step!r}")
        if abs(self.slope) >= 45:
            raise ValueError(f"WalkScenario.slope must be within ±45 degrees, got {self.slope!r}")
        if self.gait is not None:
            _finite("gait", self.gait, positive=True)
        if not isinstance(self.noise, bool):
            _finite("noise", self.noise, nonneg=True)
        if self.torque_limit is not None:
            _finite("torque_limit", self.torque_limit, positive=True)
        if self.actuators is not None and not isinstance(self.actuators, str):
            raise ValueError(f"WalkScenario.actuators must be a preset name or None, got {self.actuators!r}")
        if isinstance(self.env, dict):
            object.__setattr__(self, "env", tuple(sorted(self.env.items())))
        if not isinstance(self.env, tuple) or not all(
                isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str) for item in self.env):
            raise ValueError(f"WalkScenario.env must be (name, value) pairs, got {self.env!r}")
        for name, value in self.env:
            if not _plain(value):
                raise ValueError(f"WalkScenario.env[{name!r}] must be a number, string, None or a tuple of "
                                 f"them, got {value!r}")
        clash = {k for k, _ in self.env} & {"params", "sensor_noise", "disturbance", "actuators",
                                            "torque_limit", "terrain", "gait", "speed_command"}
        if clash:
            raise ValueError(f"WalkScenario.env: set {sorted(clash)} through the scenario's own fields")

    # ------------------------------------------------------------------ what batches together
    def model_key(self) -> WalkScenario:
        """This scenario without its disturbance: scenarios with equal keys share one vector env."""
        return dataclasses.replace(self, **{f.name: f.default for f in dataclasses.fields(self)
                                            if f.name in WALK_DISTURBANCE_FIELDS})

    def undisturbed(self) -> WalkScenario:
        """The twin without the disturbance (the same model, sensor noise, ground and seed)."""
        return dataclasses.replace(self.model_key(), name="undisturbed", disturbance="none")

    @property
    def sensor_noise_scale(self) -> float:
        return float(self.noise)

    @property
    def disturbance_step(self) -> int:
        """The step (touchdowns since reset) in which the disturbance begins."""
        return self.push_step if self.disturbance == "push" else 0

    # ------------------------------------------------------------------ building envs
    def make_terrain(self):
        """The ground (``biped_env.world.terrain``), None for flat."""
        from biped_env.world import terrain

        if self.terrain == "slope":
            return terrain.Slope(self.slope)
        if self.terrain == "steps":
            return terrain.Steps([self.step_height], [self.step_at])
        if self.terrain == "rough":
            return terrain.Rough(self.rough_amplitude, self.rough_wavelength)
        return None

    def make_disturbance(self, seed: int = 0):
        """A fresh Disturbance of this scenario (None for "none"); ``seed`` seeds the torque noise."""
        from biped_env.experiments.scenario import SeededNoise
        from biped_env.world import disturbances

        kind = self.disturbance
        if kind == "none":
            return None
        if kind == "push":
            return disturbances.TorsoImpulse(impulse=self.impulse, duration=self.push_duration,
                                             phase=self.push_phase, step=self.push_step)
        if kind == "paper":
            return disturbances.paper_disturbance(self.amplitude)
        return SeededNoise(seed, amplitude=self.amplitude, bandwidth=self.bandwidth)

    def env_kwargs(self, nominal: bool = False) -> dict[str, Any]:
        """Keyword arguments of ``Biped5WalkEnv`` (without the disturbance); ``nominal``: the robot
        the controllers are designed for."""
        from biped_env.experiments.scenario import noise_config
        from biped_env.model.params import RABBIT

        params = RABBIT if nominal or self.plant_mass_scale == 1.0 else RABBIT.scaled(self.plant_mass_scale)
        kwargs: dict[str, Any] = {"params": params, "sensor_noise": noise_config(self.sensor_noise_scale),
                                  "terrain": self.make_terrain()}
        if self.gait is not None:
            kwargs["gait"] = float(self.gait)
        if self.actuators is not None:
            kwargs["actuators"] = self.actuators
        if self.torque_limit is not None:
            kwargs["torque_limit"] = self.torque_limit
        kwargs.update(self.env)
        return kwargs

    def make_vec_env(self, num_envs: int, disturbances: list | None = None, **vector_kwargs: Any):
        """``num_envs`` copies in one :class:`~biped_env.walking.vector.Biped5WalkVectorEnv` (no time
        limit, no autoreset, ``backend="auto"``); ``disturbances``: one per copy."""
        from biped_env.walking.vector import Biped5WalkVectorEnv

        if disturbances is None:
            disturbances = [self.make_disturbance() for _ in range(num_envs)]
        vector_kwargs = {"autoreset_mode": "Disabled", "backend": "auto", **vector_kwargs}
        envs = Biped5WalkVectorEnv(num_envs, disturbance=list(disturbances), **vector_kwargs,
                                   **self.env_kwargs(nominal=False))
        # A copy that falls is held until the batch ends (no physics spent on it), as the pinned
        # vector env's hold_ended=True does; the walking vector env has no such argument yet.
        envs._hold_ended = vector_kwargs["autoreset_mode"] == "Disabled"
        return envs

    def describe(self) -> str:
        """A human-readable one-liner."""
        text = {"flat": "flat ground", "slope": f"slope {self.slope:+g}°",
                "steps": f"step {self.step_height * 100:+g} cm at {self.step_at:g} m",
                "rough": f"rough ground {self.rough_amplitude * 100:g} cm / {self.rough_wavelength:g} m"
                }[self.terrain]
        text += {"none": "", "push": f", push {self.impulse:+g} N·s at s = {self.push_phase:g} of step "
                                     f"{self.push_step}",
                 "paper": f", pulses {self.amplitude:g} N·m",
                 "noise": f", torque noise {self.amplitude:g} N·m rms {self.bandwidth:g} Hz",
                 }[self.disturbance]
        if self.gait is not None:
            text += f", gait {self.gait:g} m/s"
        if self.plant_mass_scale != 1.0:
            text += f", robot mass ×{self.plant_mass_scale:g}"
        if self.noise:
            text += f", sensor noise ×{self.sensor_noise_scale:g}"
        return text


# ---------------------------------------------------------------------------------------- jobs
def validate_walk_job(spec: Any) -> None:
    """The walking-specific checks of a job (ValueError naming the field): metric groups of
    :data:`WALK_METRICS`, and a foot-placement kind only on a walking scenario."""
    if is_walk(spec.scenario):
        bad = [m for m in spec.metrics if m not in WALK_METRICS]
        if bad:
            raise ValueError(f"metrics: a walking job records {WALK_METRICS}, not {bad[0]!r}")
    elif split_kind(spec.kind)[0]:
        raise ValueError(f"kind {spec.kind!r}: the foot-placement layer needs a walking scenario "
                         f"(WalkScenario), got a {type(spec.scenario).__name__}")


GAIT_COLUMNS = ("steps", "mean_speed", "speed_error", "step_length_mean", "step_length_std",
                "step_period_mean", "step_period_std", "cost_of_transport", "constraint_ate",
                "outcome_time", "longest_gap")
EFFORT_COLUMNS = ("rms_torque", "peak_torque", "integral_torque_sq", "saturation_time", "foot_slip",
                  "foot_slip_max")
DISTURBANCE_COLUMNS = ("deviation_peak", "deviation_mean", "recovery_steps", "common_steps",
                       *(f"deviation_step{k + 1}" for k in range(DEVIATION_STEPS)))


def walk_metric_columns(spec: Any) -> list[str]:
    """The metric columns of a walking job's record, in order (all numbers)."""
    columns: list[str] = []
    if "tracking" in spec.metrics:
        columns += GAIT_COLUMNS
    if "effort" in spec.metrics:
        columns += EFFORT_COLUMNS
    if "disturbance" in spec.metrics:
        columns += DISTURBANCE_COLUMNS
    return columns
