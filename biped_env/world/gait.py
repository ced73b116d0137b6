"""The RABBIT walking gait and its virtual constraints (the walking mode's reference).

Data: ``assets/rabbit_gait_0p75.json``, a FROST-optimised RABBIT step at 0.75 m/s with a
phase-based Bezier fit and the exact periodic orbit of those constraints under full dynamics
(``hzd_orbit_full_dynamics``: T = 0.482 s, L = 0.373 m, 0.774 m/s, Poincaré slope 0.60). Source
and verification: ``assets/README.md`` ("Walking gait") and ``assets/README.md`` ("Walking gait").

Virtual constraints (hybrid zero dynamics). With the paper's axes relative to the current stance
leg (θ1 stance shank … θ5 swing shank, absolute angles from the vertical, rad):

* phase angle θ_p = (θ1 + θ2)/2, the line from the stance foot to the hip (femur = tibia);
  phase s = (θ_p − θ⁺)/(θ⁻ − θ⁺), 0 just after a touchdown, 1 at the next;
* outputs y = (hip_st, knee_st, hip_sw, knee_sw) = (θ2 − θ3, θ1 − θ2, θ4 − θ3, θ5 − θ4), the
  relative joint angles, held on degree-5 Bezier polynomials y = B(s);
* the reference pose is the pose with the current phase angle and the outputs on their
  constraints: θ̄ = Φ(θ_p, B(s)), where Φ(p, y) = (p + k_s/2, p − k_s/2, p − k_s/2 − h_s,
  … + h_w, … + k_w) is linear in (p, y). So θ̄ − θ = Φ(0, B(s) − y): the error lies only in the four
  actuated outputs, and the unactuated phase direction (1, 1, 1, 1, 1) is left to the dynamics;
* rates θ̇̄ = Φ(θ̇_p, B′(s)·ṡ) and accelerations θ̈̄ = Φ(θ̈_p*, B″(s)·ṡ² + B′(s)·s̈*), with the
  orbit's θ̈_p*(s) (s̈* = θ̈_p*/(θ⁻ − θ⁺)) as the feed-forward of the phase acceleration.

Past the ends of [0, 1] (touchdown comes at s ≈ 1.002, and just after the swap s ≈ −0.001),
B and B′ are evaluated at clip(s) and B″ is zero (docs/walking.md: zeroing B′ there instead gives a
≈ 330 N·m torque spike at every touchdown).
"""

from __future__ import annotations

import bisect
import dataclasses
import functools
import json
import math

import numpy as np

from biped_env.model.mjcf import asset_path

__all__ = ["GAIT_FILE", "Gait", "VirtualConstraints", "gait_from_data", "joint_from_theta", "load_gait",
           "read_gait", "theta_from_joint"]

GAIT_FILE = "rabbit_gait_0p75.json"


@dataclasses.dataclass(frozen=True, eq=False)
class Gait:
    """The gait's numbers (SI units). Joint coordinates q = [x, z, pitch, hip_st, knee_st, hip_sw,
    knee_sw] (m, rad), stance foot at the origin.

    Attributes:
      alpha: (4, 6) Bezier coefficients of the outputs (hip_st, knee_st, hip_sw, knee_sw), rad.
      theta_plus, theta_minus: phase angle θ_p at the start and the end of a step, rad.
      step_duration, step_length, speed: the periodic orbit's T (s), L (m) and L/T (m/s).
      poincare_slope: dominant eigenvalue of the orbit's Poincaré return map (data), -.
      q_start, dq_start: (7,) the orbit's fixed point just after a touchdown (m, rad; m/s, rad/s).
      orbit_t, orbit_q, orbit_dq, orbit_tau, orbit_grf: the orbit sampled over one step
        (s; m, rad; m/s, rad/s; N·m; N).
      slope_deg: the terrain slope the gait was made for, degrees (> 0 uphill; 0 for the shipped one).
      name: a label (the file's ``name``).
      source: where it came from: a file path, "library", "interpolated …" (for reports).
    """

    alpha: np.ndarray
    theta_plus: float
    theta_minus: float
    step_duration: float
    step_length: float
    speed: float
    poincare_slope: float
    q_start: np.ndarray
    dq_start: np.ndarray
    orbit_t: np.ndarray
    orbit_q: np.ndarray
    orbit_dq: np.ndarray
    orbit_ddq: np.ndarray
    orbit_tau: np.ndarray
    orbit_grf: np.ndarray
    slope_deg: float = 0.0
    name: str = ""
    source: str = ""

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, np.ndarray):
                value.flags.writeable = False

    @property
    def phase_span(self) -> float:
        """θ⁻ − θ⁺, rad."""
        return self.theta_minus - self.theta_plus

    @property
    def peak_torque(self) -> np.ndarray:
        """The orbit's peak |τ| per joint (hip_st, knee_st, hip_sw, knee_sw), N·m."""
        return np.abs(self.orbit_tau).max(axis=0)


