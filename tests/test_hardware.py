"""The hardware scenario (benchmarks/hardware/experiment.py): limits, bisection, generated report."""

from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks import readme
from benchmarks.hardware import experiment as hardware
from benchmarks.hardware import report as hardware_report
from biped_env.model.actuators import RABBIT_ACTUATORS


def test_short_run_respects_the_motor_limits_and_reports_the_foot() -> None:
    run = hardware.run_amplitudes("afc", {"k_in": 1.0}, [0.0, 50.0], duration=0.2)
    limit = RABBIT_ACTUATORS.joint_torque_limit(5)
    assert np.all(np.abs(run["torque"]) <= limit * (1 + 1e-9))
    assert np.abs(run["torque"][:, 1]).max() == pytest.approx(limit.max())  # the pulses saturate
    tipping, _ = hardware.foot_flags(run["cop"], run["ground_force"], hardware.HARDWARE_FOOT)
    assert not tipping[:, 0].any() and tipping[:, 1].any()  # the first pulse tips the foot
    assert hardware.survives(run, 0) and not hardware.survives(run, 1)


def test_bisection_brackets_the_threshold(monkeypatch) -> None:
    """With a fake plant that survives exactly the amplitudes below 7.3 N·m, the bracket
    closes on 7.3 to 50/17³."""
    threshold = 7.3

    def fake(kind, params, amplitudes, seed=0, duration=hardware.DURATION):
        n = len(amplitudes)
        return {"amps": np.asarray(amplitudes, dtype=float), "ended": np.full(n, -1)}

    monkeypatch.setattr(hardware, "run_amplitudes", fake)
    monkeypatch.setattr(hardware, "survives", lambda run, i: run["amps"][i] < threshold)
    out = hardware.bisect_amplitude("pd", {}, high=50.0, rounds=3, width=16)
    assert out["survived"] < threshold <= out["failed"]
    assert out["failed"] - out["survived"] <= 50.0 / 17**3 + 1e-12
    monkeypatch.setattr(hardware, "survives", lambda run, i: False)
    assert hardware.bisect_amplitude("pd", {})["survived"] is None
    monkeypatch.setattr(hardware, "survives", lambda run, i: True)
    assert hardware.bisect_amplitude("pd", {})["survived"] == 50.0


def test_target_pose_statics() -> None:
    """The CoM at θ̄ from the link table, the foot margin and the static amplitude bound."""
    com = hardware.target_com_x()
    assert com == pytest.approx(0.2544, abs=1e-4)
    assert hardware.HARDWARE_FOOT.toe > com > hardware.DEFAULT_FOOT.toe


def test_committed_report_and_readme_follow_from_hardware_json() -> None:
    results = readme.ROOT / "docs" / "results"
    res = json.loads((results / "hardware.json").read_text())
    report = (results / "REPORT.md").read_text()
    assert hardware_report.section(res) in report
    assert "hardware" in readme.blocks(results)
    for row in res["controllers"].values():
        for case in ("paper_pulses", "no_disturbance"):
            assert not row[case]["exceeds_limits"]
            assert row[case]["peak_torque"] <= 150.0 + 1e-9
        assert row["no_disturbance"]["disturbance_induced_error"] == 0.0
    assert set(res["config"]["sensor_sources"]) >= {"accel_noise", "encoder_resolution", "current"}
