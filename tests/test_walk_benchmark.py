"""The walking benchmark's measurements: outcomes (walked / stalled / fell), grid scans, the
mid-step Poincaré section and the orbit's cost of transport."""

from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks.walk import experiment as walk


def _run(touchdowns, end, fell=False):
    return {"touchdown_times": list(touchdowns), "time_s": end, "fell": fell,
            "fell_at_s": end if fell else None, "steps": len(touchdowns)}


def test_classify_tells_a_stall_from_a_fall_and_a_walk():
    steady = np.arange(1, 21) * 0.48
    assert walk.classify(_run(steady, 10.0))["outcome"] == "walked"
    # stands in double support for 2.1 s, then walks on (PD pushed backward 34.4 N·s at 0.75)
    stood = walk.classify(_run([0.48, 0.93, 3.03, 3.66, 4.19], 4.48))
    assert (stood["outcome"], stood["resumed"]) == ("stalled", True)
    assert stood["longest_gap_s"] == pytest.approx(2.1)
    # stops after two steps and stands to the end
    still = walk.classify(_run([0.48, 0.96], 4.48))
    assert (still["outcome"], still["resumed"]) == ("stalled", False)
    # a fall is a fall whatever the gaps
    assert walk.classify(_run([0.48], 3.0, fell=True))["outcome"] == "fell"
    # no step at all from the start: a stall
    assert walk.classify(_run([], 2.0))["outcome"] == "stalled"
    # just under the gap: walked
    assert walk.classify(_run([walk.STALL_GAP - 0.01, 2 * walk.STALL_GAP - 0.02], 2 * walk.STALL_GAP - 0.03)
                         )["outcome"] == "walked"


def test_scan_outcomes_marks_each_cell_and_keeps_walked_upright_and_fallen_apart():
    table = {1.0: "walked", 2.0: "walked", 3.0: "stalled", 4.0: "walked", 5.0: "fell", 6.0: "stalled",
             7.0: "fell", 8.0: "walked"}
    tried = []

    def outcome(x):
        tried.append(x)
        return {"outcome": table[x]}

    res = walk.scan_outcomes(outcome, sorted(table), lookahead=2)
    assert tried == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]  # stops 2 past the first fall
    assert res["marks"] == "WWSWFSF"
    assert (res["walked"], res["value"], res["first_stall"], res["first_failure"]) == (2.0, 4.0, 3.0, 5.0)
    assert res["survived_above"] == [6.0] and not res["at_upper"]
    # a stalled cell is never counted as a fall, a fallen one never as upright
    for x, o in res["cells"]:
        assert (o == "fell") == (x in (5.0, 7.0))
    everything = walk.scan_outcomes(lambda x: {"outcome": "walked"}, [1.0, 2.0], lookahead=1)
    assert everything["at_upper"] and everything["value"] == everything["walked"] == 2.0
    with pytest.raises(ValueError, match="outcome"):
        walk.scan_outcomes(lambda x: {"outcome": "hopped"}, [1.0], lookahead=0)


def test_the_orbits_cost_of_transport_comes_from_its_data():
    """The tracked orbit's CoT (≈ 0.270) and the FROST source's (≈ 0.246) by the same formula;
    here by a midpoint rule on a cubic interpolation of the samples, an independent quadrature."""
    from biped_env.model.params import RABBIT
    from biped_env.world.gait import load_gait

    gait = load_gait()
    cot = walk.orbit_cost_of_transport(gait, RABBIT.total_mass, 9.81)
    t = gait.orbit_t
    fine = np.linspace(t[0], t[-1], 20001)
    mid = 0.5 * (fine[1:] + fine[:-1])
    power = sum(np.abs(np.interp(mid, t, gait.orbit_tau[:, j]) * np.interp(mid, t, gait.orbit_dq[:, 3 + j]))
                for j in range(4))
    independent = float((power * np.diff(fine)).sum() / (RABBIT.total_mass * 9.81 * gait.step_length))
    assert cot == pytest.approx(independent, rel=0.02)
    assert 0.26 < cot < 0.28
    source = walk.source_cost_of_transport(RABBIT.total_mass, 9.81)
    assert 0.24 < source < 0.25 and cot > source


