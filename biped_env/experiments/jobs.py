"""A :class:`Job` is one simulation: a controller kind with its parameters, in a scenario, with a seed.

Jobs are frozen values. Jobs that differ only in numeric controller parameters (a K_in sweep)
share a :func:`batch_key` and run together in one batched vector env with one batched controller.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import typing
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from biped_env.experiments.scenario import Scenario
from biped_env.experiments.walking import WalkScenario, split_kind, validate_walk_job

__all__ = ["Job", "JobError", "job", "job_id", "batch_key", "model_key", "stacked_params", "validate_job",
           "sweep_fingerprint", "fingerprint_of_ids", "BATCHED_PARAMS", "METRICS", "DEFAULT_METRICS"]

# Controller parameters that may differ across the copies of one batch ((N,) arrays); others,
# such as computed torque's model scale or PD's mode, need a controller of their own.
BATCHED_PARAMS = frozenset({"k_in", "filter_tau", "bandwidth", "kp", "kd",
                            # sliding mode, disturbance observer, ADRC (controllers/smc, dob, adrc)
                            "switching_gain", "boundary_layer", "surface_slope", "cutoff",
                            "inertia_scale", "observer_bandwidth"})
# Metric groups a job may record (biped_env.experiments.records): "tracking" (ATE, per-axis ATE,
# RMSE, max error after 0.54 s, settling, final error), "effort" (RMS and peak torque, ∫Στ² dt,
# saturation time), "disturbance" (the disturbance-induced error against an undisturbed twin run,
# ATE after 0.54 s) and "pulses" (per disturbance event: peak deviation and recovery time).
METRICS = ("tracking", "effort", "disturbance", "pulses")
DEFAULT_METRICS = ("tracking", "effort")


@dataclasses.dataclass(frozen=True)
class Job:
    """One simulation: controller ``kind`` (a key of ``controllers.REGISTRY``) with ``params``
    (sorted (name, value) pairs), in ``scenario``, reset with ``seed``.

    Attributes:
      record: keep the trajectories in the result (for figures; not written to tables).
      label: a free name carried into the result.
      metrics: the metric groups to record (:data:`METRICS`); "disturbance" and "pulses" run an
        undisturbed twin of the job (shared by the jobs that have the same twin).
    """

    kind: str
    params: tuple[tuple[str, Any], ...]
    scenario: Scenario
    seed: int = 0
    record: bool = False
    label: str = ""
    metrics: tuple[str, ...] = DEFAULT_METRICS

    def __post_init__(self) -> None:
        bad = [m for m in self.metrics if m not in METRICS]
        if bad or not isinstance(self.metrics, tuple):
            raise ValueError(f"Job.metrics must be a tuple of {METRICS}, got {self.metrics!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"Job.seed must be a non-negative integer, got {self.seed!r}")


def job(kind: str, scenario: Scenario, seed: int = 0, record: bool = False, label: str = "",
        metrics: Sequence[str] = DEFAULT_METRICS, **params: Any) -> Job:
    """A :class:`Job` with its controller parameters as keyword arguments."""
    from controllers import controller_class

    controller_class(split_kind(kind)[1])  # ValueError naming ``kind`` for an unknown one
    if not isinstance(scenario, (Scenario, WalkScenario)):
        raise TypeError(f"scenario must be a Scenario or a WalkScenario, got {type(scenario).__name__}")
    params = {k: _plain(v) for k, v in params.items()}
    return Job(kind, tuple(sorted(params.items())), scenario, seed, bool(record), label or kind,
               tuple(metrics))


def _plain(value: Any) -> Any:
    """numpy scalars as Python numbers (so that specs hash, compare and print alike)."""
    if isinstance(value, np.generic):
        return value.item()
    return value


def _canonical(value: Any) -> Any:
    if isinstance(value, float):
        return {"float": value.hex()} if not math.isfinite(value) else value
    if isinstance(value, dict):
        return {k: _canonical(v) for k, v in sorted(value.items())}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


class _IdentityCache:
    """Values computed from an object, cached by the object's identity (the object is held, so
    its id stays its own): the jobs of a grid share their scenario object, so a sweep computes
    each scenario's part of its jobs' ids and keys once. ``size`` objects at most."""

    def __init__(self, fn, size: int = 256) -> None:
        self._fn, self._size, self._items = fn, size, {}

    def __call__(self, obj: Any) -> Any:
        item = self._items.get(id(obj))
        if item is None or item[0] is not obj:
            if len(self._items) >= self._size:
                self._items.clear()
            item = self._items[id(obj)] = (obj, self._fn(obj))
        return item[1]


def _json(value: Any) -> str:
    return json.dumps(_canonical(value), sort_keys=True, separators=(",", ":"), default=repr)


_scenario_json = _IdentityCache(lambda scenario: _json(dataclasses.asdict(scenario)))


def job_id(spec: Job) -> str:
    """A stable id of what the job computes: a hash of its kind, parameters, scenario, seed and
    metrics (not its label, nor whether trajectories are kept). 16 hex digits.

    The hashed text is the canonical JSON (sorted keys, no spaces) of {"kind", "metrics" (sorted),
    "params" ([name, value] pairs), "scenario" (its fields), "seed"}, written key by key in that
    (sorted) order so that a scenario's part is made once for all the jobs that share it."""
    text = (f'{{"kind":{_head_json(spec.kind, spec.metrics)},"params":{_params_json(spec.params)},'
            f'"scenario":{_scenario_json(spec.scenario)},"seed":{_json(int(spec.seed))}}}')
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@functools.lru_cache(maxsize=256)
def _head_json(kind: str, metrics: tuple[str, ...]) -> str:
    """The kind's value and the "metrics" entry of a job id's text."""
    return f'{_json(kind)},"metrics":{_json(sorted(metrics))}'


