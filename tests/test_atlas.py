"""The robustness atlas: its quick grid runs and its summary follows from its own table."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from benchmarks.atlas import experiment as atlas
from benchmarks.atlas.analysis import summarize_atlas
from benchmarks.paper import report as paper_report


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("atlas")
    summary = atlas.main(["--quick", "--out", str(out), "--no-progress", "--backend", "processes",
                          "--workers", "2"])
    return out, summary, pd.read_parquet(out / "atlas.parquet")


@pytest.mark.slow
def test_quick_atlas_writes_every_output(quick) -> None:
    out, summary, table = quick
    for name in ("atlas.json", "atlas.parquet", "REPORT.md", "atlas_off.png", "atlas_20ms.png",
                 "atlas_wins.png"):
        assert (out / name).stat().st_size > 0, name
    saved = json.loads((out / "atlas.json").read_text())
    assert saved["headline"] == summary["headline"] and saved["run"]["quick"]
    grid = atlas.QUICK
    n_conditions = (len(grid["plant_mass_scale"]) * len(grid["noise"]) * len(grid["actuators"])
                    * len(grid["disturbances"]))
    assert summary["counts"]["conditions"] == n_conditions
    assert summary["counts"]["afc_jobs"] == n_conditions * len(grid["k_in"]) * len(grid["filter_tau"])
    # Each job has an undisturbed twin, shared by the disturbances of one model.
    assert summary["counts"]["jobs"] < summary["counts"]["episodes"] < 2 * summary["counts"]["jobs"]
    assert set(table["kind"]) == {"afc", "pd"} and table["disturbance_induced_error"].notna().any()
    heat = summary["per_filter"]["20 ms"]["heatmaps"]["paper"]["die"]
    assert np.shape(heat) == (len(grid["plant_mass_scale"]), len(grid["k_in"]))
    report = (out / "REPORT.md").read_text()
    assert "## Robustness atlas" in report and summary["headline"] in report


@pytest.mark.slow
def test_robust_best_k_in_follows_from_the_table(quick) -> None:
    _, summary, table = quick
    rb = summary["per_filter"]["20 ms"]["robust_best"]
    afc = table[(table["kind"] == "afc") & (table["param.filter_tau"] == 0.02)
                & (table["param.k_in"] == rb["k_in"])]
    fell = afc["status"].isin(["unstable", "error"]) | afc["twin_status"].isin(["unstable", "limit_cycle"])
    assert (~fell).sum() > 0
    # With one seed a cell is one run: the worst DIE over the surviving cells, recomputed here.
    assert rb["worst_die"] == pytest.approx(afc.loc[~fell, "disturbance_induced_error"].max(), rel=1e-12)
    assert rb["failed_conditions"] == int(fell.sum())


@pytest.mark.slow
def test_afc_beats_pd_on_the_nominal_paper_robot(quick) -> None:
    """The paper's claim, in the atlas: with the paper's motors, the nominal-ish robot and the
    paper's pulses, AFC-CA (K_in = 1, 20 ms) rejects the pulses much better than PD."""
    _, _, table = quick
    cond = ((table["scenario.actuators"] == "paper") & (table["scenario.name"] == "pulses")
            & (table["scenario.noise"] == 0.0))
    afc = table[cond & (table["kind"] == "afc") & (table["param.k_in"] == 1.0)
                & (table["param.filter_tau"] == 0.02)]
    pd_ = table[cond & (table["kind"] == "pd")]
    merged = afc.merge(pd_, on="scenario.plant_mass_scale", suffixes=("_afc", "_pd"))
    assert len(merged) == len(atlas.QUICK["plant_mass_scale"])
    assert (merged["disturbance_induced_error_afc"] < 0.5 * merged["disturbance_induced_error_pd"]).all()


def test_summary_counts_a_falling_cell_as_failed() -> None:
    rows = []
    for kind, k_in, status, die in (("afc", 1.0, "stable", 0.001), ("afc", 2.0, "unstable", None),
                                    ("pd", None, "stable", 0.004)):
        rows.append({"kind": kind, "param.k_in": k_in, "param.filter_tau": 0.02 if kind == "afc" else None,
                     "scenario.plant_mass_scale": 1.0, "scenario.noise": 0.0, "scenario.actuators": "paper",
                     "scenario.name": "pulses", "seed": 0, "status": status, "twin_status": "stable",
                     "ate": die, "disturbance_induced_error": die, "saturation_time": 0.0,
                     "event_peak_error_max": die, "batch_episodes": 2, "batch_size": 1})
    s = summarize_atlas(pd.DataFrame(rows), {"actuators": ["paper"]})
    f = s["per_filter"]["20 ms"]
    assert f["robust_best"]["k_in"] == 1.0 and f["robust_best"]["failed_conditions"] == 0
    assert f["win_fraction"] == [[1.0, 0.0]]  # 0.001 ≤ 0.5 × 0.004; the fallen K_in = 2 never wins
    assert f["wins_everywhere_k_in"] == [1.0]


def test_paper_report_keeps_the_atlas_section(tmp_path) -> None:
    report = tmp_path / "REPORT.md"
    report.write_text("# old\n\n<!-- BEGIN atlas -->\n## Robustness atlas\nkept\n<!-- END atlas -->\n")
    assert "kept" in paper_report.kept_blocks(report)
    assert paper_report.kept_blocks(tmp_path / "missing.md") == ""