def test_the_mid_step_section_samples_the_orbits_phase_rate_at_s_half():
    """One θ̇_p sample per step at s = 0.5, below the post-touchdown rate as on the orbit (the
    inverted pendulum is slowest over the foot). On the settled AFC-CA walk it is the orbit's θ̇_p at
    s = 0.5 (from the gait data's samples, θ_p = pitch + hip_st + knee_st/2) within 6 %: the walk is
    ≈ 2 % faster than the orbit (0.79 against 0.774 m/s)."""
    from biped_env.world.gait import load_gait

    res = walk.walk_once("afc", 3.0)
    assert not res["fell"] and len(res["rates_mid"]) in (res["steps"], res["steps"] + 1)
    gait = load_gait()
    q, dq = gait.orbit_q, gait.orbit_dq
    theta_p = q[:, 2] + q[:, 3] + 0.5 * q[:, 4]
    rate_p = dq[:, 2] + dq[:, 3] + 0.5 * dq[:, 4]
    s = (theta_p - gait.theta_plus) / (gait.theta_minus - gait.theta_plus)
    orbit_mid = float(np.interp(0.5, s, rate_p))
    assert np.mean(res["rates_mid"][-3:]) == pytest.approx(orbit_mid, rel=0.06)
    assert orbit_mid < rate_p[0]
    assert all(mid < plus for mid, plus in zip(res["rates_mid"], res["rates_plus"], strict=False))
    assert len(res["touchdown_times"]) == res["steps"]
    assert np.all(np.diff(res["touchdown_times"]) > 0.3)


@pytest.mark.slow
def test_quick_walk_benchmark_writes_the_new_fields_consistently(tmp_path):
    res = walk.main(["--quick", "--no-video", "--no-terrain", "--controllers", "pd,afc",
                     "--out", str(tmp_path)])
    saved = json.loads((tmp_path / "walk.json").read_text())
    assert set(saved["controllers"]) == {"pd", "afc"} and res["quick"] is True
    orbit = saved["orbit"]
    assert 0.26 < orbit["cost_of_transport"] < 0.28
    assert orbit["cost_of_transport_source"] < orbit["cost_of_transport"]
    assert saved["outcomes"]["stall_gap_s"] == walk.STALL_GAP
    for row in saved["controllers"].values():
        by = row["poincare"]["by_timestep"]
        assert set(by) == {"1ms", "0.5ms"}
        for sec in by.values():
            assert 0.0 < sec["mid_step"]["eigenvalue"] < 1.0 and sec["mid_step"]["pairs"] > 0
            assert sec["impact"]["eigenvalue"] is not None
        assert row["poincare"]["eigenvalue"] == by["1ms"]["mid_step"]["eigenvalue"]
        assert row["walk"]["outcome"] == "walked"
        scans = [*row["pushes"].values(), row["stress"]["paper_pulses"]]
        for scan in scans:
            assert len(scan["marks"]) == len(scan["cells"]) == scan["evaluations"]
            for (_, o), detail in zip(scan["cells"], scan["details"], strict=True):
                assert o == detail["outcome"]
                if o == "stalled":  # upright: no fall, but a long interval without a touchdown
                    assert detail["fell_at_s"] is None and detail["longest_gap_s"] >= walk.STALL_GAP
                if o == "walked":
                    assert detail["fell_at_s"] is None and detail["longest_gap_s"] < walk.STALL_GAP
                if o == "fell":
                    assert detail["fell_at_s"] is not None
            assert scan["walked"] <= scan["value"]
            if not scan["at_upper"]:
                assert dict(map(tuple, scan["cells"]))[scan["first_failure"]] == "fell"
        for key in ("realistic_noise", "mass_x0.9", "mass_x1.1"):
            assert row["stress"][key]["outcome"] in walk.OUTCOMES
    assert "terrain" not in saved["controllers"]["pd"] and saved["terrain"]["run"] is False
    report = (tmp_path / "REPORT.md").read_text()
    assert "mid-step" in report and "`W" in report


