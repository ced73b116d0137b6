"""Walking scenarios in the sweep library: records, their physics, validation, the TOML example,
resume, error records, and the same records on every backend (Ray: slow)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from biped_env.experiments import JobError, WalkScenario, job, run, validate_job
from biped_env.experiments.spec import jobs_from_spec, load_sweep
from biped_env.experiments.walk_records import classify_outcome, record_walk_batch, step_deviation
from biped_env.experiments.walking import STALL_GAP, WALK_DISTURBANCE_FIELDS, walk_metric_columns
from tests.test_experiments import comparable

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "benchmarks" / "walk_atlas" / "walk_sweep.toml"
ALL = ("tracking", "effort", "disturbance")


def small_walk_jobs(duration: float = 0.6) -> list:
    """Six short walking jobs: a push, pulses and torque noise against their twin, two
    controllers, a mismatched robot with sensor noise, foot placement."""
    base = WalkScenario(duration=duration)
    push = dataclasses.replace(base, disturbance="push", impulse=6.0, push_phase=0.3, push_step=0)
    return [
        job("afc", push, 0, metrics=ALL),
        job("afc", dataclasses.replace(base, disturbance="paper", amplitude=5.0), 0, metrics=ALL),
        job("afc", dataclasses.replace(base, disturbance="noise", amplitude=8.0), 1, metrics=ALL),
        job("pd", push, 0, metrics=ALL),
        job("afc", dataclasses.replace(base, plant_mass_scale=1.1, noise=1.0), 2),
        job("fp+pd", push, 0, metrics=ALL),
    ]


def test_walking_records_match_the_walking_benchmarks_single_run() -> None:
    """Steps, speed, step length and the cost of transport of a record are the walking benchmark's
    for the same run (one formula: biped_env.metrics.cost_of_transport), the outcome its classify."""
    from benchmarks.walk.experiment import STALL_GAP as BENCH_GAP
    from benchmarks.walk.experiment import classify, walk_once

    assert STALL_GAP == BENCH_GAP
    single = walk_once("pd", 1.5)
    row = record_walk_batch([job("pd", WalkScenario(duration=1.5), 0)])[0]
    assert row["status"] == classify(single)["outcome"] == "walked"
    assert row["steps"] == single["steps"] >= 2
    assert row["cost_of_transport"] == single["cost_of_transport"]
    assert row["mean_speed"] == single["mean_speed_mps"]
    assert row["step_length_mean"] == pytest.approx(single["step_length_m"], rel=1e-12)
    assert row["peak_torque"] == max(single["peak_torque_nm"])
    assert row["speed_error"] == pytest.approx(single["mean_speed_mps"] - 0.774, abs=0.01)


def test_outcomes_follow_the_walking_benchmarks_definitions() -> None:
    from benchmarks.walk.experiment import classify

    for touchdowns, end, fell in (([0.5, 1.0, 1.5], 2.0, False), ([0.5], 3.0, False), ([0.5, 0.9], 1.2, True),
                                  ([], 2.5, False), ([0.5, 3.0, 3.4], 3.8, False)):
        outcome, when, longest = classify_outcome(touchdowns, end, fell)
        bench = classify({"touchdown_times": touchdowns, "time_s": end, "fell": fell, "fell_at_s": None,
                          "steps": len(touchdowns)})
        assert (outcome, longest) == (bench["outcome"], bench["longest_gap_s"])
        assert math.isnan(when) if outcome == "walked" else when >= 0
    assert classify_outcome([0.5, 3.0], 3.4, False)[1] == 0.5  # the stall began at the last touchdown


def test_a_zero_push_deviates_by_exactly_nothing_and_a_push_moves_the_robot() -> None:
    """The twin is the same run without the disturbance: a 0 N·s push has deviation 0 at every
    step; a 6 N·s forward push at s = 0.3 of step 0 makes the pushed step deviate, then decays."""
    base = WalkScenario(duration=1.5, disturbance="push", push_step=0, push_phase=0.3)
    rows = record_walk_batch([job("pd", dataclasses.replace(base, impulse=0.0), 0, metrics=ALL),
                              job("pd", dataclasses.replace(base, impulse=6.0), 0, metrics=ALL)])
    zero, push = rows
    assert zero["batch_episodes"] == 3  # the two jobs and their one shared twin
    assert zero["deviation_peak"] == 0.0 and zero["recovery_steps"] == 0 and zero["common_steps"] >= 2
    assert push["deviation_step1"] > 1e-3 and push["deviation_peak"] > 1e-3
    assert push["mean_speed"] > zero["mean_speed"]  # pushed forward: it went further
    assert np.isnan(push["deviation_step8"])  # (no eighth step in 1.5 s)


def test_step_deviation_is_phase_aligned_and_needs_half_a_step() -> None:
    a = np.zeros((3, 10, 5))
    b = a.copy()
    b[0] += 0.02
    b[1, :6] = np.nan  # step 1 of the twin: only 4 of 10 phases
    a[2, 5:] = np.nan  # step 2: 5 of 10, enough
    b[2] += 0.01
    dev = step_deviation(a, b)
    assert dev[0] == pytest.approx(0.02) and np.isnan(dev[1]) and dev[2] == pytest.approx(0.01)


def test_walking_fields_are_validated_naming_the_field() -> None:
    for change, field in (({"terrain": "ice"}, "terrain"), ({"push_phase": 1.5}, "push_phase"),
                          ({"gait": -0.5}, "gait"), ({"duration": 0.0}, "duration"),
                          ({"plant_mass_scale": float("nan")}, "plant_mass_scale"),
                          ({"disturbance": "sinusoid"}, "disturbance"), ({"push_step": -1}, "push_step"),
                          ({"world": "pinned"}, "world"), ({"env": (("terrain", "x"),)}, "terrain"),
                          ({"rough_amplitude": -0.01}, "rough_amplitude")):
        with pytest.raises(ValueError, match=field):
            WalkScenario(**change)
    with pytest.raises(JobError, match="metrics"):
        validate_job(job("afc", WalkScenario(), 0, metrics=("tracking", "pulses")))
    from biped_env.experiments import Scenario

    with pytest.raises(JobError, match="fp\\+afc"):
        validate_job(job("fp+afc", Scenario(), 0))
    with pytest.raises(JobError, match="k_in"):
        validate_job(job("fp+afc", WalkScenario(), 0, k_in="big"))
    with pytest.raises(ValueError, match="kind"):
        job("fp+nope", WalkScenario(), 0)


def test_model_key_keeps_the_world_and_drops_the_disturbance() -> None:
    a = WalkScenario(disturbance="push", impulse=4.0, terrain="rough", plant_mass_scale=1.1)
    assert a.model_key() == WalkScenario(terrain="rough", plant_mass_scale=1.1)
    assert a.undisturbed().disturbance == "none" and a.undisturbed().name == "undisturbed"
    assert set(WALK_DISTURBANCE_FIELDS) <= {f.name for f in dataclasses.fields(WalkScenario)}
    assert "deviation_step1" in walk_metric_columns(job("pd", a, 0, metrics=ALL))


def test_the_example_walk_sweep_parses() -> None:
    jobs, settings = load_sweep(EXAMPLE)
    assert settings["n_jobs"] == len(jobs) == 270
    assert all(isinstance(j.scenario, WalkScenario) for j in jobs)
    assert {j.kind for j in jobs} == {"afc", "pd", "fp+afc"}
    assert {j.scenario.impulse for j in jobs} == {-12.0, 4.0, 8.0}
    with pytest.raises(ValueError, match="slipperiness"):
        jobs_from_spec({"scenario": {"world": "walking", "slipperiness": 1}, "controller": [{"kind": "pd"}]})
    with pytest.raises(ValueError, match="controller\\[0\\].grid.k_in"):
        jobs_from_spec({"scenario": {"world": "walking"},
                        "controller": [{"kind": "fp+afc", "grid": {"k_in": ["big"]}}]})


def test_walking_sweep_resumes_and_keeps_error_records(tmp_path, monkeypatch) -> None:
    """A job that raises is an error record (its batch bisected); a rerun keeps the finished
    records without recomputing them, and --retry-errors reruns the failed one."""
    import biped_env.experiments.walk_records as walking

    jobs = small_walk_jobs(0.4)[:4]
    real = walking.make_controller

    def failing(kind, env, params):
        if kind == "pd":
            raise RuntimeError("boom")
        return real(kind, env, params)

    monkeypatch.setattr(walking, "make_controller", failing)
    out = tmp_path / "walk.parquet"
    first = run(jobs, out=out, chunk_size=3, progress=False)
    assert list(first["status"] == "error") == [False, False, False, True]
    assert "boom" in first.loc[3, "error"] and np.isnan(first.loc[3, "deviation_peak"])
    monkeypatch.setattr(walking, "make_controller", real)
    kept = run(jobs, out=out, chunk_size=3, progress=False)  # nothing recomputed
    pd.testing.assert_frame_equal(kept, first.astype(kept.dtypes.to_dict()), check_exact=True)
    retried = run(jobs, out=out, chunk_size=3, progress=False, retry_errors=True)
    assert (retried["status"] != "error").all()
    assert retried.loc[:2, "batch_wall_s"].tolist() == first.loc[:2, "batch_wall_s"].tolist()


@pytest.mark.slow
def test_serial_and_processes_give_identical_walking_records() -> None:
    jobs = small_walk_jobs(0.5)
    serial = run(jobs, "serial", chunk_size=2, progress=False)
    processes = run(jobs, "processes", workers=2, chunk_size=2, progress=False)
    assert (serial["status"] == "walked").sum() >= 4
    pd.testing.assert_frame_equal(comparable(serial), comparable(processes), check_exact=True)


@pytest.mark.slow
def test_serial_processes_and_ray_give_identical_walking_records() -> None:
    ray = pytest.importorskip("ray")
    jobs = small_walk_jobs(0.5)
    serial = run(jobs, "serial", chunk_size=2, progress=False)
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        on_ray = run(jobs, "ray", chunk_size=2, progress=False)
    finally:
        ray.shutdown()
    processes = run(jobs, "processes", workers=2, chunk_size=2, progress=False)
    for other in (processes, on_ray):
        pd.testing.assert_frame_equal(comparable(serial), comparable(other), check_exact=True)
