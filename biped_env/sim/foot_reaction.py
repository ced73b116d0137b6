"""The pinned stance foot's ground reaction from the ankle's load sensors (:mod:`biped_env.model.foot`
describes the sole and the steps of the computation).
"""

from __future__ import annotations

import numpy as np

from biped_env.model.foot import FootParams
from biped_env.sim import kernels

__all__ = ["NO_PUSH", "ground_reaction", "reaction_rows"]

NO_PUSH = np.zeros((0, 3))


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
    compiled loop (:func:`biped_env.sim.kernels.foot_reaction`): site frame → world (rotation by θ1
    about +y), the push's (x, z) taken off, the moment about the ankle, x_p = −(M + h·Gx) / Gz
    and the checks."""
    push = NO_PUSH if push_force is None else np.asarray(push_force, dtype=np.float64)
    n = wrench.shape[0]
    ground_force, cop = np.empty((n, 2)), np.empty(n)
    tipping, slipping = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
    kernels.foot_reaction(wrench, applied, ankle_row, push, foot.ankle_height, foot.friction, foot.heel,
                          foot.toe, ground_force, cop, tipping, slipping)
    return {"ground_force": ground_force, "cop": cop, "foot_tipping": tipping, "foot_slipping": slipping}