@functools.lru_cache(maxsize=1)
def load_gait() -> Gait:
    """The shipped gait (read once)."""
    return read_gait(asset_path(GAIT_FILE))


def read_gait(path) -> Gait:
    """A gait from a JSON file of the shipped format (``bezier_phase`` and
    ``hzd_orbit_full_dynamics`` blocks; the optimizer's files, ``biped_env.gaits``, have them too).

    Raises:
      ValueError: naming the file, when it is not such a gait file."""
    try:
        with open(path, encoding="utf-8") as handle:
            data = json.load(handle)
    except (OSError, json.JSONDecodeError) as err:
        raise ValueError(f"gait: cannot read a gait JSON file from {str(path)!r}: {err}") from err
    try:
        return gait_from_data(data, source=str(path))
    except (KeyError, TypeError, ValueError) as err:
        raise ValueError(f"gait: {str(path)!r} is not a gait file (bezier_phase, hzd_orbit_full_dynamics): "
                         f"{err!r}") from err


def gait_from_data(data: dict, source: str = "") -> Gait:
    """A :class:`Gait` from a gait file's parsed JSON."""
    bezier = data["bezier_phase"]
    orbit = data["hzd_orbit_full_dynamics"]
    gait = Gait(
        alpha=np.array(bezier["alpha"], dtype=np.float64),
        theta_plus=float(bezier["theta_plus"]),
        theta_minus=float(bezier["theta_minus"]),
        step_duration=float(orbit["duration_s"]),
        step_length=float(orbit["length_m"]),
        speed=float(orbit["speed_mps"]),
        poincare_slope=float(orbit["poincare_slope"]),
        q_start=np.array(orbit["q"][0], dtype=np.float64),
        dq_start=np.array(orbit["dq"][0], dtype=np.float64),
        orbit_t=np.array(orbit["t"], dtype=np.float64),
        orbit_q=np.array(orbit["q"], dtype=np.float64),
        orbit_dq=np.array(orbit["dq"], dtype=np.float64),
        orbit_ddq=np.array(orbit["ddq"], dtype=np.float64),
        orbit_tau=np.array(orbit["tau"], dtype=np.float64),
        orbit_grf=np.array(orbit["grf"], dtype=np.float64),
        slope_deg=float(data.get("slope_deg", 0.0)),
        name=str(data.get("name", "")),
        source=source,
    )
    if gait.alpha.shape != (4, 6) or gait.orbit_q.ndim != 2 or gait.orbit_q.shape[1] != 7:
        raise ValueError(f"alpha must be 4 × 6 and the orbit's q N × 7, got {gait.alpha.shape}, "
                         f"{gait.orbit_q.shape}")
    return gait