def _params_json(params: tuple[tuple[str, Any], ...]) -> str:
    """The "params" entry of a job id's text: plain values (str, bool, int, finite float, None)
    straight to JSON, any other through :func:`_canonical`."""
    for _, value in params:
        if not (value is None or type(value) in (str, bool, int)
                or (type(value) is float and math.isfinite(value))):
            return _json([[k, v] for k, v in params])
    return json.dumps([[k, v] for k, v in params], separators=(",", ":"))


def is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def batch_key(spec: Job) -> tuple:
    """Jobs with equal keys run together in one vector env: same controller kind, scenario and
    recording, and the same non-numeric parameters (numeric ones become per-copy arrays)."""
    fixed = tuple((k, v) for k, v in spec.params if not (k in BATCHED_PARAMS and is_number(v)))
    names = tuple(k for k, _ in spec.params)
    return spec.kind, spec.scenario, spec.record, fixed, names


def model_key(spec: Job) -> tuple:
    """Jobs with equal keys share one vector env and one batched controller: the same controller
    kind and non-numeric parameters and the same model (their disturbances, seeds and numeric
    gains may differ per copy)."""
    fixed = tuple((k, v) for k, v in spec.params if not (k in BATCHED_PARAMS and is_number(v)))
    names = tuple(k for k, _ in spec.params)
    return spec.kind, _scenario_model_key(spec.scenario), fixed, names


_scenario_model_key = _IdentityCache(lambda scenario: scenario.model_key())


def stacked_params(specs: Sequence[Job]) -> dict[str, Any]:
    """Per-job parameters as one controller's: equal values stay scalars, others become (N,)."""
    names = [k for k, _ in specs[0].params]
    out: dict[str, Any] = {}
    for name in names:
        values = [dict(spec.params)[name] for spec in specs]
        same = all(v == values[0] for v in values)
        out[name] = values[0] if same or not is_number(values[0]) else np.array(values, dtype=np.float64)
    return out


# ---------------------------------------------------------------------------------------- validation
class JobError(ValueError):
    """A job that cannot run: the message names the job, the parameter and the value."""


def describe_job(spec: Job, index: int | None = None) -> str:
    """"job 3 (afc, label 'afc', seed 0)": how errors name a job."""
    where = f"job {index}" if index is not None else "job"
    return f"{where} ({spec.kind}, label {spec.label!r}, seed {spec.seed})"


