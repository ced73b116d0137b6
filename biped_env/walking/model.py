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
* ``foot_pad="rigid"`` (or None): ``solref = (0.002 s, 1)``, a critically damped contact
  with a time constant of two timesteps (MuJoCo's stability bound), so the impact is over in one
  or two steps, as the rigid impact map assumes; ``solimp = (0.95, 0.99, 0.001 m)``: stiff at once.
  Measured (10 s from reset(seed=0), AFC-CA, PD and computed torque): in mid-stance the foot sits
  2–3 µm deep (≈ 1.1·10⁸ N/m), impacts sink it ≤ 0.65 mm and peak at 25.8–26.3 kN in one 1 ms
  step; at the end of every stance the contact breaks for single 1 ms steps every 6–11 ms (105–142
  times in 10 s), the force alternating between 0 and about twice its value. ``foot_contact`` and
  the touchdown read whether the foot has a contact;
* the default, ``foot_pad="switch"`` (:data:`SWITCH_PAD`): the chatter-free contact (no loss in 10 s outside
  the 15 ms after touchdowns, mid-stance sink 0.125 mm under ≈ 280 N, ≈ 2.2·10⁶ N/m, impacts ≤ 0.67 mm
  and 22.8–23.3 kN; ``tests/test_walk_terrain.py`` checks the sink and the peak) with
  the feet's **contact switches**: the ``touch`` sensor's normal force with hysteresis, closed
  above 0.1·m·g and open below 0.03·m·g (:class:`FootPad`'s ``switch_on``, ``switch_off``);
  speed and step length at 0.5 and 0.25 ms timesteps within 1 % and 0.2 % of 1 ms's;
  ``foot_pad="compliant"`` (:data:`COMPLIANT_PAD`): a rubber-like pad;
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
    "COMPLIANT_PAD",
    "FLOOR_JOINTS",
    "FOOT_RADIUS",
    "FloorIndex",
    "FootPad",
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
class FootPad:
    """A compliant foot pad: the feet's contact as a spring-damper of ``timeconst`` s and damping
    ratio ``dampratio`` (MuJoCo's solref in its time-constant form), with impedance ``solimp``
    (d0, d_width, width m), used for every contact of a foot (the feet take priority over the
    ground's own settings). The rigid contact (foot_pad="rigid") is solref (0.002 s, 1), solimp
    (0.95, 0.99, 0.001 m), the ground's; :data:`SWITCH_PAD` is the chatter-free contact.

    MuJoCo's reference acceleration of a contact, a_ref = −b·v − k·r with k = 1/(d_width²·τ²·ζ²)
    and b = 2/(d_width·τ) (per unit of the contact's effective mass): the effective stiffness
    depends on the mass the foot carries. Measured for :data:`COMPLIANT_PAD`: see its comment
    (and docs/walking.md).
    """

    timeconst: float
    dampratio: float = 1.0
    solimp: tuple[float, float, float] = (0.9, 0.95, 0.002)
    #: the contact switch (``foot_contact``, the touchdown): closed above switch_on·m·g, open below
    #: switch_off·m·g (hysteresis; m·g = the robot's weight, 314 N).
    switch_on: float = 0.1
    switch_off: float = 0.03

    def __post_init__(self) -> None:
        for name in ("timeconst", "dampratio"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0 \
                    or not np.isfinite(value):
                raise ValueError(f"foot_pad.{name} must be a positive number, got {value!r}")
        imp = tuple(float(v) for v in self.solimp)
        if len(imp) != 3 or not (0 < imp[0] < 1 and 0 < imp[1] < 1 and imp[2] > 0):
            raise ValueError(f"foot_pad.solimp must be (d0, d_width, width) with 0 < d < 1, width > 0, "
                             f"got {self.solimp!r}")
        object.__setattr__(self, "solimp", imp)
        if not (isinstance(self.switch_on, (int, float)) and isinstance(self.switch_off, (int, float))
                and 0 <= self.switch_off < self.switch_on < 1):
            raise ValueError(f"foot_pad.switch_on and switch_off must be fractions with 0 ≤ switch_off < "
                             f"switch_on < 1, got {self.switch_on!r}, {self.switch_off!r}")


# A rubber-like pad: a 20 ms time constant (10× the stiff contact's), critically damped, impedance
# 0.5 at first touch rising to 0.9 at 3 mm. Measured (10 s from reset(seed=0), AFC-CA, PD and
# computed torque; tests/test_walk_terrain.py test_the_compliant_pad_is_softer_and_lowers_the_impact):
# in mid-stance the foot sinks 1.86-1.87 mm under 282-286 N, an effective stiffness of
# 1.5·10⁵ N/m (the default switch contact: 0.125 mm, 2.2·10⁶ N/m); impacts peak at 1.73-1.77 kN (5.6·m·g;
# the default 22.8-23.3 kN) and sink the foot 5.9-6.1 mm, spread over ~10 ms, so the joint-level
# controllers command up to 0.5-1.5 kN·m (clipped at the 150 N·m limit) in the impact's steps;
# no stance-foot contact loss; speeds AFC-CA 0.751, PD 0.786, CT 0.754 m/s.
COMPLIANT_PAD = FootPad(timeconst=0.02, dampratio=1.0, solimp=(0.5, 0.9, 0.003))

# The chatter-free contact: as stiff as the rigid contact's time constant (2 ms), damping ratio 2,
# impedance 0.7 at first touch rising to 0.95 at 0.5 mm, with the contact switch (0.1·m·g on,
# 0.03·m·g off). Measured (10 s from reset(seed=0), AFC-CA, PD, CT): no stance-foot contact loss
# outside 15 ms after a touchdown (the rigid contact: 106, 142 and 105 single-step losses at the
# end of stances), mid-stance sink 0.125 mm (the rigid contact: 2.5 µm), deepest ≤ 0.67 mm, impact peaks
# 22.8-23.3 kN (25.8-26.3), peak commands 120.5 / 139.8 / 86.1 N·m (93.6 / 139.9 / 73.6), speeds
# 0.7968 / 0.8347 / 0.8021 m/s (0.7941 / 0.8282 / 0.8002). The default of Biped5Walk-v0.
SWITCH_PAD = FootPad(timeconst=0.002, dampratio=2.0, solimp=(0.7, 0.95, 0.0005))


def as_foot_pad(value) -> FootPad | None:
    """``foot_pad`` checked: "switch" (:data:`SWITCH_PAD`, the default), "rigid" or None (the ground's
    stiff contact, whose switch reads the contact count), "compliant" (:data:`COMPLIANT_PAD`) or a
    :class:`FootPad`; TypeError naming ``foot_pad`` otherwise. Returns the FootPad, or None for rigid."""
    if value is None or value == "rigid":
        return None
    if isinstance(value, FootPad):
        return value
    if value == "compliant":
        return COMPLIANT_PAD
    if value == "switch":
        return SWITCH_PAD
    raise TypeError(f"foot_pad must be 'switch', 'rigid', 'compliant', None or a FootPad, got {value!r}")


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


def load_floor_model(config: ModelConfig, terrain: Terrain | None = None,
                     foot_pad: FootPad | None = None) -> tuple[mujoco.MjModel, FloorIndex]:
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
    if foot_pad is not None:
        for leg in (0, 1):
            foot = find_element(spec.geom, "geom", f"foot_{leg}", path)
            foot.solref = [foot_pad.timeconst, foot_pad.dampratio]
            foot.solimp = [*foot_pad.solimp, 0.5, 2.0]
            foot.priority = 1  # the pad's settings, not a mix with the ground's
    try:
        model = spec.compile()
    except ValueError as err:
        raise ValueError(f"xml_file: could not compile MJCF model '{path}': {err}") from err
    return model, _index(model)
