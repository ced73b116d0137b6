"""The robot's physical parameters: the one place they are written down.

The paper ("Active Force Control of a 5-Link Biped Robot", section 2) takes its parameters from
Tzafestas et al. (1996) and Lum et al. (1999), whose tables are not available. The project uses
RABBIT instead (Chevallereau et al., "RABBIT: a testbed for advanced control theory",
IEEE Control Systems Magazine 23(5), 2003, Table 1), the best-documented planar 5-link biped.
Another parameter set is a one-line change: build a :class:`BipedParams` and pass it as
``params=`` to the environment (the MJCF is generated from it, see :mod:`biped_env.model`).

Link numbers are the paper's (Figure 1): 1 stance shank, 2 stance thigh, 3 torso, 4 swing thigh,
5 swing shank. Units: kg, m, kg·m².
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["LinkParams", "BipedParams", "RABBIT", "GRAVITY", "MOTOR_CONSTANT"]

# Standard gravity (m/s²), the value MuJoCo's default <option gravity> uses.
GRAVITY = 9.81

# DC torque-motor constant Km (N·m/A), from the motor data sheet quoted in the paper, section 4.
MOTOR_CONSTANT = 0.263


@dataclasses.dataclass(frozen=True)
class LinkParams:
    """One rigid link of the planar chain.

    Attributes:
      name: link name, also the MuJoCo body name.
      mass: kg.
      length: joint-to-joint (or joint-to-tip) length, m.
      inertia: moment of inertia about the CoM, about the hinge axis, kg·m².
      com: distance of the CoM from the link's *proximal* joint (the joint nearer the ground in
        the kinematic tree: ankle for the stance shank, knee for the stance thigh, hip for the
        torso and the swing thigh, swing knee for the swing shank), m.
    """

    name: str
    mass: float
    length: float
    inertia: float
    com: float

    def __post_init__(self) -> None:
        for field in ("mass", "length", "inertia"):
            value = getattr(self, field)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"LinkParams.{field} must be a positive finite number, got {value!r}")
        if not (0.0 <= self.com <= self.length):
            raise ValueError(
                f"LinkParams.com must lie on the link, in [0, length={self.length}], got {self.com!r}"
            )

    def scaled(self, mass: float = 1.0, inertia: float = 1.0) -> LinkParams:
        """A copy with mass and inertia multiplied by the given factors (model mismatch)."""
        return dataclasses.replace(self, mass=self.mass * mass, inertia=self.inertia * inertia)


@dataclasses.dataclass(frozen=True)
class BipedParams:
    """The five links in the paper's order (link 1 … link 5)."""

    links: tuple[LinkParams, LinkParams, LinkParams, LinkParams, LinkParams]
    source: str = ""

    def __post_init__(self) -> None:
        if len(self.links) != 5 or not all(isinstance(link, LinkParams) for link in self.links):
            raise ValueError("BipedParams.links must be a tuple of exactly five LinkParams")

    @property
    def masses(self) -> np.ndarray:
        """Link masses, kg, shape (5,)."""
        return np.array([link.mass for link in self.links])

    @property
    def total_mass(self) -> float:
        """kg."""
        return float(sum(link.mass for link in self.links))

    def scaled(self, mass: float = 1.0, inertia: float | None = None) -> BipedParams:
        """Every link's mass (and inertia, by default by the same factor) scaled.

        Used to give a model-based controller a deliberately wrong model.
        """
        inertia = mass if inertia is None else inertia
        return dataclasses.replace(
            self,
            links=tuple(link.scaled(mass, inertia) for link in self.links),
            source=f"{self.source} (mass x{mass:g}, inertia x{inertia:g})",
        )


# RABBIT, Chevallereau et al. 2003, Table 1. CoM distances converted to "from the proximal joint":
# shank CoM 0.24 m from the knee = 0.16 m from the ankle; femur CoM 0.11 m from the hip
# = 0.29 m from the knee; torso CoM 0.24 m above the hip.
RABBIT = BipedParams(
    links=(
        LinkParams("stance_shank", mass=3.2, length=0.40, inertia=0.20, com=0.16),
        LinkParams("stance_thigh", mass=6.8, length=0.40, inertia=0.47, com=0.29),
        LinkParams("torso", mass=12.0, length=0.625, inertia=1.33, com=0.24),
        LinkParams("swing_thigh", mass=6.8, length=0.40, inertia=0.47, com=0.11),
        LinkParams("swing_shank", mass=3.2, length=0.40, inertia=0.20, com=0.24),
    ),
    source="RABBIT (Chevallereau et al., IEEE Control Systems Magazine 2003, Table 1)",
)
