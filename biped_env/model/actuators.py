"""Geared DC motors: the one place the actuator hardware is described.

Each hinge is driven by a DC motor behind a gearbox of ratio N. The controller commands a joint
torque τ (N·m, the env action); the motor driver turns it into the motor current

    I = τ / (N·Km)                     (eq. 9 with the gear: joint torque = N·Km·I)

limited to ``peak_current``. The current sensor reads I (A). The rotor's inertia J_m appears at the
joint as the reflected inertia N²·J_m (MuJoCo's ``armature``); gearbox losses are a viscous term
(``damping``, joint side) and Coulomb friction (``frictionloss``, joint side). A first-order
current loop of time constant ``current_lag`` (MuJoCo ``filterexact`` dynamics) is optional.

In MuJoCo terms (:func:`apply_actuators`): ``ctrl`` = τ (N·m), gain 1/(N·Km), so the actuator
force is the current I (what the ``actuatorfrc`` sensors read), and ``gear`` = N·Km, so the joint
torque is N·Km·I.

Presets (:data:`ACTUATOR_PRESETS`):

* ``"paper"`` (the default): the paper's direct-drive torque motors, N = 1, Km = 0.263 N·m/A
  (section 4), no rotor inertia, no friction, no current limit. ``Biped5AFC-v0`` keeps the paper's
  numbers with it.
* ``"rabbit"``: RABBIT-class geared motors, N = 50 and J_m = 3.32e-4 kg·m² (armature
  0.83 kg·m², the values of the RABBIT gait data, ``assets/README.md``, "Walking gait"), current limits
  and gearbox losses as derived in ``assets/README.md`` ("Actuators").
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import mujoco
import numpy as np

from biped_env.model.params import MOTOR_CONSTANT

__all__ = [
    "ActuatorParams",
    "ACTUATOR_PRESETS",
    "PAPER_ACTUATORS",
    "RABBIT_ACTUATORS",
    "resolve_actuators",
    "apply_actuators",
]

PerJoint = float | Sequence[float]

# Fields that broadcast from a scalar or a per-joint tuple, and whether they must be > 0 (True)
# or ≥ 0 (False). Currents may be inf (no limit).
_POSITIVE = {"gear": True, "motor_constant": True, "peak_current": True, "continuous_current": True}
_NON_NEGATIVE = ("rotor_inertia", "viscous_friction", "coulomb_friction")
_PER_JOINT = (*_POSITIVE, *_NON_NEGATIVE, "torque_limit")


def _per_joint(name: str, value: object, *, allow_inf: bool, strict: bool) -> float | tuple[float, ...]:
    """A float or a tuple of floats, checked; ValueError/TypeError naming ``name``."""
    if isinstance(value, (bool, str, bytes)):
        raise TypeError(f"ActuatorParams.{name} must be a number or a sequence of numbers, got {value!r}")
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise TypeError(f"ActuatorParams.{name} must be a number or a sequence of numbers, "
                        f"got {value!r}") from err
    if array.ndim > 1 or array.size == 0:
        raise ValueError(f"ActuatorParams.{name} must be a number or a 1-D sequence, got {value!r}")
    if np.isnan(array).any() or (not allow_inf and not np.isfinite(array).all()):
        raise ValueError(f"ActuatorParams.{name} must be {'a number' if allow_inf else 'finite'}, "
                         f"got {value!r}")
    if (array <= 0).any() if strict else (array < 0).any():
        raise ValueError(f"ActuatorParams.{name} must be {'positive' if strict else 'non-negative'}, "
                         f"got {value!r}")
    return float(array) if array.ndim == 0 else tuple(float(x) for x in array)


@dataclasses.dataclass(frozen=True)
class ActuatorParams:
    """The motors and gearboxes of the hinges. Each per-joint field is a number (the same for
    every motor) or one number per motor, in the env's joint order (ankle, stance knee, stance hip,
    swing hip, swing knee).

    Attributes:
      gear: gear ratio N (motor turns per joint turn), -.
      motor_constant: Km at the motor shaft, N·m/A.
      rotor_inertia: J_m, rotor (plus gearbox input) inertia at the motor shaft, kg·m²; it enters
        the joint as the reflected inertia N²·J_m (MuJoCo ``armature``).
      peak_current: A; inf = no limit. The motor driver clips the current to ±peak_current.
      continuous_current: A (thermal rating); inf = none. Not enforced by the simulation (no
        thermal model): benchmarks report the time spent above it.
      viscous_friction: joint-side viscous gearbox loss, N·m·s/rad (MuJoCo ``damping``).
      coulomb_friction: joint-side Coulomb friction, N·m (MuJoCo ``frictionloss``).
      current_lag: time constant of a first-order current loop, s; None = ideal current source.
      torque_limit: joint torque limit, N·m; None = N·Km·peak_current.
      name: a label for reports.
    """

    gear: PerJoint = 1.0
    motor_constant: PerJoint = MOTOR_CONSTANT
    rotor_inertia: PerJoint = 0.0
    peak_current: PerJoint = math.inf
    continuous_current: PerJoint = math.inf
    viscous_friction: PerJoint = 0.0
    coulomb_friction: PerJoint = 0.0
    current_lag: float | None = None
    torque_limit: PerJoint | None = None
    name: str = "custom"

    def __post_init__(self) -> None:
        for field, strict in _POSITIVE.items():
            allow_inf = field in ("peak_current", "continuous_current")
            object.__setattr__(self, field, _per_joint(field, getattr(self, field),
                                                       allow_inf=allow_inf, strict=strict))
        for field in _NON_NEGATIVE:
            object.__setattr__(self, field, _per_joint(field, getattr(self, field),
                                                       allow_inf=False, strict=False))
        if self.torque_limit is not None:
            object.__setattr__(self, "torque_limit", _per_joint(
                "torque_limit", self.torque_limit, allow_inf=False, strict=True))
        if self.current_lag is not None:
            lag = self.current_lag
            if isinstance(lag, bool) or not isinstance(lag, (int, float, np.integer, np.floating)):
                raise TypeError(f"ActuatorParams.current_lag must be a number or None, got {lag!r}")
            if not math.isfinite(lag) or lag <= 0:
                raise ValueError(f"ActuatorParams.current_lag must be positive and finite, got {lag!r}")
            object.__setattr__(self, "current_lag", float(lag))
        if not isinstance(self.name, str):
            raise TypeError(f"ActuatorParams.name must be a str, got {self.name!r}")
        lengths = {len(v) for f in _PER_JOINT if isinstance(v := getattr(self, f), tuple)}
        if len(lengths) > 1:
            raise ValueError(f"ActuatorParams: per-joint tuples must all have the same length, got {lengths}")

    # ------------------------------------------------------------------ per joint
    def values(self, field: str, n: int) -> np.ndarray:
        """Field ``field`` broadcast to ``n`` motors, float64 (n,)."""
        if field not in _PER_JOINT:
            raise ValueError(f"field must be one of {_PER_JOINT}, got {field!r}")
        value = getattr(self, field)
        if value is None:
            return self.joint_torque_limit(n)
        array = np.asarray(value, dtype=np.float64)
        if array.ndim == 1 and array.size != n:
            raise ValueError(f"actuators: {field} has {array.size} values, the model has {n} motors")
        return np.broadcast_to(array, (n,)).copy()

    def armature(self, n: int) -> np.ndarray:
        """Reflected rotor inertia N²·J_m at each joint, kg·m², (n,)."""
        return self.values("gear", n) ** 2 * self.values("rotor_inertia", n)

    def torque_constant(self, n: int) -> np.ndarray:
        """Joint torque per motor current N·Km, N·m/A, (n,)."""
        return self.values("gear", n) * self.values("motor_constant", n)

    def joint_torque_limit(self, n: int) -> np.ndarray:
        """Joint torque limit, N·m, (n,): ``torque_limit`` if given, else N·Km·peak_current
        (inf when the current is unlimited)."""
        from_current = self.torque_constant(n) * self.values("peak_current", n)
        if self.torque_limit is None:
            return from_current
        given = np.broadcast_to(np.asarray(self.torque_limit, dtype=np.float64), (n,))
        return np.minimum(given, from_current)

    def current_limit(self, n: int) -> np.ndarray:
        """The current at which the joint torque limit is reached, A, (n,) (inf: none)."""
        return self.joint_torque_limit(n) / self.torque_constant(n)

    @property
    def limited(self) -> bool:
        """True if some motor has a finite current or torque limit."""
        return bool(np.isfinite(self.joint_torque_limit(max(1, self._length))).any())

    @property
    def _length(self) -> int:
        for field in _PER_JOINT:
            value = getattr(self, field)
            if isinstance(value, tuple):
                return len(value)
        return 0

    def take(self, indices: Sequence[int], n: int) -> ActuatorParams:
        """The motors ``indices`` of a model with ``n`` motors (e.g. without the ankle's)."""
        changes = {}
        for field in _PER_JOINT:
            value = getattr(self, field)
            if isinstance(value, tuple):
                changes[field] = tuple(self.values(field, n)[list(indices)].tolist())
        return dataclasses.replace(self, **changes)


# The paper (section 4): direct-drive torque motors, Km = 0.263 N·m/A, ideal current source, no
# limits (the default torque limit of the env, 1e4 N·m, does not saturate the experiment).
PAPER_ACTUATORS = ActuatorParams(name="paper")

# RABBIT-class geared motors; the derivation of every number is in assets/README.md ("Actuators").
_RABBIT_GEAR = 50.0
_RABBIT_PEAK_TORQUE = 150.0  # N·m at the joint
_RABBIT_CONTINUOUS_TORQUE = 40.0  # N·m at the joint
RABBIT_ACTUATORS = ActuatorParams(
    gear=_RABBIT_GEAR,
    motor_constant=MOTOR_CONSTANT,
    rotor_inertia=3.32e-4,
    peak_current=_RABBIT_PEAK_TORQUE / (_RABBIT_GEAR * MOTOR_CONSTANT),
    continuous_current=_RABBIT_CONTINUOUS_TORQUE / (_RABBIT_GEAR * MOTOR_CONSTANT),
    viscous_friction=0.5,
    coulomb_friction=1.0,
    current_lag=0.0005,
    name="rabbit",
)

ACTUATOR_PRESETS: dict[str, ActuatorParams] = {"paper": PAPER_ACTUATORS, "rabbit": RABBIT_ACTUATORS}


def resolve_actuators(value: ActuatorParams | str | None) -> ActuatorParams:
    """An ActuatorParams from itself, a preset name, or None (the paper's)."""
    if value is None:
        return PAPER_ACTUATORS
    if isinstance(value, ActuatorParams):
        return value
    if isinstance(value, str):
        try:
            return ACTUATOR_PRESETS[value]
        except KeyError:
            raise ValueError(f"actuators must be an ActuatorParams or one of "
                             f"{sorted(ACTUATOR_PRESETS)}, got {value!r}") from None
    raise TypeError(f"actuators must be an ActuatorParams or a preset name, got {type(value).__name__}")


def apply_actuators(spec: mujoco.MjSpec, actuators: ActuatorParams | str,
                    joint_names: Sequence[str], actuator_names: Sequence[str],
                    current_limit: float | None = None, current_lag: float | None = None) -> None:
    """Write the motors into an MjSpec: joint armature, damping and frictionloss; the actuators'
    gain 1/(N·Km), gear N·Km, force (current) range and ctrl (torque) range, current-loop lag.

    Args:
      spec: the model being built (pinned or floor model alike).
      actuators: ActuatorParams or a preset name.
      joint_names, actuator_names: the driven joints and their motors, pairwise; the per-joint
        fields of ``actuators`` are in this order (or scalars).
      current_limit: an extra limit on the actuator force (the current), A (the env's
        ``current_limit`` kwarg, a ``forcerange`` only, as before actuators existed): the smaller
        of it and the motor's limit applies.
      current_lag: overrides ``actuators.current_lag`` (the env's ``current_lag`` kwarg), s.

    Raises:
      ValueError: a name the spec does not have, or per-joint values of the wrong length.
    """
    params = resolve_actuators(actuators)
    n = len(joint_names)
    if len(actuator_names) != n:
        raise ValueError(f"joint_names and actuator_names must pair up, got {n} and {len(actuator_names)}")
    armature = params.armature(n)
    damping = params.values("viscous_friction", n)
    friction = params.values("coulomb_friction", n)
    gear = params.torque_constant(n)
    torque_limit = params.joint_torque_limit(n)
    current = torque_limit / gear
    if current_limit is not None:
        current = np.minimum(current, current_limit)
    lag = params.current_lag if current_lag is None else current_lag
    for k, (joint_name, actuator_name) in enumerate(zip(joint_names, actuator_names, strict=True)):
        joint = spec.joint(joint_name)
        actuator = spec.actuator(actuator_name)
        if joint is None:
            raise ValueError(f"actuators: the model has no joint named {joint_name!r}")
        if actuator is None:
            raise ValueError(f"actuators: the model has no actuator named {actuator_name!r}")
        joint.armature = float(armature[k])
        joint.damping[0] = float(damping[k])
        joint.frictionloss = float(friction[k])
        # ctrl = τ (N·m); actuator force = gain·ctrl = I = τ/(N·Km) (A); joint torque = N·Km·I.
        actuator.gear[0] = float(gear[k])
        actuator.gainprm[0] = 1.0 / float(gear[k])
        if math.isfinite(current[k]):  # the driver clips the current
            actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            actuator.forcerange = [-float(current[k]), float(current[k])]
        if math.isfinite(torque_limit[k]):  # ... and its reference (the torque command)
            actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            actuator.ctrlrange = [-float(torque_limit[k]), float(torque_limit[k])]
        if lag is not None:
            actuator.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
            actuator.dynprm[0] = float(lag)
