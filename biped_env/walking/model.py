"""The floor model of the walking mode: the only module that knows its MuJoCo names and indices.

:func:`load_floor_model` reads ``assets/biped5_walk.xml``, writes a parameter set from
:mod:`biped_env.model.params` into it (the same table as the pinned model: torso = link 3; both legs are
built from the hanging-leg entries, thigh = link 4 and shank = link 5, whose CoM distances are
measured from the hip and the knee), configures the geared motors and compiles.

Floating base (Gymnasium Walker2d, dm_control walker): ``qpos = [x, z, pitch, hip_0, knee_0,
hip_1, knee_1]``, x and z of the hip (m), pitch of the torso and the four relative hinge angles
(rad) in the gait data's convention (``assets/README.md`` ("Walking gait")).

Contact settings (docs/walking.md; chosen and checked in ``tests/test_walk.py``):

* feet: spheres of radius :data:`FOOT_RADIUS` (3 mm). The sphere rolls like a small ankle
  torque; r ≤ 5 mm keeps the step period within 1 % of the gait's;
* friction μ = 0.9 (the gait's impact needs 0.55, its stance ≤ 0.5), elliptic cone with
  ``impratio`` 10: the stance foot does not creep;
* ``solref = (0.002 s, 2)``: a time constant of two timesteps (MuJoCo's stability bound) with
  damping ratio 2 (overdamped: the foot does not rebound), so the impact is over in a few ms, as the
  rigid impact map assumes; ``solimp = (0.7, 0.95, 0.0005 m)``: the impedance rises from 0.7 at
  first touch to 0.95 at 0.5 mm. Measured (10 s from reset(seed=0), AFC-CA, PD and computed torque,
  ``tests/test_walk.py``): in mid-stance (s in 0.3–0.7) the foot sits 0.125–0.127 mm deep under
  277–281 N (≈ 2.2·10⁶ N/m), impacts sink it ≤ 0.67 mm and peak at 22.8–23.3 kN in one 1 ms step,
  and the stance foot never loses contact outside the 15 ms after a touchdown. The former
  (0.95, 0.99, 0.001 m), critically damped, left the foot 2–3 µm deep (≈ 1.1·10⁸ N/m; impacts
  25.8–26.3 kN): at the end of every stance the contact broke for single 1 ms steps every 6–11 ms
  (105–142 times in 10 s). Speed and step length at 0.5 and 0.25 ms timesteps are within 1 % and
  0.2 % of 1 ms's (``test_the_walk_converges_in_the_timestep``);
* the feet's **contact switches** (``foot_contact``, the touchdown): the ``touch`` sensor's normal
  force with hysteresis, closed above 0.1·m·g and open below 0.03·m·g
  (:data:`biped_env.walking.core.CONTACT_ON_FRACTION`, ``CONTACT_OFF_FRACTION``);
* ``implicitfast`` integrator, 1 ms timestep;
* links collide with the floor and any terrain (a fall), never with each other; the feet only
  with the ground (the contact sensors match every contact of a foot, with any geom).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from biped_env.model.actuators import apply_actuators
from biped_env.model.dynamics import LINK_POINTS_UP
from biped_env.model.mjcf import ModelConfig, find_element, resolve_floor_xml, spec_from_file
from biped_env.world.terrain import Terrain

__all__ = [
    "FLOOR_JOINTS",
    "FOOT_RADIUS",
    "FloorIndex",
    "LEG_BODIES",
    "load_floor_model",
]

# The floating base's joints, in qpos order.
FLOOR_JOINTS = ("rootx", "rootz", "pitch", "hip_0", "knee_0", "hip_1", "knee_1")
# Physical links with accelerometers, in sensordata order.
LINK_BODIES = ("torso", "thigh_0", "shank_0", "thigh_1", "shank_1")
LEG_BODIES = (("thigh_0", "shank_0"), ("thigh_1", "shank_1"))
MOTORS = ("hip_0", "knee_0", "hip_1", "knee_1")
# Sphere radius of the point feet, m (docs/walking.md: r ≤ 5 mm).
FOOT_RADIUS = 0.003
_ACCEL_FRACTIONS = (0.1, 0.9)
_AXIAL_INERTIA_RATIO = 0.05


@dataclasses.dataclass(frozen=True)
class FloorIndex:
    """Addresses into the floor model's MjModel/MjData.

    Attributes:
      body_ids: (5,) the bodies of LINK_BODIES (torso, thigh 0, shank 0, thigh 1, shank 1).
      torso_body_id: int.
      foot_geom_ids, foot_site_ids: (2,) per leg.
      floor_geom_id: int.
      accel_adr: first sensordata address of the 10 accelerometers (LINK_BODIES order, nearer the
        link's joint first, xyz in the site frame).
      accel_spacing: (5,) signed distance of the far site minus the near one along body z, m.
      current_adr: first sensordata address of the 4 current sensors (MOTORS order).
      contact_adr: (2,) sensordata address of each foot's contact sensor (found, fx, fy, fz: the
        net force, global frame, sign as MuJoCo reports it: of the foot on the floor).
      touch_adr: (2,) sensordata address of each foot's touch sensor (normal force, N).
      torque_constant: (4,) N·Km of each motor, N·m/A.
      foot_radius: m.
    """

    body_ids: np.ndarray
    torso_body_id: int
    foot_geom_ids: np.ndarray
    foot_site_ids: np.ndarray
    floor_geom_id: int
    accel_adr: int
    accel_spacing: np.ndarray
    current_adr: int
    contact_adr: np.ndarray
    touch_adr: np.ndarray
    torque_constant: np.ndarray
    foot_radius: float


def _apply_params(spec: mujoco.MjSpec, config: ModelConfig, path) -> None:
    params = config.params
    torso, thigh, shank = params.links[2], params.links[3], params.links[4]
    for name, link, up in (("torso", torso, 1.0), ("thigh_0", thigh, -1.0), ("shank_0", shank, -1.0),
                           ("thigh_1", thigh, -1.0), ("shank_1", shank, -1.0)):
        body = find_element(spec.body, "body", name, path)
        body.mass = link.mass
        body.ipos = [0.0, 0.0, up * link.com]
        body.inertia = [link.inertia, link.inertia, _AXIAL_INERTIA_RATIO * link.inertia]
        visual = find_element(spec.geom, "geom", f"{name}_visual", path)
        visual.fromto = [0.0, 0.0, 0.0, 0.0, 0.0, up * link.length]
        for end, fraction in zip(("proximal", "distal"), _ACCEL_FRACTIONS, strict=True):
            site = find_element(spec.site, "site", f"{name}_accel_{end}", path)
            site.pos = [0.0, 0.0, up * fraction * link.length]
    assert LINK_POINTS_UP[3] < 0 and LINK_POINTS_UP[4] < 0  # legs hang from the hip
    for leg in (0, 1):
        find_element(spec.body, "body", f"shank_{leg}", path).pos = [0.0, 0.0, -thigh.length]
        for getter, name in ((spec.geom, f"foot_{leg}"), (spec.site, f"foot_{leg}")):
            find_element(getter, "foot element", name, path).pos = [0.0, 0.0, -shank.length]
        find_element(spec.geom, "geom", f"foot_{leg}", path).size = [FOOT_RADIUS, 0.0, 0.0]


def _configure_motors(spec: mujoco.MjSpec, config: ModelConfig, path) -> None:
    """The geared motors, configured exactly as the pinned model's
    (:func:`biped_env.model.actuators.apply_actuators`): ctrl = joint torque τ (N·m), actuator force =
    current I = τ/(N·Km) (A), joint torque N·Km·I, armature N²·J_m, gearbox friction, limits and
    current-loop lag. Per-motor values in MOTORS order (hip_0, knee_0, hip_1, knee_1)."""
    for name in MOTORS:
        find_element(spec.joint, "joint", name, path)
        find_element(spec.actuator, "actuator", name, path)
    apply_actuators(spec, config.actuators, MOTORS, MOTORS, current_limit=config.current_limit,
                    current_lag=config.current_lag)


def _sensor_adr(model: mujoco.MjModel, name: str) -> int:
    return int(model.sensor_adr[model.sensor(name).id])


def _index(model: mujoco.MjModel) -> FloorIndex:
    for k, name in enumerate(FLOOR_JOINTS):
        joint = model.joint(name)
        if model.jnt_qposadr[joint.id] != k or model.jnt_dofadr[joint.id] != k:
            raise ValueError(f"the floor model's joints must come in the order {FLOOR_JOINTS}")
    accel_names = [f"{body}_accel_{end}" for body in LINK_BODIES for end in ("proximal", "distal")]
    accel_adrs = [_sensor_adr(model, name) for name in accel_names]
    if accel_adrs != list(range(accel_adrs[0], accel_adrs[0] + 30, 3)):
        raise ValueError("the accelerometer sensors must be contiguous, link-major, near site first")
    site_z = np.array([model.site(name).pos[2] for name in accel_names]).reshape(5, 2)
    current_adrs = [_sensor_adr(model, f"{name}_current") for name in MOTORS]
    if current_adrs != list(range(current_adrs[0], current_adrs[0] + 4)):
        raise ValueError("the current sensors must be contiguous, in motor order")
    return FloorIndex(
        body_ids=np.array([model.body(name).id for name in LINK_BODIES]),
        torso_body_id=int(model.body("torso").id),
        foot_geom_ids=np.array([model.geom(f"foot_{leg}").id for leg in (0, 1)]),
        foot_site_ids=np.array([model.site(f"foot_{leg}").id for leg in (0, 1)]),
        floor_geom_id=int(model.geom("floor").id),
        accel_adr=accel_adrs[0],
        accel_spacing=site_z[:, 1] - site_z[:, 0],
        current_adr=current_adrs[0],
        contact_adr=np.array([_sensor_adr(model, f"foot_{leg}_force") for leg in (0, 1)]),
        touch_adr=np.array([_sensor_adr(model, f"foot_{leg}_touch") for leg in (0, 1)]),
        torque_constant=model.actuator_gear[:, 0].copy(),
        foot_radius=float(model.geom_size[model.geom("foot_0").id, 0]),
    )


def load_floor_model(config: ModelConfig,
                     terrain: Terrain | None = None) -> tuple[mujoco.MjModel, FloorIndex]:
    """Compile the walking biped for ``config`` (``config.xml_file`` None = the shipped
    ``biped5_walk.xml``) on ``terrain`` (None: flat; its geometry is added beside the floor plane
    by :meth:`biped_env.world.terrain.Terrain.build`, which may move or tilt that plane) and index it."""
    path = resolve_floor_xml(config.xml_file)
    spec = spec_from_file(path)
    spec.option.timestep = config.timestep
    _apply_params(spec, config, path)
    _configure_motors(spec, config, path)
    if terrain is not None:
        terrain.build(spec, find_element(spec.geom, "geom", "floor", path))
    try:
        model = spec.compile()
    except ValueError as err:
        raise ValueError(f"xml_file: could not compile MJCF model '{path}': {err}") from err
    return model, _index(model)
