"""The walking atlas: its grid, and (slow) a quick run's outputs and their consistency."""

from __future__ import annotations

import json

import pytest

from benchmarks.walk_atlas.experiment import FULL, QUICK, atlas_jobs, conditions
from biped_env.experiments import plan_jobs
from biped_env.experiments.walking import WalkScenario


def test_the_full_grid_has_over_ten_thousand_episodes_and_shares_its_twins() -> None:
    jobs = atlas_jobs(FULL)
    assert len(jobs) == 10_800 and len(plan_jobs(jobs)[1]) == len(jobs)  # no job twice
    assert jobs[0].scenario.plant_mass_scale == 1.0 and jobs[0].scenario.noise == 0.0  # nominal first
    # the undisturbed job of a robot *is* the twin of that robot's disturbed jobs
    twins = {(j.kind, j.params, j.seed, j.scenario.undisturbed()) for j in jobs if "disturbance" in j.metrics}
    plain = {(j.kind, j.params, j.seed, j.scenario) for j in jobs if j.scenario.name == "undisturbed"}
    assert len(twins - plain) == 12 * 5  # only seed 1 of the ideal-sensor robots has no undisturbed job
    assert len(conditions(FULL)) == 35
    assert all(isinstance(j.scenario, WalkScenario) and j.scenario.duration == 5.0 for j in jobs)


@pytest.mark.slow
def test_the_quick_atlas_writes_its_outputs(tmp_path) -> None:
    from benchmarks.readme import blocks
    from benchmarks.walk_atlas.experiment import main

    summary = main(["--quick", "--out", str(tmp_path), "--no-progress"])
    data = json.loads((tmp_path / "walk_atlas.json").read_text())
    assert data["episodes"] == summary["episodes"] == data["jobs"] + data["twins"]
    assert data["jobs"] == len(atlas_jobs(QUICK)) and data["complete"]
    assert sum(data["status_counts"].values()) == data["jobs"]
    for name in data["figures"]:
        assert (tmp_path / name).stat().st_size > 1000
    c = data["comparisons"]["afc_vs_pd"]
    assert c["a_walks"] - c["helps"] + c["hurts"] == c["b_walks"]  # the counts add up
    assert "AFC-CA" in data["answer"]
    made = blocks(tmp_path)
    assert "walk_atlas" in made and "walk_atlas_summary" in made