@pytest.mark.slow
@pytest.mark.skipif(not walk.terrain_available(), reason="Biped5Walk-v0 has no terrain= yet")
def test_terrain_envelope_quick_scans_every_terrain_with_marked_cells():
    env = walk.terrain_envelope("pd", quick=True)
    assert {"uphill_deg", "downhill_deg", "step_down_m", "step_up_m", "rough_m"} <= set(env)
    for key in ("uphill_deg", "downhill_deg", "step_down_m", "step_up_m", "rough_m"):
        scan = env[key]
        assert len(scan["marks"]) == scan["evaluations"] > 0 and set(scan["marks"]) <= set("WSF")
        assert 0.0 <= scan["walked"] <= scan["value"]
    # a rough cell is the worst of its seeds, and stops at the first seed that falls
    for (_, outcome), detail in zip(env["rough_m"]["cells"], env["rough_m"]["details"], strict=True):
        assert outcome == max(detail["seeds"], key=walk.OUTCOMES.index)
        assert "fell" not in detail["seeds"][:-1]
    # the flat gait walks the quick grid's first slope, 4°, up and down (measured: PD to 5° up, 10° down)
    assert env["uphill_deg"]["cells"][0][1] != "fell" and env["downhill_deg"]["cells"][0][1] != "fell"


def test_kinetic_energy_is_mujocos_own():
    """½·q̇ᵀ·M·q̇ of the helper against MuJoCo's energy (mjENBL_ENERGY: data.energy[1]) at a walking
    state, an independent evaluation of the same quantity (armature included in both)."""
    import mujoco

    from biped_env.walking.env import Biped5WalkEnv

    env = Biped5WalkEnv()
    env.reset(seed=0)
    for _ in range(120):
        env.step(np.zeros(4))
    model, data = env.model, env.data
    ke = walk.kinetic_energy(model, mujoco.MjData(model), data.qpos, data.qvel)
    probe = mujoco.MjData(model)
    probe.qpos[:], probe.qvel[:] = data.qpos, data.qvel
    model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    mujoco.mj_forward(model, probe)
    assert ke > 1.0 and ke == pytest.approx(float(probe.energy[1]), rel=1e-9)


def test_tilt_gravity_turns_it_in_the_sagittal_plane():
    from biped_env.walking.env import Biped5WalkEnv

    env = Biped5WalkEnv()
    g = np.linalg.norm(env.model.opt.gravity)
    walk.tilt_gravity(env, 2.0)
    gx, gy, gz = env.model.opt.gravity
    assert np.hypot(gx, gz) == pytest.approx(g) and gy == 0.0
    assert gx < 0 and np.degrees(np.arctan2(-gx, -gz)) == pytest.approx(2.0)  # uphill: pulls back


def _orbit_spread():
    """The leg spread of the gait's pre-impact pose, from its data: each leg's foot-to-hip line is at
    pitch + hip + knee/2 from the vertical (femur = tibia)."""
    from biped_env.world.gait import load_gait

    q = load_gait().orbit_q[-1]
    return abs((q[2] + q[3] + 0.5 * q[4]) - (q[2] + q[5] + 0.5 * q[6]))


