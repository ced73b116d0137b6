"""The gait optimizer's dynamics against MuJoCo, the gait library, and the env's ``gait=`` and
``speed_command=`` (biped_env.gaits; docs/gaits.md)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import biped_env  # noqa: F401  (registers the envs)
from biped_env.gaits import gait_library, library_gait, speed_range
from biped_env.gaits.command import SpeedCommand
from biped_env.model.mjcf import ModelConfig
from biped_env.walking.model import load_floor_model
from biped_env.world.gait import load_gait
from biped_env.world.terrain import Slope


@pytest.fixture(scope="module")
def walker():
    pytest.importorskip("casadi")
    from biped_env.gaits.model import walker_model

    return walker_model()


@pytest.fixture(scope="module")
def floor():
    model, index = load_floor_model(ModelConfig(base="floor", actuators="rabbit"))
    return model, index


def _mujoco_dynamics(floor, q7, dq7):
    model, _ = floor
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = q7, dq7
    mujoco.mj_forward(model, data)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, mass, data.qM) if hasattr(data, "qM") else mujoco.mj_fullM(model, data, mass)
    return mass, data.qfrc_bias.copy()


def test_floating_dynamics_match_mujoco(walker, floor):
    """M(q) and h(q, q̇) = C q̇ + G of the 7-coordinate model are MuJoCo's mj_fullM and qfrc_bias."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        q7, dq7 = rng.uniform(-1.0, 1.0, 7), rng.uniform(-4.0, 4.0, 7)
        mass, bias = _mujoco_dynamics(floor, q7, dq7)
        np.testing.assert_allclose(np.array(walker.floating.mass_matrix(q7)), mass, rtol=0, atol=1e-9)
        np.testing.assert_allclose(np.array(walker.floating.bias(q7, dq7)).ravel(), bias, rtol=0, atol=1e-9)


def test_pinned_dynamics_match_mujoco_through_the_stance_constraint(walker, floor):
    """The pinned model (Lagrangian and closed form) is MuJoCo's floating-base model mapped through
    the stance foot's constraint q₇ = φ(q₅): M₅ = JᵀM₇J, h₅ = Jᵀ(h₇ + M₇ J̇q̇₅), J = ∂φ/∂q₅."""
    import casadi as ca

    q5s, dq5s = ca.SX.sym("q", 5), ca.SX.sym("dq", 5)
    q7s, _ = walker.pinned.floating(q5s, dq5s)
    jac = ca.jacobian(q7s, q5s)
    jdot_qdot = ca.jtimes(ca.mtimes(jac, dq5s), q5s, dq5s)
    maps = ca.Function("maps", [q5s, dq5s], [q7s, jac, jdot_qdot])
    rng = np.random.default_rng(1)
    model, index = floor
    for _ in range(20):
        q5, dq5 = rng.uniform(-1.0, 1.0, 5), rng.uniform(-4.0, 4.0, 5)
        q7, j, jd = (np.array(v) for v in maps(q5, dq5))
        q7, jd = q7.ravel(), jd.ravel()
        mass, bias = _mujoco_dynamics(floor, q7, j @ dq5)
        data = mujoco.MjData(model)
        data.qpos[:] = q7
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(data.site_xpos[index.foot_site_ids[0]][[0, 2]], 0.0, atol=1e-12)
        m5, h5 = j.T @ mass @ j, j.T @ (bias + mass @ jd)
        for mass_fn, bias_fn in (
            (walker.pinned.mass_matrix, walker.pinned.bias),
            (walker.pinned.compact_mass_matrix, walker.pinned.compact_bias),
        ):
            np.testing.assert_allclose(np.array(mass_fn(q5)), m5, rtol=0, atol=1e-9)
            np.testing.assert_allclose(np.array(bias_fn(q5, dq5)).ravel(), h5, rtol=0, atol=1e-9)