class VirtualConstraints:
    """The phase-based Bezier constraints of a :class:`Gait` and the reference they define.

    The reference is linear in a few **phase features** (the Bezier polynomials in power form):
    [θ̄, θ̇̄, θ̈̄] = R·f with

        f = [θ_p, θ̇_p, θ̈_p*, x⁰ … x⁵, ṡ·x⁰ … ṡ·x⁴, ṡ²·x⁰ … ṡ²·x³, s̈*·x⁰ … s̈*·x⁴],

    x = clip(s, 0, 1) and the ṡ² block zero outside [0, 1] (B″ = 0 there). :meth:`phase_features`
    computes f on Python floats (the walking core's hot path, which folds R into its observation
    matrix); :attr:`reference_matrix` is R (15 × 23: rows θ̄, θ̇̄, θ̈̄ in rad, rad/s, rad/s²).
    """

    # Index of x = clip(s) in the features (the observation's phase).
    FEATURE_PHASE = 4
    N_FEATURES = 23

    def __init__(self, gait: Gait | None = None) -> None:
        self.gait = load_gait() if gait is None else gait
        alpha = self.gait.alpha
        power = np.zeros_like(alpha)  # B(s) = Σ_j c_j s^j, from the Bernstein form
        for j in range(6):
            for k in range(j + 1):
                power[:, j] += alpha[:, k] * math.comb(5, k) * math.comb(5 - k, j - k) * (-1.0) ** (j - k)
        self._c0 = [row[::-1].tolist() for row in power]  # highest power first, for Horner
        self._c1 = [[(j + 1) * row[j + 1] for j in range(5)][::-1] for row in power.tolist()]
        self._c2 = [[(j + 2) * (j + 1) * row[j + 2] for j in range(4)][::-1] for row in power.tolist()]
        self.theta_plus = self.gait.theta_plus
        self.inv_span = 1.0 / self.gait.phase_span
        # Phase acceleration feed-forward θ̈_p*(s) of the orbit (rad/s²), tabulated on its samples.
        g = self.gait
        theta_p = g.orbit_q[:, 2] + g.orbit_q[:, 3] + 0.5 * g.orbit_q[:, 4]
        self._s_table = ((theta_p - g.theta_plus) * self.inv_span).tolist()
        self._pdd_table = (g.orbit_ddq[:, 2] + g.orbit_ddq[:, 3] + 0.5 * g.orbit_ddq[:, 4]).tolist()
        self._s_first, self._s_last = self._s_table[0], self._s_table[-1]
        self._pdd_first, self._pdd_last = self._pdd_table[0], self._pdd_table[-1]
        self.reference_matrix = _reference_matrix(power)
        self.reference_matrix.flags.writeable = False

    def phase(self, theta: np.ndarray) -> np.ndarray:
        """s = ((θ1 + θ2)/2 − θ⁺)/(θ⁻ − θ⁺), (N,)."""
        return (0.5 * (theta[:, 0] + theta[:, 1]) - self.theta_plus) * self.inv_span

    def outputs_row(self, s: float) -> tuple[list[float], list[float], list[float]]:
        """B(clip s), B′(clip s) and B″(s) (0 outside [0, 1]) of the four outputs (rad per unit
        phase), by Horner's rule."""
        x = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
        y = [((((a * x + b) * x + c) * x + d) * x + e) * x + f for a, b, c, d, e, f in self._c0]
        dy = [(((a * x + b) * x + c) * x + d) * x + e for a, b, c, d, e in self._c1]
        if 0.0 <= s <= 1.0:
            ddy = [((a * x + b) * x + c) * x + d for a, b, c, d in self._c2]
        else:
            ddy = [0.0, 0.0, 0.0, 0.0]
        return y, dy, ddy

    def outputs(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`outputs_row` for each s of an (N,) array: three (N, 4) arrays."""
        rows = [self.outputs_row(float(x)) for x in s]
        return tuple(np.array([row[k] for row in rows]).reshape(len(rows), 4) for k in range(3))

    def phase_acceleration(self, s: float) -> float:
        """The orbit's θ̈_p*(s) (rad/s²), linear between its samples, held past the ends."""
        table = self._s_table
        if s <= table[0]:
            return self._pdd_table[0]
        if s >= table[-1]:
            return self._pdd_table[-1]
        k = bisect.bisect_right(table, s) - 1
        w = (s - table[k]) / (table[k + 1] - table[k])
        return self._pdd_table[k] + w * (self._pdd_table[k + 1] - self._pdd_table[k])

    def phase_features(self, t1: float, t2: float, r1: float, r2: float) -> tuple[float, list[float]]:
        """Phase s and the 23 features f (see the class doc) for θ1, θ2 (rad) and θ̇1, θ̇2
        (rad/s) of one copy, on Python floats (:meth:`phase_acceleration` inlined)."""
        inv_span = self.inv_span
        p = 0.5 * (t1 + t2)
        p_dot = 0.5 * (r1 + r2)
        s = (p - self.theta_plus) * inv_span
        s_dot = p_dot * inv_span
        if s <= self._s_first:
            p_ddot = self._pdd_first
        elif s >= self._s_last:
            p_ddot = self._pdd_last
        else:
            table, pdd = self._s_table, self._pdd_table
            k = bisect.bisect_right(table, s) - 1
            w = (s - table[k]) / (table[k + 1] - table[k])
            p_ddot = pdd[k] + w * (pdd[k + 1] - pdd[k])
        s_ddot = p_ddot * inv_span
        if 0.0 <= s <= 1.0:
            x = s
            v = s_dot * s_dot  # B″ is zero outside [0, 1] (module doc)
        else:
            x = 0.0 if s < 0.0 else 1.0
            v = 0.0
        x2 = x * x
        x3 = x2 * x
        x4 = x3 * x
        return s, [p, p_dot, p_ddot, 1.0, x, x2, x3, x4, x4 * x,
                   s_dot, s_dot * x, s_dot * x2, s_dot * x3, s_dot * x4,
                   v, v * x, v * x2, v * x3,
                   s_ddot, s_ddot * x, s_ddot * x2, s_ddot * x3, s_ddot * x4]

    def reference_row(self, t1: float, t2: float, r1: float, r2: float) -> tuple[float, list[float]]:
        """Phase s and [θ̄, θ̇̄, θ̈̄] (15 floats: rad, rad/s, rad/s²) for θ1, θ2 (rad) and θ̇1, θ̇2
        (rad/s) of one copy: R·f (see the class doc)."""
        s, features = self.phase_features(t1, t2, r1, r2)
        return s, (self.reference_matrix @ np.array(features)).tolist()

    def reference(self, theta: np.ndarray, theta_dot: np.ndarray, ref: np.ndarray,
                  ref_dot: np.ndarray, ref_ddot: np.ndarray) -> np.ndarray:
        """Write θ̄, θ̇̄, θ̈̄ (rad, rad/s, rad/s²; each (N, 5)) for the measured θ, θ̇; return s."""
        s = np.zeros(theta.shape[0])
        for i in range(theta.shape[0]):
            s[i], row = self.reference_row(float(theta[i, 0]), float(theta[i, 1]), float(theta_dot[i, 0]),
                                           float(theta_dot[i, 1]))
            ref[i], ref_dot[i], ref_ddot[i] = row[0:5], row[5:10], row[10:15]
        return s


def _reference_matrix(power: np.ndarray) -> np.ndarray:
    """R (15 × 23) of the class doc from the outputs' power-form coefficients ``power`` (4 × 6,
    ascending, rad): θ̄ = Φ(θ_p, C0·X), θ̇̄ = Φ(θ̇_p, C1·ṡX), θ̈̄ = Φ(θ̈_p*, C2·ṡ²X + C1·s̈*X)."""
    c1 = np.array([(j + 1) * power[:, j + 1] for j in range(5)]).T  # B′, ascending (4 × 5)
    c2 = np.array([(j + 2) * (j + 1) * power[:, j + 2] for j in range(4)]).T  # B″ (4 × 4)
    # Φ(p, y) = p·(1, 1, 1, 1, 1) + Y·y (see _phi)
    y = np.array([[0.0, 0.5, 0.0, 0.0], [0.0, -0.5, 0.0, 0.0], [-1.0, -0.5, 0.0, 0.0],
                  [-1.0, -0.5, 1.0, 0.0], [-1.0, -0.5, 1.0, 1.0]])
    r = np.zeros((15, VirtualConstraints.N_FEATURES))
    r[0:5, 0] = r[5:10, 1] = r[10:15, 2] = 1.0
    r[0:5, 3:9] = y @ power
    r[5:10, 9:14] = y @ c1
    r[10:15, 14:18] = y @ c2
    r[10:15, 18:23] = y @ c1
    return r


def _phi(p: float, y: list[float]) -> list[float]:
    """Φ(p, y) on floats: the pose (or rates) with phase angle p and outputs y."""
    half = 0.5 * y[1]
    t2 = p - half
    t3 = t2 - y[0]
    t4 = t3 + y[2]
    return [p + half, t2, t3, t4, t4 + y[3]]


def joint_from_theta(theta: np.ndarray) -> np.ndarray:
    """(pitch, hip_st, knee_st, hip_sw, knee_sw) from θ (rad), (..., 5) (docs/walking.md's inverse map)."""
    theta = np.asarray(theta, dtype=np.float64)
    return np.stack([theta[..., 2], theta[..., 1] - theta[..., 2], theta[..., 0] - theta[..., 1],
                     theta[..., 3] - theta[..., 2], theta[..., 4] - theta[..., 3]], axis=-1)


def theta_from_joint(q: np.ndarray) -> np.ndarray:
    """θ from (pitch, hip_st, knee_st, hip_sw, knee_sw) (rad), (..., 5)."""
    q = np.asarray(q, dtype=np.float64)
    t2 = q[..., 0] + q[..., 1]
    t4 = q[..., 0] + q[..., 3]
    return np.stack([t2 + q[..., 2], t2, q[..., 0], t4, t4 + q[..., 4]], axis=-1)


