"""A sweep described in TOML, for ``python -m biped_env.experiments SWEEP.toml``.

Example (every key but ``[[controller]]`` is optional)::

    seeds = [0, 1, 2]                        # reset seeds (default [0])
    metrics = ["tracking", "effort", "disturbance", "pulses"]
    chunk_size = 48                          # jobs per batch / task

    [scenario]                               # the base Scenario: its fields and defaults
    duration = 2.0
    disturbance = "paper"

    [scenario_grid]                          # Scenario fields → values: the product is swept
    plant_mass_scale = [0.8, 1.0, 1.2]
    noise = [0.0, 1.0]

    [[controller]]
    kind = "afc"                             # a key of controllers.REGISTRY
    params = { filter_tau = 0.02 }           # fixed parameters
    grid = { k_in = [0.5, 1.0, 1.5] }        # parameters → values (product)

    [[controller]]
    kind = "pd"
    params = { mode = "inertia" }

TOML has no null: the string "none" stands for None (e.g. ``filter_tau = "none"`` = no filter,
``torque_limit = "none"``). A ``[[controller]]`` may override ``seeds``, ``metrics``, ``label``.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from biped_env.experiments.jobs import DEFAULT_METRICS, Job
from biped_env.experiments.scenario import Scenario
from biped_env.experiments.sweep import (
    DEFAULT_CHUNK_SIZE,
    DEFAULT_MAX_JOBS,
    ChainedJobs,
    GridJobs,
    _check_seeds,
    grid_size,
    too_many_jobs,
)
from biped_env.experiments.walking import WalkScenario, split_kind

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["load_sweep", "jobs_from_spec"]

_TOP_KEYS = {"seeds", "metrics", "chunk_size", "scenario", "scenario_grid", "controller", "name"}
_CONTROLLER_KEYS = {"kind", "params", "grid", "seeds", "metrics", "label"}


def _none(value: Any) -> Any:
    if isinstance(value, str) and value.lower() == "none":
        return None
    if isinstance(value, list):
        return [_none(v) for v in value]
    return value


# Keys whose string "none" is a name, not None (Scenario.disturbance = "none": no disturbance).
_NONE_IS_A_NAME = {"disturbance"}


def _table(spec: Mapping[str, Any], key: str, where: str) -> dict[str, Any]:
    value = spec.get(key, {})
    if not isinstance(value, Mapping):
        raise ValueError(f"{where}{key} must be a table, got {value!r}")
    return {k: v if k in _NONE_IS_A_NAME else _none(v) for k, v in value.items()}


def _lists(table: dict[str, Any], where: str) -> dict[str, list]:
    for k, v in table.items():
        if not isinstance(v, list) or not v:
            raise ValueError(f"{where}.{k} must be a non-empty list of values, got {v!r}")
    return table


def _scalar(value: Any, where: str) -> None:
    """A parameter value in a sweep file: a number, a string (or "none"), a boolean; not a list
    or a table."""
    if isinstance(value, (list, dict, Mapping)):
        raise ValueError(f"{where} must be a single value (a number or a string), got {value!r}")


def _check_controller_values(kind: str, params: Mapping[str, Any], param_grid: Mapping[str, list],
                             where: str) -> None:
    """Each parameter value against controller ``kind``'s parameters (names and types): the
    error names the key, e.g. controller[0].grid.k_in[2]."""
    from biped_env.experiments.jobs import _check_param_types

    items = [(f"{where}params.{k}", k, v) for k, v in params.items()]
    items += [(f"{where}grid.{k}[{i}]", k, v) for k, values in param_grid.items()
              for i, v in enumerate(values)]
    for key, name, value in items:
        _scalar(value, key)
        try:
            _check_param_types(kind, ((name, value),))
        except ValueError as err:
            raise ValueError(f"{key}: {err}") from None


def _strings(value: Any, where: str) -> tuple[str, ...]:
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
        raise ValueError(f"{where} must be a list of strings, got {value!r}")
    return tuple(value)


def _chunk_size(spec: Mapping[str, Any]) -> int:
    value = spec.get("chunk_size", DEFAULT_CHUNK_SIZE)
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"chunk_size must be a positive integer, got {value!r}")
    return value


def jobs_from_spec(spec: Mapping[str, Any],
                   max_jobs: int = DEFAULT_MAX_JOBS) -> tuple[Sequence[Job], dict[str, Any]]:
    """The jobs of a parsed sweep spec, and its settings (``chunk_size``, ``n_jobs``). Every key is
    checked first, and the number of jobs is counted before any is made: more than ``max_jobs``
    raise :class:`~biped_env.experiments.sweep.TooManyJobs`. Errors name the key.

    The jobs are a lazy sequence (:class:`~biped_env.experiments.sweep.ChainedJobs` of one
    :class:`~biped_env.experiments.sweep.GridJobs` per controller): indexing or iterating makes
    them, so a sweep of 10⁶ jobs is never held as a list (``list(jobs)`` makes one)."""
    from controllers import controller_class

    unknown = set(spec) - _TOP_KEYS
    if unknown:
        raise ValueError(f"sweep: unknown keys {sorted(unknown)} (known: {sorted(_TOP_KEYS)})")
    settings = {"chunk_size": _chunk_size(spec)}
    base = _table(spec, "scenario", "")
    env = base.pop("env", None)
    if env is not None:
        if not isinstance(env, Mapping):
            raise ValueError(f"scenario.env must be a table, got {env!r}")
        base["env"] = tuple(sorted(env.items()))
    try:  # world = "walking": a WalkScenario (biped_env.experiments.walking), else the pinned Scenario
        scenario = WalkScenario(**base) if base.get("world", "pinned") == "walking" else \
            Scenario(**{k: v for k, v in base.items() if not (k == "world" and v == "pinned")})
    except TypeError as err:
        raise ValueError(f"scenario: {err}") from None
    scen_grid = _lists(_table(spec, "scenario_grid", ""), "scenario_grid")
    seeds = _check_seeds(spec.get("seeds", [0]), "seeds")
    metrics = _strings(spec.get("metrics", list(DEFAULT_METRICS)), "metrics")
    controllers = spec.get("controller")
    if not isinstance(controllers, list) or not controllers:
        raise ValueError("sweep: at least one [[controller]] table (with kind = ...) is needed")
    plans = []
    for n, ctrl in enumerate(controllers):
        where = f"controller[{n}]."
        if not isinstance(ctrl, Mapping):
            raise ValueError(f"controller[{n}] must be a table, got {ctrl!r}")
        unknown = set(ctrl) - _CONTROLLER_KEYS
        if unknown:
            raise ValueError(f"{where[:-1]}: unknown keys {sorted(unknown)} "
                             f"(known: {sorted(_CONTROLLER_KEYS)})")
        if "kind" not in ctrl:
            raise ValueError(f"{where}kind is missing")
        try:
            controller_class(split_kind(ctrl["kind"])[1])  # "fp+afc": AFC-CA in the foot-placement layer
        except ValueError as err:
            raise ValueError(f"{where}kind: {err}") from None
        params = _table(ctrl, "params", where)
        param_grid = _lists(_table(ctrl, "grid", where), f"{where}grid")
        _check_controller_values(split_kind(ctrl["kind"])[1], params, param_grid, where)
        label = ctrl.get("label", "")
        if not isinstance(label, str):
            raise ValueError(f"{where}label must be a string, got {label!r}")
        plans.append(dict(kind=ctrl["kind"], seeds=_check_seeds(ctrl.get("seeds", seeds), f"{where}seeds"),
                          params=params, param_grid=param_grid,
                          metrics=_strings(ctrl.get("metrics", metrics), f"{where}metrics"), label=label))
    count = sum(grid_size(plan["seeds"], plan["param_grid"], scen_grid) for plan in plans)
    if count > max_jobs:
        raise too_many_jobs(count, max_jobs)
    jobs = ChainedJobs([GridJobs(scenario=scenario, scenario_grid=scen_grid, **plan) for plan in plans])
    settings["n_jobs"] = len(jobs)
    return jobs, settings


def load_sweep(path: os.PathLike | str,
               max_jobs: int = DEFAULT_MAX_JOBS) -> tuple[Sequence[Job], dict[str, Any]]:
    """Parse the TOML file at ``path`` (:func:`jobs_from_spec`)."""
    with open(Path(path), "rb") as file:
        spec = tomllib.load(file)
    return jobs_from_spec(spec, max_jobs)