def test_impact_invariance_and_the_orbit_reproduce_the_shipped_gait(walker):
    """From the shipped gait's α₂…α₅ and θ⁻ alone, the impact map gives back its α₀, α₁ and θ⁺ (the
    data derived them the same way), and the zero dynamics give back its hzd_orbit block."""
    from biped_env.gaits.hzd import parameter_function
    from biped_env.gaits.optimize import exact_orbit

    gait = load_gait()
    alpha, theta_plus = parameter_function(walker)(gait.alpha[:, 2:], gait.theta_minus)
    np.testing.assert_allclose(np.array(alpha), gait.alpha, atol=2e-6)
    assert float(theta_plus) == pytest.approx(gait.theta_plus, abs=1e-6)
    orbit = exact_orbit(walker, gait.alpha, gait.theta_plus, gait.theta_minus, fine=500)
    assert orbit["duration_s"] == pytest.approx(gait.step_duration, abs=2e-5)
    assert orbit["length_m"] == pytest.approx(gait.step_length, abs=1e-5)
    assert orbit["poincare_slope"] == pytest.approx(gait.poincare_slope, abs=0.005)
    np.testing.assert_allclose(np.abs(orbit["tau"]).max(axis=0), gait.peak_torque, atol=0.05)


def test_library_files_are_exact_orbits_of_their_targets():
    """Every library gait: its exact orbit's speed is the target's, its Poincaré eigenvalue < 1, its
    torques and joint speeds within the settings' limits, its friction within the cone."""
    entries = gait_library()
    assert len(entries) >= 20
    slopes = {(e.speed, e.slope_deg) for e in entries}
    for v in (0.5, 0.75):
        assert {(v, -4.0), (v, 4.0), (v, 0.0)} <= slopes
    for entry in entries:
        data = json.loads(entry.path.read_text())
        orbit, settings = data["hzd_orbit_full_dynamics"], data["optimizer"]["settings"]
        assert orbit["speed_mps"] == pytest.approx(entry.speed, rel=2e-3)
        assert 0 < orbit["poincare_slope"] < 1
        assert max(orbit["peak_abs_tau_Nm"]) <= settings["torque_limit"] * 1.01
        assert max(orbit["peak_abs_joint_speed_radps"]) <= settings["joint_speed_limit"] * 1.01
        assert orbit["max_friction_ratio"] <= settings["friction"] * settings["friction_use"] * 1.02


def test_the_library_loads_without_casadi():
    code = (
        "import sys; sys.modules['casadi'] = None\n"
        "import gymnasium as gym, biped_env\n"
        "env = gym.make('Biped5Walk-v0', gait=0.55); env.reset(seed=0)\n"
        "from biped_env.gaits import library_gait; library_gait(0.6)\n"
        "assert sys.modules['casadi'] is None\n"
        "print(env.unwrapped.gait.speed)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert float(out.stdout.split()[-1]) == pytest.approx(0.55, rel=1e-4)


def test_gait_speed_picks_the_library_gait_or_blends_its_neighbours():
    low, high = speed_range()
    assert low <= 0.3 and high >= 1.2
    exact = library_gait(0.5)
    env = gym.make("Biped5Walk-v0", gait=0.5)
    np.testing.assert_array_equal(env.unwrapped.gait.alpha, exact.alpha)
    first, second = library_gait(0.5), library_gait(0.55)
    mid = library_gait(0.52)
    np.testing.assert_allclose(mid.alpha, 0.6 * first.alpha + 0.4 * second.alpha, atol=1e-12)
    assert mid.theta_minus == pytest.approx(0.6 * first.theta_minus + 0.4 * second.theta_minus)
    assert mid.speed == 0.52
    obs, _ = env.reset(seed=0)
    assert obs["speed_command"][0] == pytest.approx(exact.speed)
    # gait= takes a file and a Gait too.
    path = next(e.path for e in gait_library() if e.speed == 0.5 and e.slope_deg == 0.0)
    by_path = gym.make("Biped5Walk-v0", gait=str(path)).unwrapped.gait
    np.testing.assert_array_equal(by_path.alpha, exact.alpha)
    assert gym.make("Biped5Walk-v0", gait=exact).unwrapped.gait is exact


def test_default_gait_and_observation_are_the_shipped_gait():
    env = gym.make("Biped5Walk-v0")
    assert env.unwrapped.gait is load_gait()
    obs, _ = env.reset(seed=0)
    assert obs["speed_command"][0] == load_gait().speed
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"gait": -0.5}, "gait"),
        ({"gait": math.nan}, "gait"),
        ({"gait": 5.0}, "gait"),
        ({"gait": "no_such_gait.json"}, "gait"),
        ({"gait": [0.5]}, "gait"),
        ({"gait": True}, "gait"),
        ({"speed_command": "fast"}, "speed_command"),
        ({"speed_command": [(0.0, -1.0)]}, "speed_command"),
        ({"speed_command": [(1.0, 0.5), (0.5, 0.6)]}, "speed_command"),
        ({"speed_command": []}, "speed_command"),
        ({"speed_command": lambda t: math.nan}, "speed_command"),
        ({"gait": 0.5, "speed_command": [(0.0, 0.5)]}, "speed_command"),
    ],
)
def test_bad_gait_and_speed_command_raise_naming_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        gym.make("Biped5Walk-v0", **kwargs)


