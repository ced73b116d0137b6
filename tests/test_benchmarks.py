"""The speed benchmark runs and records what it measured; the README's tables are generated."""

import json
import math

import numpy as np
import pytest

from benchmarks import readme, speed


@pytest.mark.slow
def test_speed_cold_only_writes_the_first_start_rows(tmp_path):
    """--cold-only: the import and first-episode figures of fresh processes (empty numba cache,
    then warm) into speed.json beside what it held, with their goals, and into SPEED.md."""
    (tmp_path / "speed.json").write_text(json.dumps({"goals": {"kept": {"measured": 1.0}}, "other": 1}))
    speed.main(["--cold-only", "--out", str(tmp_path)])
    saved = json.loads((tmp_path / "speed.json").read_text())
    assert saved["other"] == 1 and "kept" in saved["goals"]  # the rows it held stay
    cold = saved["cold_start"]
    assert cold["episode_steps"] == speed.COLD_EPISODE_STEPS
    for run in ("cold", "warm"):
        figures = cold[run]
        for key in ("import_wall_s", "episode_wall_s", "process_cpu_s", "process_wall_s"):
            assert math.isfinite(figures[key]) and figures[key] > 0, (run, key)
        assert figures["jit"] and figures["compiled_kernels"]  # compiled, at the first call
    for key, goal in (("cold_import_wall_s", speed.GOAL_COLD_IMPORT_S),
                      ("cold_first_episode_cpu_s", speed.GOAL_COLD_EPISODE_CPU_S)):
        row = saved["goals"][key]
        assert row["goal"] == goal and row["met"] == (row["measured"] <= goal)
    assert saved["goals"]["cold_import_wall_s"]["measured"] == cold["cold"]["import_wall_s"]
    assert saved["goals"]["cold_first_episode_cpu_s"]["measured"] == cold["cold"]["process_cpu_s"]
    table = (tmp_path / "SPEED.md").read_text()
    assert "`import biped_env, controllers`, wall s" in table and "empty numba cache" in table


@pytest.mark.slow
def test_speed_walk_batch_only_writes_the_walking_batch_rows(tmp_path):
    """--walk-batch-only times the batched walking env + AFC-CA on both backends beside raw mj_step
    at a walking state and writes that line, its fit and its goals into speed.json beside what it
    held, and into SPEED.md."""
    (tmp_path / "speed.json").write_text(json.dumps({"goals": {"kept": {"measured": 1.0}}, "other": 1}))
    speed.main(["--walk-batch-only", "--quick", "--out", str(tmp_path)])
    saved = json.loads((tmp_path / "speed.json").read_text())
    assert saved["other"] == 1 and saved["goals"]["kept"] == {"measured": 1.0}
    wb = saved["walk_batch"]
    assert set(wb["us_per_model_step_by_backend"]) == {"rollout", "loop"}
    for per_n in wb["us_per_model_step_by_backend"].values():
        assert set(per_n) == {"1", "8"}
        for d in per_n.values():
            assert d["median"] > 0 and d["over_raw"]["median"] > 0 and d["raw_native_us"]["median"] > 0
    goal = saved["goals"]["walk_batch8_over_raw"]
    assert goal["goal"] == speed.GOAL_WALK_BATCH8_RATIO and goal["met"] == (goal["measured"] <= goal["goal"])
    assert goal["measured"] == wb["us_per_model_step_by_backend"]["rollout"]["8"]["over_raw"]["median"]
    assert set(wb["fit_by_backend"]) == {"rollout", "loop"}
    table = (tmp_path / "SPEED.md").read_text()
    assert "walking batch N = 32" not in table and "… N = 8" in table and "| 8 |" in table