@functools.cache
def _field_kinds(kind: str) -> dict[str, frozenset[str]]:
    """The parameter names of controller ``kind`` and what each accepts in a sweep: "number"
    (a float or gain field), "str" and/or "none" (from the params dataclass's annotations)."""
    from controllers import controller_class

    params_type = controller_class(kind).params_type
    hints = typing.get_type_hints(params_type)
    kinds = {}
    for field in dataclasses.fields(params_type):
        args = typing.get_args(hints[field.name]) or (hints[field.name],)
        accepted = set()
        if any(a in (float, int, np.ndarray) for a in args):
            accepted.add("number")
        if str in args:
            accepted.add("str")
        if type(None) in args:
            accepted.add("none")
        kinds[field.name] = frozenset(accepted)
    return kinds


def _value_kind(value: Any) -> str | None:
    if value is None:
        return "none"
    if is_number(value):
        return "number"
    if isinstance(value, str):
        return "str"
    return None


_KIND_WORDS = {"number": "a number", "str": "a string", "none": "None (\"none\" in TOML)"}


def _check_param_types(kind: str, params: Sequence[tuple[str, Any]]) -> None:
    """Unknown names and wrong-typed values (a string where a number belongs, a list, a bool)."""
    kinds = _field_kinds(kind)
    unknown = sorted(name for name, _ in params if name not in kinds)
    if unknown:
        raise JobError(f"unknown parameter {unknown[0]!r} = {dict(params)[unknown[0]]!r} for controller "
                       f"{kind!r} (its parameters: {', '.join(sorted(kinds))})")
    for name, value in params:
        accepted = kinds[name]
        if _value_kind(value) not in accepted:
            words = " or ".join(_KIND_WORDS[k] for k in ("number", "str", "none") if k in accepted)
            raise JobError(f"parameter {name!r} must be {words}, got {value!r} ({type(value).__name__})")


@functools.lru_cache(maxsize=65536)
def _check_param_values(kind: str, params: tuple[tuple[str, Any], ...]) -> None:
    """Finiteness and ranges: the controller's own params dataclass checks them (one source)."""
    from controllers import controller_class

    try:
        controller_class(kind).params_type(**dict(params))
    except (TypeError, ValueError) as err:
        raise JobError(str(err)) from None


def validate_job(spec: Job, index: int | None = None) -> None:
    """Check ``spec`` before anything runs: a Job, a known controller kind, and parameters that its
    params dataclass knows, of the right type (a number, a string or None, as its fields say) and
    accepted by the dataclass's own checks (finite, in range). Raises :class:`JobError` naming the
    job (``index``: its place in the sweep), the parameter and the value."""
    from controllers import controller_class

    if not isinstance(spec, Job):
        raise TypeError(f"{'job ' + str(index) if index is not None else 'a job'} must be a Job, "
                        f"got {type(spec).__name__}")
    try:
        kind = split_kind(spec.kind)[1]  # "fp+afc": AFC-CA's parameters, in the foot-placement layer
        controller_class(kind)
        if not isinstance(spec.scenario, (Scenario, WalkScenario)):
            raise JobError(f"scenario must be a Scenario or a WalkScenario, "
                           f"got {type(spec.scenario).__name__}")
        if not isinstance(spec.label, str):
            raise JobError(f"label must be a string, got {spec.label!r}")
        validate_walk_job(spec)
        _check_param_types(kind, spec.params)
        _check_param_values(kind, spec.params)
    except ValueError as err:
        raise JobError(f"{describe_job(spec, index)}: {err}") from None


def sweep_fingerprint(ids: Iterable[str]) -> str:
    """A hash of a set of job ids (order and repeats do not matter): SHA-256 of the sorted distinct
    ids, one per line; its first 16 hex digits."""
    return _fingerprint(sorted(set(ids)))


def fingerprint_of_ids(ids: np.ndarray) -> str:
    """:func:`sweep_fingerprint` of job ids held as sorted, distinct uint64s (a job id is 16 hex
    digits, so their numeric order is their text order), 65536 at a time."""
    def blocks():
        for start in range(0, len(ids), 65536):
            yield from (f"{value:016x}" for value in ids[start: start + 65536].tolist())

    return _fingerprint(blocks())


def _fingerprint(sorted_ids: Iterable[str]) -> str:
    digest = hashlib.sha256()
    for key in sorted_ids:
        digest.update(key.encode() + b"\n")
    return digest.hexdigest()[:16]
