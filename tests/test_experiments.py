"""The sweep library: jobs, registry, batching (biped_env.experiments)."""

from __future__ import annotations

import pytest

import controllers
from biped_env.experiments import Scenario, batch_key, chunk_jobs, job


def test_registry_names_the_controller_kinds() -> None:
    assert controllers.REGISTRY["pd"] is controllers.PDController
    assert controllers.REGISTRY["afc"] is controllers.AFCCAController
    assert controllers.REGISTRY["ct"] is controllers.ComputedTorqueController
    with pytest.raises(ValueError, match="kind"):
        controllers.controller_class("lqr")
    with pytest.raises(ValueError, match="kind"):
        job("lqr", Scenario())


def test_unknown_disturbance_is_refused() -> None:
    with pytest.raises(ValueError, match="disturbance"):
        Scenario(disturbance="earthquake")


def test_jobs_that_share_a_model_batch_together() -> None:
    scen = Scenario(duration=0.1)
    sweep = [job("afc", scen, 0, k_in=k, filter_tau=0.02) for k in (0.5, 1.0, 1.5)]
    others = [job("pd", scen, 0, mode="inertia"), job("pd", scen, 0, mode="direct"),
              job("afc", Scenario(duration=0.1, noise=True), 0, k_in=1.0, filter_tau=0.02)]
    assert len({batch_key(j) for j in sweep}) == 1
    assert len({batch_key(j) for j in sweep + others}) == 4  # PD modes and scenarios split
    chunks = chunk_jobs(sweep + others, batch_size=2)
    assert sorted(i for c in chunks for i in c) == list(range(6))
    assert [0, 1] in chunks and [2] in chunks and all(len(c) <= 2 for c in chunks)
    with pytest.raises(ValueError, match="batch_size"):
        chunk_jobs(sweep, batch_size=0)


# ------------------------------------------------------------------------------ records, tables
import json  # noqa: E402
import os  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from biped_env.experiments import TIMING_COLUMNS, grid, job_id, load_records, plan_chunks, run  # noqa: E402
from biped_env.experiments.spec import jobs_from_spec  # noqa: E402

ALL = ("tracking", "effort", "disturbance", "pulses")
ROOT = Path(__file__).resolve().parent.parent


def small_jobs(duration: float = 0.3) -> list:
    """Two controllers, three disturbances, two seeds: 14 jobs, several batches."""
    jobs = []
    for dist in ("paper", "push", "noise"):
        scen = Scenario(disturbance=dist, duration=duration, noise=1.0)
        jobs += grid("afc", scen, seeds=[0, 1], params={"filter_tau": 0.02}, param_grid={"k_in": [0.5, 1.0]},
                     metrics=ALL)
    jobs += grid("pd", Scenario(duration=duration), seeds=[0, 1], params={"mode": "inertia"}, metrics=ALL)
    return jobs


