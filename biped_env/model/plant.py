"""What the environment publishes to controllers: model constants and axis maps.

Controllers are built from a :class:`PlantConstants` (``XController.from_env(env)``) and never
read ``MjData``; this is the whole of what they may know about the plant.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from biped_env.model.axes import AxisMap
from biped_env.model.params import BipedParams

__all__ = ["PlantConstants", "plant_constants"]


@dataclasses.dataclass(frozen=True, eq=False)
class PlantConstants:
    """Constants of the simulated biped, as a controller designer may know them.

    Attributes:
      dt: control period, s.
      axis_names: the paper's axes θ1…θ5 (link names).
      joint_names: the five hinges, in the order of ``axis_from_joint``'s columns.
      axis_from_joint: A (5×5): θ = A·q (rad), docs/model.md.
      joint_from_axis_torque: Aᵀ (5×5): joint torques u = Aᵀ·T for generalized torques T on θ.
      actuated_joints: indices of the joints that have a motor, in action order.
      inertia_diag: diag(H) = the constant diagonal of D(θ) in link coordinates, kg·m²,
        read off the compiled MuJoCo model (the paper's [H]_diag, eq. 10), including the motors'
        reflected rotor inertia (the diagonal of A⁻ᵀ·diag(armature)·A⁻¹, also constant).
      motor_constant: joint torque per motor current, N·Km (N·m/A; Km alone for the paper's
        direct drives), one value per action element.
      torque_limit: the motor torque limit = the action bounds, N·m (one per action element).
      params: the link parameters the model was built from (for model-based controllers).
      gravity: m/s².
      armature: reflected rotor inertia N²·J_m of each joint (kg·m², in ``joint_names`` order;
        zeros for direct drives): in link coordinates it adds the constant matrix
        :meth:`armature_inertia` to D(θ).
    """

    dt: float
    axis_names: tuple[str, ...]
    joint_names: tuple[str, ...]
    axis_from_joint: np.ndarray
    joint_from_axis_torque: np.ndarray
    actuated_joints: tuple[int, ...]
    inertia_diag: np.ndarray
    motor_constant: np.ndarray
    torque_limit: np.ndarray
    params: BipedParams
    gravity: float
    armature: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.armature is None:
            object.__setattr__(self, "armature", np.zeros(len(self.joint_names)))
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, np.ndarray):
                value.flags.writeable = False

    @property
    def n_axes(self) -> int:
        return len(self.axis_names)

    def action_from_axis_torque(self, torque: np.ndarray) -> np.ndarray:
        """The env action (N·m) for generalized torques ``torque`` on θ, shape (..., 5)."""
        joint = self.axes.joint_torque(torque)  # u = Aᵀ·T
        return joint if self._all_actuated else joint[..., self._actuated_index]

    def axis_torque_from_joint(self, joint_torque: np.ndarray) -> np.ndarray:
        """Generalized torques on θ (N·m) of joint torques ``joint_torque``: T = A⁻ᵀ·u, (..., 5)."""
        return self.axes.axis_torque(joint_torque)

    @functools.cached_property
    def armature_inertia(self) -> np.ndarray:
        """A⁻ᵀ·diag(armature)·A⁻¹ (kg·m², 5×5): the motors' inertia on the axes θ, constant."""
        a_inv = np.linalg.inv(self.axis_from_joint)
        out = a_inv.T @ np.diag(self.armature) @ a_inv
        out.flags.writeable = False
        return out

    @functools.cached_property
    def axes(self) -> AxisMap:
        """The θ ↔ q maps (bit-reproducible running sums for the chain)."""
        return AxisMap(self.axis_from_joint)

    @functools.cached_property
    def _actuated_index(self) -> np.ndarray:
        return np.array(self.actuated_joints)

    @functools.cached_property
    def _all_actuated(self) -> bool:
        return self.actuated_joints == tuple(range(len(self.joint_names)))


def plant_constants(env: object) -> PlantConstants:
    """The PlantConstants of an env (wrapped or not), or the argument if it is one already."""
    if isinstance(env, PlantConstants):
        return env
    for candidate in (env, getattr(env, "unwrapped", None)):
        plant = getattr(candidate, "plant", None)
        if isinstance(plant, PlantConstants):
            return plant
    raise TypeError(f"expected a Biped5AFC env or PlantConstants, got {type(env).__name__}")
