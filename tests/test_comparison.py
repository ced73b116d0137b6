"""The side-by-side table: the sensor column is what each controller reads, the rows are computed."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.paper import comparison
from biped_env.experiments import Scenario, run_jobs
from biped_env.pinned.env import Biped5AFCEnv
from controllers import controller_class

REFERENCES = ("theta_ref", "theta_dot_ref", "theta_ddot_ref")


@pytest.mark.parametrize("label", list(comparison.CONTROLLERS))
def test_sensor_column_is_what_the_controller_reads(label) -> None:
    """Each controller runs on its listed sensor keys (plus the references) alone, with the same
    torques as on the full observation; the listed keys are all needed."""
    kind, params, keys, _ = comparison.CONTROLLERS[label]
    env = Biped5AFCEnv()
    full, part = (controller_class(kind).from_env(env, **params) for _ in range(2))
    obs, _ = env.reset(seed=0)
    full.reset()
    part.reset()
    for _ in range(50):
        action = full(obs)
        np.testing.assert_array_equal(part({k: obs[k] for k in (*keys, *REFERENCES)}), action)
        obs, *_ = env.step(action)
    for missing in keys:
        probe = controller_class(kind).from_env(env, **params)
        with pytest.raises(KeyError, match=missing):
            probe({k: obs[k] for k in (*keys, *REFERENCES) if k != missing})


@pytest.mark.slow
def test_table_rows_are_computed_from_the_runs() -> None:
    scen = Scenario(duration=0.6)
    afc = {"k_in": 1.0, "filter_tau": 0.02}
    jobs = comparison.jobs(scen, 0, afc)
    rows = comparison.table(run_jobs(jobs, progress=False), afc)
    assert [r["controller"] for r in rows] == list(comparison.CONTROLLERS)
    by = {r["controller"]: r for r in rows}
    for r in rows:
        assert r["status"] == "stable" and r["ate"] > 0 and r["peak_torque"] > 0
        assert r["disturbance_induced_error"] > 0  # the pulses move every controller a little
        assert r["worst_mismatch_case"] in ("×0.8", "×1.2")
    assert "switching_gain=130" in by["sliding mode"]["parameters"]
    assert by["ADRC"]["sensors"] == ["encoder angles"]
    text = comparison.markdown(rows)
    assert text.count("\n| ") == len(rows)  # one line per controller below the header
    assert "Smallest disturbance-induced error" in text


def test_dob_vs_afc_sentences_follow_the_numbers() -> None:
    def entry(ate, status="stable"):
        return {"status": status, "ate": ate, "disturbance_induced_error": ate, "peak_torque": 1.0}

    def row(condition, afc, dob, diff):
        return {"condition": condition, "AFC-CA": afc, "DOB": dob, "max_action_difference": diff}

    data = {"filter_tau": 0.02, "cutoff": 50.0, "rows": [
        row("ideal sensors", entry(0.01), entry(0.01), 1e-12), row("lag", entry(0.01), entry(0.02), 5.0),
        row("noise", entry(0.01), entry(0.0101), 1.0),
        row("limit", entry(0.01), entry(None, "unstable"), 9.0),
    ]}
    text = comparison.dob_vs_afc_markdown(data)
    assert "| limit | 0.0100 | unstable |" in text
    assert "not the one applied: lag (ATE ×2.00), limit (DOB unstable)" in text
    assert "Within 2 % of AFC-CA: noise (ATE ×1.01)" in text and "does better" not in text


@pytest.mark.slow
def test_robust_afc_row_runs_apart_and_sits_after_afc() -> None:
    scen = Scenario(duration=0.3)
    afc, robust = {"k_in": 1.0, "filter_tau": 0.02}, {"k_in": 0.8, "filter_tau": 0.02}
    extra = comparison.jobs(scen, 0, afc, robust)
    assert len(extra) == 4 and all(j.label.startswith(comparison.ROBUST_AFC) for j in extra)
    assert all(dict(j.params)["k_in"] == 0.8 for j in extra)
    results = run_jobs(comparison.jobs(scen, 0, afc), progress=False) + run_jobs(extra, progress=False)
    rows = comparison.table(results, afc, robust)
    names = [r["controller"] for r in rows]
    assert names.index(comparison.ROBUST_AFC) == names.index("AFC-CA") + 1
    assert "k_in=0.8" in rows[names.index(comparison.ROBUST_AFC)]["parameters"]
    assert "K_in chosen for the mismatched robots" in comparison.markdown(rows)
