"""The pinned biped's MJCF build: the only module that knows its MuJoCo element names and indices.

Everything else asks :class:`ModelIndex` for addresses and maps. :func:`load_model` reads
``assets/scene.xml`` (which includes ``assets/biped5.xml``), re-applies a parameter set from
:mod:`biped_env.model.params` to the bodies, geoms and sensor sites through ``mujoco.MjSpec``, configures
the motors (current limit, current-loop lag, unactuated ankle) and compiles.

The axes map ``θ = A·q`` (absolute link angles from joint angles, docs/model.md) is derived from the
compiled kinematic tree rather than written down: θ_k is the sum of the hinge angles on the path
from the world to link k's body. For the pinned biped it is the lower-triangular matrix of ones.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np

from biped_env.model.actuators import apply_actuators
from biped_env.model.axes import AXIS_NAMES, JOINT_NAMES
from biped_env.model.dynamics import LINK_POINTS_UP
from biped_env.model.foot import FootParams
from biped_env.model.mjcf import ModelConfig, find_element, resolve_xml, spec_from_file
from biped_env.model.params import BipedParams

__all__ = [
    "AXIS_NAMES",
    "JOINT_NAMES",
    "ModelIndex",
    "load_model",
]

# Bodies whose position is the proximal end of each link's child (body, parent link index).
_CHILD_AT_TIP = {"stance_thigh": 0, "torso": 1, "swing_shank": 3}
# Accelerometer sites sit on each link's axis at these fractions of its length.
_ACCEL_FRACTIONS = (0.1, 0.9)
# Ratio of the (irrelevant, out-of-plane) axial inertia to the hinge-axis inertia.
_AXIAL_INERTIA_RATIO = 0.05

# The ankle's load sensors (added on load if the MJCF lacks them), at this site on the shank.
_ANKLE_LOAD_SITE = "stance_ankle_load"
_ANKLE_LOAD_SENSORS = ("stance_ankle_force", "stance_ankle_torque", "stance_ankle_xaxis")


@dataclasses.dataclass(frozen=True)
class ModelIndex:
    """Addresses into MjModel/MjData, and the constant maps derived from the tree.

    Attributes:
      qpos_adr, dof_adr: (5,) int, the five hinges in JOINT_NAMES order.
      link_body_ids: (5,) int, bodies of links 1…5.
      torso_body_id: int.
      axis_from_joint: A (5×5), θ = A·q (rad).
      actuated_joints: indices (into JOINT_NAMES) of the joints that have a motor, in
        actuator order.
      accel_adr: first sensordata address of the 10 accelerometers (30 values, link-major,
        proximal then distal, xyz in the site frame).
      accel_spacing: (5,) signed distance distal − proximal site along each link's body z, m.
      current_adr: first sensordata address of the motor-current sensors (one per actuator).
      motor_constant: joint torque per motor current N·Km of each actuator (its gear), N·m/A,
        shape (n_actuators,).
      armature: reflected rotor inertia N²·J_m of the five hinges, kg·m², (5,) (0 without a motor).
      ankle_load_adr: first sensordata address of the ankle's force (3), torque (3) and frame
        x-axis (3) sensors: the world's wrench on the stance shank at the ankle, in the shank's
        frame, and that frame's x axis in the world (all of the step's start state).
    """

    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    link_body_ids: np.ndarray
    torso_body_id: int
    axis_from_joint: np.ndarray
    actuated_joints: tuple[int, ...]
    accel_adr: int
    accel_spacing: np.ndarray
    current_adr: int
    motor_constant: np.ndarray
    armature: np.ndarray
    ankle_load_adr: int


def _apply_params(spec: mujoco.MjSpec, params: BipedParams, path: Path) -> None:
    """Write masses, inertias, CoMs and lengths into the bodies, geoms and sites."""
    for k, link in enumerate(params.links):
        body = find_element(spec.body, "body", AXIS_NAMES[k], path)
        up = LINK_POINTS_UP[k]
        body.mass = link.mass
        body.ipos = [0.0, 0.0, up * link.com]
        body.inertia = [link.inertia, link.inertia, _AXIAL_INERTIA_RATIO * link.inertia]
        find_element(spec.geom, "geom", f"{AXIS_NAMES[k]}_visual", path).fromto = [
            0.0, 0.0, 0.0, 0.0, 0.0, up * link.length
        ]
        for end, fraction in zip(("proximal", "distal"), _ACCEL_FRACTIONS, strict=True):
            site = find_element(spec.site, "site", f"{AXIS_NAMES[k]}_accel_{end}", path)
            site.pos = [0.0, 0.0, up * fraction * link.length]
    for body_name, parent in _CHILD_AT_TIP.items():
        parent_link = params.links[parent]
        find_element(spec.body, "body", body_name, path).pos = [
            0.0, 0.0, LINK_POINTS_UP[parent] * parent_link.length
        ]
    foot = -params.links[4].length
    for getter, name in ((spec.site, "swing_foot"), (spec.geom, "swing_foot_collision")):
        element = getter(name)
        if element is not None:
            element.pos = [0.0, 0.0, foot]


def _configure_motors(spec: mujoco.MjSpec, config: ModelConfig, path: Path) -> None:
    """Motors through :func:`biped_env.model.actuators.apply_actuators`: ctrl = torque command τ
    (N·m), actuator force = motor current I = τ/(N·Km) (A, what the actuatorfrc sensor reads),
    joint torque N·Km·I; reflected rotor inertia, gearbox friction, limits, current-loop lag."""
    driven = list(range(len(JOINT_NAMES)))
    for name in JOINT_NAMES:
        actuator = find_element(spec.actuator, "actuator", name, path)
        find_element(spec.joint, "joint", name, path)
        if name == "ankle" and not config.actuated_ankle:
            spec.delete(find_element(spec.sensor, "sensor", "ankle_current", path))
            spec.delete(actuator)
            driven.remove(0)
    names = [JOINT_NAMES[j] for j in driven]
    apply_actuators(spec, config.actuators.take(driven, len(JOINT_NAMES)), names, names,
                    current_limit=config.current_limit, current_lag=config.current_lag)


def _add_foot(spec: mujoco.MjSpec, foot: FootParams, path: Path) -> None:
    """Size the drawn stance foot to ``foot`` and add the ankle's force/torque sensors (last in
    sensordata; the accelerometers already make MuJoCo compute the interaction forces)."""
    visual = spec.geom("stance_foot_visual")
    if visual is not None:
        half_height = 0.5 * foot.ankle_height if foot.ankle_height > 0 else 0.005
        visual.size = [0.5 * foot.length, visual.size[1], half_height]
        visual.pos = [foot.centre, 0.0, -half_height]
    if spec.sensor(_ANKLE_LOAD_SENSORS[0]) is not None:
        return
    shank = find_element(spec.body, "body", AXIS_NAMES[0], path)
    if spec.site(_ANKLE_LOAD_SITE) is None:
        shank.add_site(name=_ANKLE_LOAD_SITE, pos=[0.0, 0.0, 0.0], group=4)
    sensor = mujoco.mjtSensor
    kinds = (sensor.mjSENS_FORCE, sensor.mjSENS_TORQUE, sensor.mjSENS_FRAMEXAXIS)
    for name, kind in zip(_ANKLE_LOAD_SENSORS, kinds, strict=True):
        spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=_ANKLE_LOAD_SITE)


def _sensor_adr(model: mujoco.MjModel, name: str) -> int:
    return int(model.sensor_adr[model.sensor(name).id])


def _index(model: mujoco.MjModel) -> ModelIndex:
    joint_ids = [model.joint(name).id for name in JOINT_NAMES]
    link_ids = np.array([model.body(name).id for name in AXIS_NAMES])
    axis_from_joint = np.zeros((5, 5))
    for k, body in enumerate(link_ids):
        while body != 0:
            for j, joint in enumerate(joint_ids):
                if model.jnt_bodyid[joint] == body:
                    axis_from_joint[k, j] = 1.0
            body = model.body_parentid[body]
    qpos_adr = np.array([model.jnt_qposadr[j] for j in joint_ids])
    dof_adr = np.array([model.jnt_dofadr[j] for j in joint_ids])
    for name, adr in (("qpos", qpos_adr), ("dof", dof_adr)):
        if not np.array_equal(adr, adr[0] + np.arange(5)):
            raise ValueError(f"the five hinges' {name} addresses must be contiguous, got {adr}")
    accel_names = [f"{link}_accel_{end}" for link in AXIS_NAMES for end in ("proximal", "distal")]
    accel_adrs = [_sensor_adr(model, name) for name in accel_names]
    if accel_adrs != list(range(accel_adrs[0], accel_adrs[0] + 3 * len(accel_adrs), 3)):
        raise ValueError("the accelerometer sensors must be contiguous, link-major, proximal first")
    site_z = np.array([model.site(name).pos[2] for name in accel_names]).reshape(5, 2)
    actuated = tuple(
        JOINT_NAMES.index(model.joint(model.actuator_trnid[a, 0]).name) for a in range(model.nu)
    )
    current_adrs = [_sensor_adr(model, f"{JOINT_NAMES[j]}_current") for j in actuated]
    ankle_load = [_sensor_adr(model, name) for name in _ANKLE_LOAD_SENSORS]
    if ankle_load != [ankle_load[0], ankle_load[0] + 3, ankle_load[0] + 6]:
        raise ValueError("the ankle force, torque and x-axis sensors must be adjacent")
    if current_adrs != list(range(current_adrs[0], current_adrs[0] + len(current_adrs))):
        raise ValueError("the current sensors must be contiguous, in actuator order")
    return ModelIndex(
        qpos_adr=qpos_adr,
        dof_adr=dof_adr,
        link_body_ids=link_ids,
        torso_body_id=int(model.body("torso").id),
        axis_from_joint=axis_from_joint,
        actuated_joints=actuated,
        accel_adr=accel_adrs[0],
        accel_spacing=site_z[:, 1] - site_z[:, 0],
        current_adr=current_adrs[0],
        motor_constant=model.actuator_gear[:, 0].copy(),
        armature=model.dof_armature[dof_adr].copy(),
        ankle_load_adr=ankle_load[0],
    )


def load_model(config: ModelConfig | None = None) -> tuple[mujoco.MjModel, ModelIndex]:
    """Compile the biped for ``config`` and index it.

    Raises:
      FileNotFoundError: ``config.xml_file`` does not exist (the message names the file).
      ValueError: the file does not parse, or lacks a named element the env needs.
    """
    config = ModelConfig() if config is None else config
    path = resolve_xml(config.xml_file)
    spec = spec_from_file(path)
    spec.option.timestep = config.timestep
    _apply_params(spec, config.params, path)
    _configure_motors(spec, config, path)
    _add_foot(spec, config.foot, path)
    try:
        model = spec.compile()
    except ValueError as err:
        raise ValueError(f"xml_file: could not compile MJCF model '{path}': {err}") from err
    return model, _index(model)