@pytest.mark.slow
def test_speed_quick_writes_json_and_table(tmp_path):
    res = speed.main(["--quick", "--out", str(tmp_path)])
    saved = json.loads((tmp_path / "speed.json").read_text())
    assert saved["goals"].keys() == res["goals"].keys()
    for case in ("raw_native_us", "raw_python_us", "env_step_us", "make_env_step_us"):
        assert saved["ours"][case]["median"] > 0
    assert saved["walker2d_v5"]["env_step_us"]["median"] > saved["walker2d_v5"]["raw_python_us"]["min"] * 0.5
    assert set(saved["batch_us_per_model_step"]) == {str(n) for n in speed.BATCH_SIZES}
    assert {"python", "mujoco", "gymnasium", "numpy"} <= set(saved["versions"])
    assert "| goal | measured | goal | met |" in (tmp_path / "SPEED.md").read_text()
    walk = saved["walk"]  # the walking rows (Biped5Walk-v0 on the same harness)
    assert walk["env_step_us"]["median"] > 0 and walk["afc_steps_per_s"]["median"] > 0
    assert {"walk_overhead_ratio_vs_walker", "walk_afc_closed_loop_steps_per_s"} <= set(saved["goals"])
    assert "Biped5Walk-v0 overhead / Walker2d's" in (tmp_path / "SPEED.md").read_text()
    assert {"cold_import_wall_s", "cold_first_episode_cpu_s"} <= set(saved["goals"])  # the first start
    assert saved["cold_start"]["cold"]["import_wall_s"] > 0
    # The a + b·N fit is the least-squares line through the recorded per-N times.
    # (each N timed beside raw mj_step: the line through ratio × N, in µs at the fit's raw step)
    fit = saved["batch_fit"][saved["batch_info_level"]]
    sizes = np.array([int(n) for n in saved["batch_us_per_model_step"]])
    assert fit["in_raw_steps"]
    ratios = np.array([d["over_raw"]["median"] for d in saved["batch_us_per_model_step"].values()])
    per_batch = ratios * sizes * fit["raw_native_us"]
    b, a = np.polyfit(sizes, per_batch, 1, w=1.0 / per_batch)  # (relative residuals)
    assert abs(fit["a_fixed_us"] - a) < 1e-9 * abs(per_batch).max()
    assert abs(fit["b_per_copy_us"] - b) < 1e-9 * abs(per_batch).max()
    assert saved["goals"]["batch_fixed_us"]["measured"] == fit["a_fixed_us"]
    ops = saved["batch_operations_per_step"]["by_info_level"]
    for level in speed.BATCH_INFO_LEVELS:  # counted, and the reduced info does less work
        assert ops[level]["env"]["calls"] > 0 and ops[level]["controller"]["calls"] > 0
    assert ops["metrics"]["env"]["bytecodes"] < ops["full"]["env"]["bytecodes"]
    assert ops["metrics"]["controller"] == ops["full"]["controller"]  # the controller is the same


def test_batch_fit_recovers_a_line():
    per_model_step = {str(n): {"median": (48.0 + 3.5 * n) / n} for n in (1, 8, 32, 128, 512)}
    fit = speed._fit_batch(per_model_step, raw_native_us=3.5)
    assert abs(fit["a_fixed_us"] - 48.0) < 1e-9 and not fit["in_raw_steps"]
    assert abs(fit["b_per_copy_us"] - 3.5) < 1e-12 and abs(fit["b_over_raw"] - 1.0) < 1e-12
    assert max(abs(r) for r in fit["fit_residual_us"]) < 1e-9


def test_batch_fit_in_raw_steps_ignores_a_drifting_machine():
    """Timed beside raw mj_step, a machine that slows down during the run (raw 3 → 6 µs from
    N = 1 to 512) still gives the line of its cost in raw steps: a = 16 raw steps, b = 1.5."""
    raws = dict(zip((1, 8, 32, 128, 512), (3.0, 3.5, 4.0, 5.0, 6.0), strict=True))
    per_model_step = {str(n): {"median": (16.0 + 1.5 * n) * raw / n,
                               "over_raw": {"median": (16.0 + 1.5 * n) / n}} for n, raw in raws.items()}
    fit = speed._fit_batch(per_model_step, raw_native_us=4.0)
    assert fit["in_raw_steps"]
    assert abs(fit["a_fixed_us"] - 64.0) < 1e-9 and abs(fit["b_over_raw"] - 1.5) < 1e-12
    # through the µs medians instead, the drift bends the line: a comes out far off
    drifted = speed._fit_batch({n: {"median": d["median"]} for n, d in per_model_step.items()}, 4.0)
    assert abs(drifted["a_fixed_us"] - 64.0) > 10.0


