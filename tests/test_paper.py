"""The paper's experiment: AFC-CA beats PD, the K_in curve has an interior optimum, the script runs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks.paper import experiment as paper


@pytest.fixture(scope="module")
def paper_runs() -> dict[str, dict]:
    scen = paper.Scenario()
    none = paper.Scenario("none", "none")
    jobs = [
        paper.job("pd", scen, 0, label="pd_inertia", mode="inertia"),
        paper.job("pd", scen, 0, label="pd_direct", mode="direct"),
        paper.job("afc", scen, 0, label="afc", k_in=1.5),  # near our optimum (20 ms filter)
        paper.job("pd", none, 0, label="pd_inertia_nodist", mode="inertia"),
        paper.job("pd", none, 0, label="pd_direct_nodist", mode="direct"),
    ]
    return {r["label"]: r for r in paper.run_jobs(jobs, workers=1, progress=False)}


def test_afc_tracks_better_than_pd_under_paper_disturbance(paper_runs) -> None:
    afc = paper_runs["afc"]
    assert afc["status"] == "stable"
    for pd in ("pd_inertia", "pd_direct"):
        assert afc["ate"] < 0.7 * paper_runs[pd]["ate"]
        assert afc["max_error_after_t0"] < 0.5 * paper_runs[pd]["max_error_after_t0"]
    # The paper's bound (section 5.2): below 0.0203 rad on every axis after 0.54 s.
    assert afc["max_error_after_t0"] < 0.0203


def test_afc_with_disturbance_at_least_as_good_as_pd_without(paper_runs) -> None:
    for pd in ("pd_inertia_nodist", "pd_direct_nodist"):
        assert paper_runs["afc"]["ate"] <= paper_runs[pd]["ate"]


def test_unstable_runs_are_flagged_not_dropped() -> None:
    scen = paper.Scenario(duration=0.5)
    sweep = paper.kin_sweep([0.12, 3.0], scen, None, 0, paper.run_jobs, workers=1, progress=False)
    assert sweep["status"][0] == "stable" and sweep["status"][1] in ("unstable", "limit_cycle")
    assert sweep["ate"][1] is None and len(sweep["k_in"]) == 2


def test_full_sweep_has_at_least_25_points() -> None:
    coarse = paper.kin_grid(19)
    fake_ates = [None if k > 1.2 else 1.0 / k for k in coarse]  # best point just below 1.2
    fine = paper.refine_grid(coarse, fake_ates, 10)
    assert len(np.union1d(coarse, fine)) >= 25
    assert coarse[0] <= 0.05 and coarse[-1] >= 6.0 and 1.0 in coarse


def test_find_optimum_interior_and_edge() -> None:
    results = [{"ate": a, "status": s} for a, s in
               [(0.3, "stable"), (0.1, "stable"), (0.2, "stable"), (None, "unstable")]]
    opt = paper.find_optimum([0.1, 0.5, 1.0, 2.0], results)
    assert opt["k_in"] == 0.5 and opt["interior"]
    results[0]["ate"] = 0.05
    assert not paper.find_optimum([0.1, 0.5, 1.0, 2.0], results)["interior"]


def test_workers_give_the_same_results() -> None:
    scen = paper.Scenario(duration=0.3)
    jobs = [paper.job("afc", scen, 0, k_in=k) for k in (0.5, 0.8, 1.0, 1.1)]
    one = paper.run_jobs(jobs, workers=1, progress=False)
    two = paper.run_jobs(jobs, workers=2, progress=False)
    assert [r["ate"] for r in one] == [r["ate"] for r in two]


@pytest.mark.slow
def test_quick_run_writes_every_output(tmp_path) -> None:
    res = paper.main(["--quick", "--out", str(tmp_path), "--no-video", "--no-progress", "--seed", "3"])
    for name in ("results.json", "REPORT.md", "kin_sweep.json", "kin_sweep.png", "fig3a.png", "fig3b.png",
                 "fig4a.png", "fig4b.png", "fig_overlay.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["seed"] == 3 and set(data["versions"]) >= {"python", "mujoco", "gymnasium", "numpy"}
    ours = data["ours"]
    # The summary numbers are the runs' (wiring), and the AFC-CA run is reproduced by a plain env.
    assert ours["ate_afc"] == data["runs"]["afc"]["ate"] and ours["ate_ct"] == data["runs"]["ct"]["ate"]
    assert ours["afc_over_pd_inertia"] == pytest.approx(ours["ate_afc"] / ours["ate_pd_inertia"], rel=1e-12)
    assert ours["ate_afc"] == pytest.approx(_single_env_ate(ours["k_in"], data["config"]["filter_tau"], 3),
                                            rel=1e-9)
    assert ours["ate_afc"] < ours["ate_pd_inertia"] and ours["ate_afc"] < ours["ate_pd_direct"]
    # The K_in curve has an interior optimum; unstable points are kept in it.
    assert data["sweep"]["optimum"]["interior"]
    assert len(data["sweep"]["k_in"]) == len(data["sweep"]["status"])
    assert "unstable" in data["sweep"]["status"] or "limit_cycle" in data["sweep"]["status"]
    assert res["wall_time_s"] > 0 and data["machine"]["cpu_count"] >= 1
    report = (tmp_path / "REPORT.md").read_text()
    afc_row = next(line for line in report.splitlines() if line.startswith("| ATE, AFC-CA |"))
    assert f"| {ours['ate_afc']:.4f} |" in afc_row  # the report prints the run's number
    assert "Going past the paper" in report
    _check_disturbance_metrics(data, report)
    _check_robust_k_in(data)
    assert len(data["robustness"]) >= 8 and len(data["variety"]) == 3
    # every controller side by side (issue 12): one row each, in REPORT.md too
    rows = {r["controller"]: r for r in data["comparison"]}
    assert {"sliding mode", "DOB", "ADRC", "TDC", "AFC-CA", "PD (inertia)"} <= set(rows)
    for name in ("sliding mode", "DOB", "ADRC", "TDC"):
        assert rows[name]["disturbance_induced_error"] < rows["PD (inertia)"]["disturbance_induced_error"]
    assert "## Every controller side by side" in report and "| ADRC |" in report
    assert "### Disturbance observer against AFC-CA" in report
    assert data["dob_vs_afc"]["rows"][0]["max_action_difference"] < 1e-6  # ideal sensors: the same law


def test_batched_sweep_equals_one_env_per_point():
    """The K_in sweep runs in one batched vector env; each point equals its own single-env run."""
    import numpy as np

    from benchmarks.paper.experiment import Scenario, job, run_batch
    from biped_env import Biped5AFCEnv
    from controllers import AFCCAController

    scenario = Scenario(duration=0.3)
    kins = [0.5, 1.0, 1.5]
    batched = run_batch([job("afc", scenario, 3, k_in=k, filter_tau=0.02) for k in kins])
    for k, result in zip(kins, batched, strict=True):
        env = Biped5AFCEnv()
        ctrl = AFCCAController.from_env(env, k_in=k, filter_tau=0.02)
        obs, info = env.reset(seed=3)
        errors = []  # the ATE's samples: one per control step (the reset's is not one)
        for _ in range(300):
            obs, _, _, _, info = env.step(ctrl(obs))
            errors.append(np.abs(info["tracking_error"]).mean())
        assert result["ate"] == pytest.approx(np.mean(errors), rel=1e-9)


def _single_env_ate(k_in: float, filter_tau: float | None, seed: int, disturbance="paper") -> float:
    """ATE of AFC-CA in one plain Biped5AFCEnv, outside the experiment machinery."""
    return float(np.mean(np.abs(_single_env_errors(k_in, filter_tau, seed, disturbance)[1:])))  # the steps


def _single_env_errors(k_in: float, filter_tau: float | None, seed: int, disturbance="paper") -> np.ndarray:
    from biped_env import Biped5AFCEnv
    from controllers import AFCCAController

    env = Biped5AFCEnv(disturbance=disturbance)
    ctrl = AFCCAController.from_env(env, k_in=k_in, filter_tau=filter_tau)
    obs, info = env.reset(seed=seed)
    errors = [info["tracking_error"]]
    for _ in range(2000):
        obs, _, _, _, info = env.step(ctrl(obs))
        errors.append(info["tracking_error"])
    return np.array(errors)


def _check_disturbance_metrics(data: dict, report: str) -> None:
    """§5: the disturbance-induced error of AFC-CA equals mean |θ_d − θ_u| of two plain runs, is 0
    for the undisturbed twin, and the ideal loop's settling time solves (1 + λt)e^(−λt) = band."""
    ours = data["ours"]
    d = data["runs"]["afc"]["disturbance"]
    # θ_d − θ_u = e_u − e_d (same reference)
    expected = np.mean(np.abs(_single_env_errors(ours["k_in"], data["config"]["filter_tau"], 3, None)
                              - _single_env_errors(ours["k_in"], data["config"]["filter_tau"], 3)))
    assert d["disturbance_induced_error"] == pytest.approx(expected, rel=1e-9)
    assert data["runs"]["afc_nodist"]["disturbance"]["disturbance_induced_error"] == 0.0
    assert d["ate_after_t0"] < data["runs"]["afc"]["ate"]  # the step transient is left out
    assert len(d["pulse_peak_error"]) == 4 and max(d["pulse_peak_error"]) == d["pulse_peak_error_max"]
    t, lam, band = ours["settling_critically_damped_0p16pct"], 30.0, data["paper"]["afc_settling_band"]
    assert (1 + lam * t) * np.exp(-lam * t) == pytest.approx(band, rel=1e-9)
    assert f"{t:.3f} s" in report
    peaks = data["runs"]["afc"]["late_error_peaks"]
    assert all(p["time"] > 0.54 for p in peaks)


def _check_robust_k_in(data: dict) -> None:
    """§6: the robust K_in is stable on every mismatched robot and has the least worst-case ATE."""
    mm, rob = data["kin_mismatch"], data["kin_robust"]
    i = mm["k_in"].index(rob["k_in"])
    assert all(mm["per_scale"][s]["status"][i] == "stable" for s in mm["per_scale"])
    worst = [w for w in mm["worst_ate"] if w is not None]
    assert rob["worst_ate"] == min(worst)
    assert rob["gain_margin"] == pytest.approx(data["stability_limit"][0] / rob["k_in"])
