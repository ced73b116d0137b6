"""The scaling benchmark runs (quick) and its projection is the arithmetic it claims."""

from __future__ import annotations

import json

import pytest

from benchmarks import scaling


def test_projection_arithmetic() -> None:
    p = scaling.project(per_core_episodes_per_s=100.0, chunk_size=50, episodes_per_job=1.2,
                        batch_compute_s=0.6, task_overhead_s=0.01, cores=10, episodes=6000)
    assert p["chunks"] == 100 and p["waves"] == 10  # 60 episodes a chunk, 10 chunks a core
    assert p["chunk_s"] == pytest.approx(0.61) and p["wall_s"] == pytest.approx(6.1)
    assert p["overhead_fraction"] == pytest.approx(0.01 / 0.61)


@pytest.mark.slow
def test_quick_scaling_measures_both_worker_counts(tmp_path) -> None:
    res = scaling.main(["--quick", "--out", str(tmp_path)])
    saved = json.loads((tmp_path / "scaling.json").read_text())
    assert set(saved["best"]) == {"processes:1", "processes:2"} and saved["chunks"] == 2
    for run in saved["best"].values():
        assert run["episodes"] > res["jobs"] and run["episodes_per_s"] > 0
    assert saved["speedup_2_workers"]["processes"] > 0
