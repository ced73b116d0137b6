"""The parts of a record that every world shares: the columns that describe a job, and the copies
a batch simulates (each job's own and its undisturbed twin's)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from biped_env.experiments.jobs import Job, job_id

__all__ = ["base_record", "cell", "copies"]


def base_record(spec: Job) -> dict[str, Any]:
    """The columns that describe the job (id, label, kind, seed, params, scenario fields)."""
    from biped_env.experiments.provenance import versions

    row: dict[str, Any] = {"job_id": job_id(spec), "label": spec.label, "kind": spec.kind,
                           "seed": int(spec.seed), "metrics": ",".join(spec.metrics)}
    for name, value in spec.params:
        row[f"param.{name}"] = cell(value)
    for name, value in dataclasses.asdict(spec.scenario).items():
        row[f"scenario.{name}"] = float(value) if name == "noise" else cell(value)
    row.update({f"version.{k}": v for k, v in versions().items()})
    return row


def cell(value: Any) -> Any:
    """A value a Parquet/CSV column can hold: None, numbers and strings as they are, anything
    else as its repr."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, np.generic):
        return value.item()
    return repr(value)


def copies(specs: Sequence[Job]) -> tuple[list[tuple], list[int], list[int | None]]:
    """The distinct copies to simulate (params, scenario, seed), each job's copy and its twin's."""
    index: dict[tuple, int] = {}
    copies: list[tuple] = []

    def add(params, scenario, seed) -> int:
        key = (params, scenario, int(seed))
        if key not in index:
            index[key] = len(copies)
            copies.append(key)
        return index[key]

    own = [add(spec.params, spec.scenario, spec.seed) for spec in specs]
    twins: list[int | None] = []
    for spec in specs:
        needs = "disturbance" in spec.metrics or "pulses" in spec.metrics
        twins.append(add(spec.params, spec.scenario.undisturbed(), spec.seed) if needs else None)
    return copies, own, twins