def test_impacts_record_the_touchdown_geometry_and_the_energy_lost():
    """Each touchdown of a 3 s walk: the impact takes kinetic energy (T⁻ > T⁺, a fraction in (0, 1)),
    the leg spread on flat ground is the orbit's pre-impact spread, and on a real +1° slope the swing
    foot meets the higher ground earlier in the phase, with a smaller spread."""
    from biped_env.world.terrain import Slope

    flat = walk.walk_once("ct", 3.0, impacts=True)
    assert len(flat["impacts"]) >= flat["steps"] - 1 >= 4
    for row in flat["impacts"]:
        assert row["ke_before_j"] > row["ke_after_j"] > 0
    summary = walk.impact_summary(flat["impacts"])
    assert 0 < summary["ke_loss_fraction"] < 1
    assert summary["ke_loss_j"] == pytest.approx(summary["ke_before_j"] - summary["ke_after_j"])
    assert summary["leg_spread_rad"] == pytest.approx(_orbit_spread(), rel=0.03)
    assert summary["phase_before"] < 1.0 < summary["phase_before"] + 0.01
    up = walk.impact_summary(walk.walk_once("ct", 3.0, impacts=True, env_kwargs={"terrain": Slope(1.0)})
                             ["impacts"])
    assert up["phase_before"] < summary["phase_before"] - 0.01
    assert up["leg_spread_rad"] < summary["leg_spread_rad"]


def _fake_gait_result(uphill_speed):
    """A walk.json with one controller on the mechanism's grounds (made-up numbers)."""
    def ground(speed, s_before, spread, loss_fraction, length=0.36, period=None):
        period = period or length / speed
        ke = 37.0
        return {"outcome": "walked", "fell_at_s": None, "steps": 20, "distance_m": 10 * speed,
                "mean_speed_mps": speed, "mid_step_rate": 0.9, "impact_steps": 18, "cost_of_transport": 0.33,
                "impact_step_length_m": length, "impact_step_period_s": period,
                "impact_phase_before": s_before, "impact_phase_after": 0.01, "impact_leg_spread_rad": spread,
                "impact_ke_before_j": ke, "impact_ke_after_j": ke * (1 - loss_fraction),
                "impact_ke_loss_j": ke * loss_fraction, "impact_ke_loss_fraction": loss_fraction,
                "impact_ke_loss_per_s_w": ke * loss_fraction / period,
                "impact_ke_loss_per_m_j": ke * loss_fraction / length}

    terrain = {"flat": ground(0.80, 0.995, 0.49, 0.67),
               "slope+1": ground(uphill_speed, 0.97, 0.45, 0.65, 0.34),
               "slope-2": ground(0.74, 1.07, 0.57, 0.66, 0.43), "step-0.02": ground(0.79, 1.0, 0.49, 0.67),
               "gravity+1": ground(0.63, 0.995, 0.49, 0.67), "gravity-2": ground(1.06, 0.995, 0.49, 0.67)}
    return {"seconds": 10.0, "terrain": {"step_at_m": 1.5, "gait_seconds": 10.0},
            "controllers": {"pd": {"name": "PD", "gait_on_terrain": terrain}}}


def test_the_slope_prose_follows_the_numbers():
    """The generated mechanism text says faster or slower, early or late, a smaller or larger
    fraction, from the numbers it is given, not from a fixed story."""
    from benchmarks.walk import report

    fast = report.gait_mechanism_text(_fake_gait_result(0.88))
    slow = report.gait_mechanism_text(_fake_gait_result(0.70))
    up_fast, up_slow = fast.split("\n\n")[0], slow.split("\n\n")[0]
    assert "(faster" in up_fast and "(slower" in up_slow
    assert "early" in up_fast and "smaller leg spread" in up_fast and "a smaller fraction" in up_fast
    assert "the opposite of the real slopes" in fast and "the opposite of the real slopes" not in slow
    block = report.gait_terrain_block(_fake_gait_result(0.88))
    assert "`Slope(1.0)`" in block and "gravity tilted −2°" in block and "| PD |" in block
    assert report.gait_terrain_block({"controllers": {}, "terrain": {"run": False}, "seconds": 10.0})