def _walk(env_kwargs: dict, seconds: float):
    from controllers import AFCCAController

    env = gym.make("Biped5Walk-v0", **env_kwargs).unwrapped
    ctrl = AFCCAController.from_env(env)
    obs, _ = env.reset(seed=0)
    ctrl.reset()
    commands, x0 = [], float(env.data.qpos[0])
    for _ in range(int(round(seconds / env.dt))):
        obs, _, terminated, _, info = env.step(ctrl(obs))
        assert not terminated, info["termination_reason"]
        if info["touchdown"]:
            commands.append(float(obs["speed_command"][0]))
    return (float(env.data.qpos[0]) - x0) / seconds, commands


def test_afc_walks_a_library_gait_at_its_speed():
    speed, _ = _walk({"gait": 0.6}, 4.0)
    assert speed == pytest.approx(0.6, rel=0.1)


def test_speed_command_moves_through_the_library_once_per_step():
    command = SpeedCommand([(0.0, 0.5), (1.0, 0.8)], max_change=0.05)
    _, commands = _walk({"speed_command": command}, 4.0)
    assert commands[0] == pytest.approx(0.5, rel=1e-4)
    steps = np.diff(commands)
    assert np.all(steps >= -1e-12) and np.all(steps <= 0.05 + 1e-12)
    assert commands[-1] >= 0.6 - 1e-9


def test_cli_bad_request_writes_nothing(tmp_path, capsys):
    pytest.importorskip("casadi")
    from biped_env.gaits.__main__ import main

    out = tmp_path / "gait.json"
    for speed in ("nan", "-0.3", "0", "40"):
        with pytest.raises(SystemExit) as exc:
            main(["optimize", "--speed", speed, "--out", str(out)])
        assert exc.value.code == 2
        assert "--speed" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["optimize", "--speed", "0.6", "--slope", "nan", "--out", str(out)])
    with pytest.raises(SystemExit):
        main(["optimize", "--speed", "0.6", "--out", str(tmp_path / "missing" / "gait.json")])
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_cli_optimizes_from_the_library_and_refuses_an_infeasible_speed(tmp_path):
    pytest.importorskip("casadi")
    from biped_env.gaits.__main__ import main

    out = tmp_path / "gait.json"
    assert main(["optimize", "--speed", "0.62", "--out", str(out), "--print-every", "0"]) == 0
    data = json.loads(out.read_text())
    assert data["hzd_orbit_full_dynamics"]["speed_mps"] == pytest.approx(0.62, rel=2e-3)
    assert data["optimizer"]["seed"].startswith("library")
    bad = tmp_path / "bad.json"
    assert (
        main(
            [
                "optimize",
                "--speed",
                "0.62",
                "--torque-limit",
                "5",
                "--out",
                str(bad),
                "--print-every",
                "0",
                "--max-iter",
                "100",
            ]
        )
        == 1
    )
    assert not bad.exists()


@pytest.mark.parametrize("slope", [4.0, -4.0])
def test_afc_walks_a_slope_gait_on_its_real_slope(slope):
    """A slope gait walks the real Slope terrain (gravity vertical, the floor tilted), at its speed
    along x, with no warning; the gravity of the model stays vertical."""
    path = next(e.path for e in gait_library() if e.speed == 0.5 and e.slope_deg == slope)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make("Biped5Walk-v0", gait=str(path), terrain=Slope(slope)).unwrapped
    assert env.model.opt.gravity[0] == 0.0
    speed, _ = _walk({"gait": str(path), "terrain": Slope(slope)}, 4.0)
    assert speed == pytest.approx(0.5, rel=0.1)


