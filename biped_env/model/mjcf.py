"""The MJCF plumbing both worlds share: the shipped asset files, the compiled-model settings
(:class:`ModelConfig`) and the checked MjSpec helpers (parse, find a named element).

The pinned build is :mod:`biped_env.pinned.model`; the floor (walking) build is
:mod:`biped_env.walking.model`. Both read a scene file through :func:`spec_from_file` and look up
named elements through :func:`find_element`, so a broken ``xml_file`` is reported the same way.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import mujoco

from biped_env.model.actuators import PAPER_ACTUATORS, ActuatorParams, resolve_actuators
from biped_env.model.checks import finite_number
from biped_env.model.foot import DEFAULT_FOOT, FootParams
from biped_env.model.params import RABBIT, BipedParams

__all__ = ["BASE_MODES", "ModelConfig", "asset_path", "check_positive", "find_element", "resolve_floor_xml",
           "resolve_xml", "spec_from_file"]

BASE_MODES = ("pinned", "floor")


def asset_path(name: str = "scene.xml") -> Path:
    """Path of a shipped MJCF file: ``assets/`` of a source checkout, else the package data."""
    checkout = Path(__file__).resolve().parents[2]
    if (checkout / "pyproject.toml").is_file() and (checkout / "assets" / name).is_file():
        return checkout / "assets" / name
    from importlib.resources import files

    return Path(str(files("biped_env.assets") / name))


@dataclasses.dataclass(frozen=True)
class ModelConfig:
    """What is compiled into the MjModel.

    Attributes:
      params: link parameters (default RABBIT).
      timestep: physics timestep, s.
      actuated_ankle: if False, the ankle motor is removed (a passive, frictionless ankle).
      current_limit: motor current limit, A (MuJoCo ``forcerange``: the actuator force is the
        current); None = unlimited.
      current_lag: time constant of a first-order current loop, s (MuJoCo ``filterexact``
        actuator dynamics); None = ideal current source, as in the paper.
      xml_file: scene file to load; None = the shipped ``scene.xml``.
      base: how the robot is held: "pinned" (stance foot fixed, docs/model.md; :func:`load_model`) or
        "floor" (a floating base on a floor, the walking mode; :mod:`biped_env.walking.model`).
      actuators: the motors and gearboxes (:mod:`biped_env.model.actuators`), an ActuatorParams or a
        preset name ("paper", the default, or "rabbit"); per-joint values in JOINT_NAMES order.
        ``current_limit`` and ``current_lag`` above, when given, apply on top of it (the smaller
        current limit; the given lag).
      foot: the stance foot's sole (:mod:`biped_env.model.foot`); sizes the drawn foot. The reaction
        is reported by the env whatever the foot.
    """

    params: BipedParams = RABBIT
    timestep: float = 0.001
    actuated_ankle: bool = True
    current_limit: float | None = None
    current_lag: float | None = None
    xml_file: str | os.PathLike | None = None
    base: str = "pinned"
    actuators: ActuatorParams | str = PAPER_ACTUATORS
    foot: FootParams = DEFAULT_FOOT

    def __post_init__(self) -> None:
        object.__setattr__(self, "actuators", resolve_actuators(self.actuators))
        if not isinstance(self.foot, FootParams):
            raise TypeError(f"foot must be a FootParams, got {type(self.foot).__name__}")
        if not isinstance(self.params, BipedParams):
            raise TypeError(f"params must be a BipedParams, got {type(self.params).__name__}")
        check_positive("timestep", self.timestep)
        if not isinstance(self.actuated_ankle, bool):
            raise TypeError(f"actuated_ankle must be a bool, got {self.actuated_ankle!r}")
        if self.current_limit is not None:
            check_positive("current_limit", self.current_limit)
        if self.current_lag is not None:
            check_positive("current_lag", self.current_lag)
        if self.xml_file is not None and not isinstance(self.xml_file, (str, os.PathLike)):
            raise TypeError(f"xml_file must be a path, got {type(self.xml_file).__name__}")
        if self.base not in BASE_MODES:
            raise ValueError(f"base must be one of {BASE_MODES}, got {self.base!r}")


def check_positive(name: str, value: object) -> None:
    """A positive, finite number, else an error naming ``name``."""
    finite_number(name, value, positive=True)


def resolve_xml(xml_file: str | os.PathLike | None, default: str = "scene.xml") -> Path:
    path = asset_path(default) if xml_file is None else Path(xml_file)
    if not path.is_file():
        raise FileNotFoundError(f"xml_file: MJCF model file not found: '{path}'")
    return path


def resolve_floor_xml(xml_file: str | os.PathLike | None) -> Path:
    """The walking scene: ``xml_file`` or the shipped ``biped5_walk.xml``."""
    return resolve_xml(xml_file, "biped5_walk.xml")


def spec_from_file(path: Path) -> mujoco.MjSpec:
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as err:
        raise ValueError(f"xml_file: could not parse MJCF model '{path}': {err}") from err


def find_element(getter, kind: str, name: str, path: Path):
    element = getter(name)
    if element is None:
        raise ValueError(f"xml_file: model '{path}' has no {kind} named '{name}'")
    return element
