"""The stance foot that the pin stands in for: ground reaction, centre of pressure, tipping, slip.

The pinned model fixes the stance foot to the ground, so the ground can pull, push and twist
without limit. A real foot is a rigid sole of length heel + toe under the ankle, ``ankle_height``
above the ground, that can only push (Fz > 0), carries its load at the centre of pressure (CoP)
inside the sole, and holds only while friction suffices. :class:`FootParams` describes it; the
env reports, every step, what the pin had to supply and whether a real foot would have held:

* ``ground_force`` = (Fx, Fz), N: the ground's force on the foot, world frame (x forward, z up);
* ``cop``, m: the CoP's x position relative to the ankle (forward positive; inf when Fz ≤ 0);
* ``foot_tipping``: the CoP lies outside [−heel, toe], or Fz ≤ 0 (the foot would lift);
* ``foot_slipping``: |Fx| > μ·Fz (or Fz ≤ 0).

Derivation (the foot massless and at rest):

1. MuJoCo's ``force`` and ``torque`` sensors at the ankle site on the stance shank read the
   wrench the world exerts on the shank through the ankle (``cfrc_int`` after
   ``mj_rnePostConstraint``, which the accelerometers already compute every step). That
   wrench is computed from the motion, so it also carries the disturbance's generalized forces
   (``qfrc_applied``), which are loads from outside the robot, not through the foot. The foot's
   wrench on the shank is therefore: force F = F_sensor − F_push (a torso push's force;
   pure axis torques carry no net force) and moment about the ankle M = M_sensor −
   qfrc_applied[ankle] (= the ankle motor torque plus the ankle's friction: a hinge transmits
   no other moment about its axis).
2. The massless foot is in equilibrium, so the ground's wrench on it equals the foot's wrench
   on the shank: G = F, and its moment about the ankle is M.
3. The ground force acts at the CoP (x_p, −h) relative to the ankle with no moment of its own:
   M = (r × G)_y = −h·Gx − x_p·Gz, so x_p = −(M + h·Gx) / Gz.

Static check (tests/test_foot.py): at rest under gravity compensation, G = (0, m·g) and the CoP
lies under the centre of mass.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["FootParams", "DEFAULT_FOOT", "as_foot"]


@dataclasses.dataclass(frozen=True)
class FootParams:
    """The stance foot's sole and friction (defaults: the foot drawn in ``assets/biped5.xml``).

    Attributes:
      heel: distance of the heel behind the ankle, m (default 0.09).
      toe: distance of the toe ahead of the ankle, m (default 0.15).
      ankle_height: height of the ankle axis above the sole, m (default 0.03).
      friction: Coulomb friction coefficient μ between sole and ground (default 0.8, rubber on a
        dry floor; the RABBIT gait needs μ ≥ 0.55, docs/walking.md).
    """

    heel: float = 0.09
    toe: float = 0.15
    ankle_height: float = 0.03
    friction: float = 0.8

    def __post_init__(self) -> None:
        for name in ("heel", "toe", "ankle_height", "friction"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise TypeError(f"foot.{name} must be a number, got {value!r}")
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"foot.{name} must be non-negative and finite, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.heel + self.toe <= 0:
            raise ValueError("foot: heel + toe must be positive (a sole of some length)")

    @property
    def length(self) -> float:
        """Sole length heel + toe, m."""
        return self.heel + self.toe

    @property
    def centre(self) -> float:
        """x of the sole's middle relative to the ankle, m."""
        return 0.5 * (self.toe - self.heel)


DEFAULT_FOOT = FootParams()


def as_foot(value: FootParams | None | bool) -> FootParams | None:
    """A FootParams from itself, True (the default foot) or None/False (no foot reports)."""
    if value is True:
        return DEFAULT_FOOT
    if value is None or value is False:
        return None
    if not isinstance(value, FootParams):
        raise TypeError(f"foot must be a biped_env.model.foot.FootParams, True or None, got {value!r}")
    return value