def test_a_slope_gait_on_flat_ground_warns():
    path = next(e.path for e in gait_library() if e.slope_deg == 4.0)
    with pytest.warns(UserWarning, match="made for a 4° slope"):
        gym.make("Biped5Walk-v0", gait=str(path))


@pytest.mark.slow
def test_pd_walks_a_library_gait_fast_by_a_shorter_period_that_shrinks_with_kp():
    """PD (eq. 2–4, λ = 30/s) walks the 0.5 m/s gait fast: its steps are nearly the orbit's length
    but shorter in time; with Kp four times larger (λ = 60/s) the error shrinks by more than half
    (the lag of the feedback behind an uncompensated load, docs/gaits.md "Why PD walks fast")."""
    from benchmarks.gaits.experiment import walk_gait

    errors = {}
    for bandwidth in (30.0, 60.0):
        res = walk_gait("pd", {"gait": 0.5}, 6.0, params={"bandwidth": bandwidth})
        assert not res["fell"]
        steady = res["steady_steps"]
        assert abs(steady["length_error"]) < 0.03
        errors[bandwidth] = res["mean_speed_mps"] / 0.5 - 1.0
        if bandwidth == 30.0:
            assert steady["period_error"] < -0.05
    assert errors[30.0] > 0.05
    assert abs(errors[60.0]) < 0.5 * errors[30.0]


def test_the_stop_step_ends_standing_on_both_feet_with_the_centre_of_mass_between_them():
    """The library's stop (no CasADi): its standing pose, put into the floor model (MuJoCo's own
    kinematics), has both feet on the floor and the centre of mass inside them; the stop step
    begins on its gait's constraint surface (α₀, α₁, θ⁺ the 0.5 m/s gait's)."""
    from biped_env.gaits.library import stop_transition

    stop = stop_transition()
    assert stop is not None and stop.speed == 0.5
    gait = library_gait(stop.speed)
    np.testing.assert_allclose(stop.step.alpha[:, :2], gait.alpha[:, :2], atol=1e-12)
    assert stop.step.theta_plus == pytest.approx(gait.theta_plus, abs=1e-12)
    model, index = load_floor_model(ModelConfig(base="floor"))
    data = mujoco.MjData(model)
    data.qpos[:7] = stop.standing.q_start
    data.qpos[1] += index.foot_radius
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    feet = data.site_xpos[index.foot_site_ids]
    np.testing.assert_allclose(feet[:, 2], index.foot_radius, atol=1e-6)  # both on the floor
    com_x = data.subtree_com[1][0]
    rear, front = sorted(feet[:, 0])
    assert front - rear > 0.25
    assert rear + 0.05 < com_x < front - 0.05
    # The standing reference is constant: the same outputs at every phase.
    np.testing.assert_allclose(stop.standing.alpha, stop.standing.alpha[:, :1] * np.ones((1, 6)))


@pytest.mark.slow
def test_computed_torque_stops_to_standing_when_the_command_reaches_zero():
    from controllers import ComputedTorqueController

    env = gym.make("Biped5Walk-v0", speed_command=[(0.0, 0.5), (2.0, 0.0)]).unwrapped
    ctrl = ComputedTorqueController.from_env(env)
    obs, _ = env.reset(seed=0)
    ctrl.reset()
    for _ in range(7000):
        obs, _, terminated, _, info = env.step(ctrl(obs))
        assert not terminated, info["termination_reason"]
    assert obs["speed_command"][0] == 0.0
    np.testing.assert_array_equal(obs["foot_contact"], [1.0, 1.0])
    assert np.abs(env.data.qvel).max() < 1e-2


@pytest.mark.slow
def test_the_stop_optimizer_finds_a_landing_too_slow_to_vault_the_front_foot():
    pytest.importorskip("casadi")
    from biped_env.gaits.transition import StopSettings, optimize_stop

    result = optimize_stop(library_gait(0.5), StopSettings())
    assert result["success"], result["violations"]
    assert result["landing_energy_J"] <= 0.5 * result["vault_energy_J"] + 1e-6
    assert result["stance_m"] >= 0.3 - 1e-6
