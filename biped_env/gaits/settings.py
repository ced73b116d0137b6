"""The optimizer's request and settings (no CasADi: the CLI reads its defaults before importing it)."""

from __future__ import annotations

import dataclasses
import math

__all__ = ["FLOOR_FRICTION", "JOINT_SPEED_LIMIT", "OptimizerSettings"]

# The floor model's friction coefficient (assets/biped5_walk.xml, foot and floor geoms).
FLOOR_FRICTION = 0.9
# The motors' joint speed limit, rad/s (docs/gaits.md, "Limits"): 400 rad/s (3,800 rpm) at the motor
# shaft, a brushless servo motor's rated speed, through the 50:1 gear.
JOINT_SPEED_LIMIT = 8.0


@dataclasses.dataclass(frozen=True)
class OptimizerSettings:
    """What the optimizer is asked for, and how (SI units; the slope in degrees).

    Attributes:
      speed: the gait's forward speed L/T, m/s (horizontal).
      slope_deg: terrain slope, degrees (> 0 uphill): the ground is z = x·tan(slope).
      nodes: collocation intervals N over one step.
      torque_limit: the motors' peak joint torque, N·m (the "rabbit" preset: 150).
      joint_speed_limit: the motors' joint speed limit, rad/s (see docs/gaits.md).
      friction: the floor's μ (the floor model's, 0.9).
      friction_use: the fraction of μ the gait may use (a margin for the simulated soft contact).
      min_normal_force: N, during stance.
      clearance: h_c, the swing foot's clearance above the terrain at mid-step, m.
      max_pitch: |torso pitch| bound, rad.
      min_rate: the phase rate's lower bound θ̇_p ≥ min_rate, rad/s.
      liftoff_speed: the old stance foot's normal velocity after the impact, at least, m/s.
      max_eigenvalue: bound on the zero dynamics' Poincaré eigenvalue (< 1: stable).
      tol: IPOPT's tolerance. max_iter: IPOPT's iteration limit.
      print_every: a progress line every this many IPOPT iterations (0: none).
    """

    speed: float = 0.75
    slope_deg: float = 0.0
    nodes: int = 24
    torque_limit: float = 150.0
    joint_speed_limit: float = JOINT_SPEED_LIMIT
    friction: float = FLOOR_FRICTION
    friction_use: float = 0.7
    min_normal_force: float = 30.0
    clearance: float = 0.05
    max_pitch: float = 0.6
    min_rate: float = 0.25
    liftoff_speed: float = 0.05
    max_eigenvalue: float = 0.9
    tol: float = 1e-7
    max_iter: int = 500
    print_every: int = 10

    def __post_init__(self) -> None:
        for name in ("speed", "torque_limit", "joint_speed_limit", "friction", "friction_use", "clearance",
                     "max_pitch", "min_rate", "tol", "max_eigenvalue"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value <= 0:
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        slope = self.slope_deg
        if isinstance(slope, bool) or not isinstance(slope, (int, float)) or not math.isfinite(slope) \
                or abs(slope) >= 30:
            raise ValueError(f"slope must be a finite number of degrees in (-30, 30), got {slope!r}")
        if not isinstance(self.nodes, int) or self.nodes < 4:
            raise ValueError(f"nodes must be an integer ≥ 4, got {self.nodes!r}")

    @property
    def slope(self) -> float:
        """The slope, rad."""
        return math.radians(self.slope_deg)