def comparable(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.drop(columns=[c for c in TIMING_COLUMNS if c in frame.columns]).reset_index(drop=True)


def test_job_id_is_stable_and_ignores_the_label() -> None:
    a = job("afc", Scenario(), 0, k_in=1.0, filter_tau=0.02)
    b = job("afc", Scenario(), 0, label="other", k_in=np.float64(1.0), filter_tau=0.02)
    c = job("afc", Scenario(), 1, k_in=1.0, filter_tau=0.02)
    assert job_id(a) == job_id(b) != job_id(c)
    assert len(job_id(a)) == 16 and int(job_id(a), 16) >= 0


def test_records_hold_every_metric_and_the_disturbance_twin() -> None:
    scen = Scenario(duration=1.2)
    jobs = [job("afc", scen, 0, k_in=1.0, filter_tau=0.02, metrics=ALL),
            job("afc", Scenario(disturbance="none", duration=1.2), 0, k_in=1.0, filter_tau=0.02, metrics=ALL),
            job("pd", scen, 0, mode="inertia", metrics=ALL)]
    frame = run(jobs, progress=False)
    afc, still, pd_row = (frame.iloc[i] for i in range(3))
    for column in ("ate", "rmse", "max_error_after_t0", "peak_torque", "saturation_time",
                   "disturbance_induced_error", "ate_after_t0", "event1_peak_error", "version.mujoco"):
        assert column in frame.columns, column
    # The undisturbed job is its own twin: no disturbance-induced error, same ATE as the twin's.
    assert still["disturbance_induced_error"] == 0.0 and still["ate"] == still["ate_undisturbed"]
    assert afc["ate_undisturbed"] == still["ate"]
    # The pulses move the robot; AFC-CA rejects them better than PD (the paper's claim).
    assert 0 < afc["disturbance_induced_error"] < pd_row["disturbance_induced_error"]
    assert afc["n_events"] == 3 and afc["event1_peak_error"] < pd_row["event1_peak_error"]
    assert 0 < afc["event1_recovery_time"] < 0.5
    assert afc["saturation_time"] == 0.0 and afc["peak_torque"] > 100  # the step needs > 100 N·m
    assert (frame["status"] == "stable").all() and frame["error"].isna().all()


def test_a_failing_job_becomes_a_record_and_a_diverging_one_is_flagged() -> None:
    """A job that raises at run time (here: an env keyword the env refuses) is an error record;
    a controller parameter out of range never gets that far (tests/test_sweep_faults.py)."""
    scen = Scenario(duration=0.6, disturbance="none")
    broken = Scenario(duration=0.6, disturbance="none", env=(("reset_noise_scale", -1.0),))
    jobs = [job("afc", scen, 0, k_in=1.0, filter_tau=0.02), job("afc", broken, 0, k_in=1.0, filter_tau=0.02),
            job("afc", scen, 0, k_in=4.0, filter_tau=None)]
    frame = run(jobs, progress=False)
    assert list(frame["status"][:2]) == ["stable", "error"]
    assert "reset_noise_scale" in frame["error"][1] and np.isnan(frame["ate"][1])
    assert frame["status"][2] in ("unstable", "limit_cycle")


def test_chunks_depend_on_the_jobs_only_and_keep_twins_together() -> None:
    jobs = small_jobs()
    chunks = plan_chunks(jobs, chunk_size=3)
    assert sorted(i for c in chunks for i in c) == list(range(len(jobs)))
    # The afc jobs share one model (disturbances differ per copy); jobs with one twin are adjacent.
    afc = [c for c in chunks if jobs[c[0]].kind == "afc"]
    first = [jobs[i] for i in afc[0]]
    assert len({(j.params, j.seed) for j in first}) == 1 and len({j.scenario.disturbance for j in first}) == 3


def test_table_round_trips_through_csv_and_parquet(tmp_path) -> None:
    jobs = small_jobs(0.2)[:4]
    frames = {fmt: run(jobs, progress=False, out=tmp_path / f"t.{fmt}") for fmt in ("csv", "parquet")}
    for fmt, frame in frames.items():
        back = pd.DataFrame(load_records(tmp_path / f"t.{fmt}"))
        np.testing.assert_array_equal(back["ate"].to_numpy(), frame["ate"].to_numpy())  # every bit
        assert list(back["job_id"]) == list(frame["job_id"])
        assert not (tmp_path / f"t.{fmt}.journal.jsonl").exists()
    with pytest.raises(ValueError, match="out"):
        run(jobs, progress=False, out=tmp_path / "t.xlsx")


def test_sweep_spec_from_toml_dict() -> None:
    spec = {"seeds": [0, 1], "scenario": {"duration": 0.5, "torque_limit": "none"},
            "scenario_grid": {"plant_mass_scale": [0.8, 1.2]},
            "controller": [{"kind": "afc", "params": {"filter_tau": "none"}, "grid": {"k_in": [0.1, 0.2]}},
                           {"kind": "pd", "params": {"mode": "direct"}, "metrics": ["tracking"]}]}
    jobs, settings = jobs_from_spec(spec)
    assert len(jobs) == 2 * 2 * 2 + 2 * 2 and settings["chunk_size"] >= 1
    assert dict(jobs[0].params) == {"filter_tau": None, "k_in": 0.1}
    assert jobs[0].scenario.torque_limit is None and jobs[-1].metrics == ("tracking",)
    for bad in ({**spec, "seed": 1}, {**spec, "controller": []}, {**spec, "scenario_grid": {"mass": [1]}},
                {**spec, "controller": [{"kind": "lqr"}]}, {**spec, "scenario": {"duration": -1.0}}):
        with pytest.raises(ValueError):
            jobs_from_spec(bad)


SWEEP_TOML = """
seeds = [0, 1, 2, 3, 4, 5]
metrics = ["tracking", "effort", "disturbance"]
chunk_size = 1

[scenario]
duration = 0.4

[[controller]]
kind = "afc"
params = { filter_tau = 0.02 }
grid = { k_in = [0.5, 1.0] }
"""


def test_killed_sweep_resumes_without_recomputing_finished_jobs(tmp_path) -> None:
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP_TOML)
    out = tmp_path / "sweep.parquet"
    journal = tmp_path / "sweep.parquet.journal.jsonl"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}
    proc = subprocess.Popen([sys.executable, "-m", "biped_env.experiments", str(sweep), "--out", str(out),
                             "--no-progress"], env=env, cwd=tmp_path, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if journal.exists() and journal.read_text().count("\n") >= 4:  # the header and 3 records
            break
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not out.exists(), "the sweep finished before it could be killed"
    lines = map(json.loads, journal.read_text().splitlines()[:-1] or [])
    kept = {row["job_id"]: row for row in lines if "job_id" in row}  # (not the header line)
    kept.update({r["job_id"]: r for r in load_records(out)})
    assert 3 <= len(kept) < 12
    jobs = jobs_from_spec({"seeds": list(range(6)), "metrics": ["tracking", "effort", "disturbance"],
                           "scenario": {"duration": 0.4},
                           "controller": [{"kind": "afc", "params": {"filter_tau": 0.02},
                                           "grid": {"k_in": [0.5, 1.0]}}]})[0]
    resumed = run(jobs, chunk_size=1, out=out, progress=False)
    assert len(resumed) == 12 and set(resumed["job_id"]) == {job_id(j) for j in jobs}
    by_id = resumed.set_index("job_id")
    for key, row in kept.items():  # the finished jobs were kept, not rerun (their wall time is theirs)
        assert by_id.loc[key, "batch_wall_s"] == row["batch_wall_s"]
    fresh = run(jobs, chunk_size=1, progress=False)
    pd.testing.assert_frame_equal(comparable(resumed), comparable(fresh), check_exact=True, check_dtype=False)
    assert not journal.exists()


def test_torque_noise_leaves_the_sensor_noise_of_its_twin_alone() -> None:
    """A zero-amplitude torque noise with noisy sensors is exactly its undisturbed twin."""
    quiet = Scenario(disturbance="noise", amplitude=0.0, noise=3.0, duration=0.4)
    loud = Scenario(disturbance="noise", amplitude=20.0, noise=3.0, duration=0.4)
    frame = run([job("afc", s, 5, k_in=1.0, filter_tau=0.02, metrics=ALL) for s in (quiet, loud)]
                + [job("afc", loud, 6, k_in=1.0, filter_tau=0.02, metrics=ALL)], progress=False)
    assert frame["disturbance_induced_error"][0] == 0.0
    assert frame["disturbance_induced_error"][1] > 1e-4
    assert frame["disturbance_induced_error"][2] != frame["disturbance_induced_error"][1]  # seeds differ


def test_scenario_builds_its_env_and_refuses_what_it_cannot_name() -> None:
    from biped_env.world.references import MinimumJerk

    smooth = Scenario(reference="minimum_jerk", reference_duration=1.0, actuators="rabbit", noise=3.0)
    kwargs = smooth.env_kwargs()
    assert isinstance(kwargs["reference"], MinimumJerk) and kwargs["actuators"] == "rabbit"
    assert kwargs["sensor_noise"].accel_noise == pytest.approx(3 * 0.1)
    assert "minimum-jerk" in smooth.describe() and "3× realistic" in smooth.describe()
    twin = smooth.undisturbed()
    assert twin.disturbance == "none" and twin.model_key() == smooth.model_key()
    for bad in ({"reference": "ramp"}, {"noise": -1.0}, {"env": (("reference", MinimumJerk()),)},
                {"env": (("reset_noise_scale", object()),)}, {"plant_mass_scale": 0.0}):
        with pytest.raises(ValueError):
            Scenario(**bad)


def test_equal_jobs_run_once_and_grid_refuses_unknown_axes() -> None:
    spec = job("pd", Scenario(duration=0.2), 0, mode="inertia")
    frame = run([spec, job("pd", Scenario(duration=0.2), 0, label="again", mode="inertia")], progress=False)
    assert len(frame) == 1 and frame["label"][0] == "pd"
    with pytest.raises(ValueError, match="scenario_grid"):
        grid("pd", Scenario(), scenario_grid={"gravity": [9.81]})
    with pytest.raises(ValueError, match="both"):
        grid("afc", Scenario(), params={"k_in": 1.0}, param_grid={"k_in": [1.0]})
    with pytest.raises(ValueError, match="backend"):
        run([spec], backend="dask", progress=False)


def test_a_jobs_record_does_not_depend_on_its_batch() -> None:
    """A job's record is the same run alone (with its twin, on the loop backend) as inside a
    batch of 16 (rollout backend) whose other copies fail and are held meanwhile: geared motors
    with friction constraints, sensor noise, mixed disturbances."""
    from biped_env.experiments.records import record_batch

    jobs = []
    for dist in ("paper", "sinusoid", "noise", "push"):
        scen = Scenario(disturbance=dist, duration=0.6, noise=1.0, actuators="rabbit", plant_mass_scale=1.3,
                        reference="minimum_jerk", reference_duration=0.3)
        jobs += grid("afc", scen, seeds=[0], params={"filter_tau": None}, param_grid={"k_in": [0.05, 1.5]},
                     metrics=ALL)
    together = {row["job_id"]: row for row in record_batch(jobs)}
    statuses = {row["status"] for row in together.values()}
    assert "unstable" in statuses and len(statuses) > 1  # some copies end early, others run on
    timing = set(TIMING_COLUMNS) | {"batch_size", "batch_episodes"}
    for spec in jobs:
        alone = record_batch([spec])[0]
        batched = together[job_id(spec)]
        for key, value in alone.items():
            if key in timing:
                continue
            nan = isinstance(value, float) and value != value and batched[key] != batched[key]
            assert value == batched[key] or nan, (spec.label, key, value, batched[key])
