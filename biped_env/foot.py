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

from biped_env import kernels

__all__ = ["FootParams", "DEFAULT_FOOT", "as_foot", "ground_reaction", "reaction_rows"]


@dataclasses.dataclass(frozen=True)
class FootParams:
    """The stance foot's sole and friction (defaults: the foot drawn in ``assets/biped5.xml``).

    Attributes:
      heel: distance of the heel behind the ankle, m (default 0.09).
      toe: distance of the toe ahead of the ankle, m (default 0.15).
      ankle_height: height of the ankle axis above the sole, m (default 0.03).
      friction: Coulomb friction coefficient μ between sole and ground (default 0.8, rubber on a
        dry floor; the RABBIT gait needs μ ≥ 0.55, NOTES.md §7).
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
        raise TypeError(f"foot must be a biped_env.foot.FootParams, True or None, got {value!r}")
    return value


_NO_PUSH = np.zeros((0, 3))


def ground_reaction(wrench: np.ndarray, ankle_applied: np.ndarray, push_force: np.ndarray | None,
                    foot: FootParams) -> dict[str, np.ndarray]:
    """The ground reaction of a batch, from the ankle sensors (module doc, steps 1–3).

    Args:
      wrench: (N, 9) readings at the ankle site, in sensordata order: the ``force`` sensor (N)
        and the ``torque`` sensor (N·m), both in the shank's site frame (the world frame turned
        by θ1 about y), then that frame's x axis in the world, (cos θ1, 0, −sin θ1), from a
        ``framexaxis`` sensor at the same (start-of-step) state.
      ankle_applied: (N,) the disturbance's generalized force on the ankle hinge, N·m.
      push_force: (N, 3) torso push force (N, world frame) or None.
      foot: the sole.

    Returns ``ground_force`` (N, 2) (Fx, Fz), ``cop`` (N,) m (inf where Fz ≤ 0: no centre of pressure),
    ``foot_tipping`` and ``foot_slipping`` (N,) bool.
    """
    applied = np.asarray(ankle_applied, dtype=np.float64).reshape(-1, 1)
    return reaction_rows(np.asarray(wrench, dtype=np.float64), applied, _ONE, push_force, foot)


_ONE = np.ones(1)


def reaction_rows(wrench: np.ndarray, applied: np.ndarray, ankle_row: np.ndarray,
                  push_force: np.ndarray | None, foot: FootParams) -> dict[str, np.ndarray]:
    """:func:`ground_reaction` with the ankle's applied moment as Σ_k ankle_row[k]·applied[:, k]
    (N·m; e.g. the axis torques d (N, 5) and the first column of A: (Aᵀ·d)_ankle), in one
    compiled loop (:func:`biped_env.kernels.foot_reaction`): site frame → world (rotation by θ1
    about +y), the push's (x, z) taken off, the moment about the ankle, x_p = −(M + h·Gx) / Gz
    and the checks."""
    push = _NO_PUSH if push_force is None else np.asarray(push_force, dtype=np.float64)
    n = wrench.shape[0]
    ground_force, cop = np.empty((n, 2)), np.empty(n)
    tipping, slipping = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
    kernels.foot_reaction(wrench, applied, ankle_row, push, foot.ankle_height, foot.friction, foot.heel,
                          foot.toe, ground_force, cop, tipping, slipping)
    return {"ground_force": ground_force, "cop": cop, "foot_tipping": tipping, "foot_slipping": slipping}