def test_document_blocks_are_the_generated_ones():
    """Every measured block of README.md, benchmarks/README.md and docs/*.md equals what
    benchmarks/readme.py builds from docs/results, and every generated block has a home."""
    generated = readme.blocks(readme.ROOT / "docs" / "results")
    assert {"headline", "paper", "paper_runtime", "runtimes", "hardware", "speed", "render", "soak",
            "walking"} <= set(generated)
    for path, text in readme.fill_all(generated).items():
        assert path.read_text() == text, f"{path} is not regenerated: python -m benchmarks.readme"


@pytest.mark.slow
def test_walk_benchmark_quick_writes_json_report_and_figure(tmp_path):
    from benchmarks.walk import experiment as walk
    from benchmarks.walk import report as walk_report

    res = walk.main(["--quick", "--no-video", "--out", str(tmp_path)])
    saved = json.loads((tmp_path / "walk.json").read_text())
    assert set(saved["controllers"]) == set(walk.CONTROLLERS)
    for row in saved["controllers"].values():
        assert not row["walk"]["fell"] and row["walk"]["steps"] >= 5
        assert 0.0 < row["poincare"]["eigenvalue"] < 1.0  # a stable gait, measured
        assert row["walk"]["cost_of_transport"] > 0
        for push in row["pushes"].values():
            assert 0.0 <= push["walked"] <= push["value"] <= walk.PUSH_MAX
            assert set(push["marks"]) <= set("WSF") and len(push["marks"]) == push["evaluations"]
        pulses = row["stress"]["paper_pulses"]
        assert pulses["at_upper"] or abs(pulses["first_failure"] - pulses["value"] - pulses["step"]) < 1e-9
    report = (tmp_path / "REPORT.md").read_text()
    assert walk_report.BEGIN in report and "| controller |" in report
    assert (tmp_path / "walk.png").stat().st_size > 10_000
    assert res["quick"] is True


def test_the_pulse_scan_reports_survivals_past_the_first_failure():
    """A survival that is not monotone (fails at 3, survives at 4 and 6): the scan keeps the
    last amplitude before the first failure and lists those survived past it."""
    from benchmarks.walk import experiment as walk

    tried = []

    def survives(x):
        tried.append(x)
        return x < 2.5 or x in (4.0, 6.0)

    res = walk.scan_survived(survives, upper=10.0, step=1.0, lookahead=4)
    assert (res["value"], res["first_failure"], res["survived_above"]) == (2.0, 3.0, [4.0, 6.0])
    assert tried == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0] and not res["at_upper"]
    everything = walk.scan_survived(lambda x: True, upper=3.0, step=1.0, lookahead=2)
    assert everything["at_upper"] and everything["value"] == 3.0 and everything["first_failure"] is None


def test_walk_video_side_by_side(tmp_path):
    import imageio.v2 as iio

    from biped_env.walking.video import write_walk_comparison

    out = write_walk_comparison(tmp_path / "walk.mp4", tmp_path / "still.png", seconds=0.2, fps=20,
                                width=160, height=120, still_at=0.1)
    reader = iio.get_reader(out["path"])
    frames = [np.asarray(frame) for frame in reader]
    reader.close()
    assert out["frames"] == len(frames) == 4
    assert frames[0].shape == (120, 320, 3)  # two panels side by side
    assert (tmp_path / "still.png").stat().st_size > 1000
