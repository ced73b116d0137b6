"""The comparators: sliding mode, disturbance observer, linear ADRC and time-delay control."""

from __future__ import annotations

import copy
import json
import pickle
from pathlib import Path

import numpy as np
import pytest

from benchmarks.tuning import experiment as tuning
from biped_env import metrics
from biped_env.experiments import Scenario, job, run_jobs
from biped_env.model.plant import PlantConstants
from biped_env.pinned.env import Biped5AFCEnv
from biped_env.world.references import PAPER_TARGET
from controllers import (
    REGISTRY,
    ADRCController,
    AFCCAController,
    DOBController,
    PDController,
    SlidingModeController,
    TimeDelayController,
    adrc,
    dob,
    smc,
    tdc,
)

ROOT = Path(__file__).resolve().parents[1]
OBS_KEYS = ("theta", "theta_dot", "theta_ddot_meas", "current", "theta_ref", "theta_dot_ref",
            "theta_ddot_ref")
NEW = {"smc": SlidingModeController, "dob": DOBController, "adrc": ADRCController, "tdc": TimeDelayController}


@pytest.fixture(scope="module")
def plant() -> PlantConstants:
    return Biped5AFCEnv().plant


def random_obs(rng: np.random.Generator, batch: tuple[int, ...] = ()) -> dict[str, np.ndarray]:
    return {key: rng.normal(0.0, 1.0, batch + (5,)) for key in OBS_KEYS}


def rollout(env, ctrl, n_steps: int, view=lambda obs: obs):
    """Run ctrl on env; true angles θ (T+1, 5), joint torques (T, 5), actions (T, n)."""
    obs, info = env.reset(seed=0)
    ctrl.reset()
    thetas, torques, actions = [obs["theta_ref"] - info["tracking_error"]], [], []
    for _ in range(n_steps):
        action = ctrl(view(obs))
        obs, _, terminated, _, info = env.step(action)
        assert not terminated
        actions.append(action)
        thetas.append(obs["theta_ref"] - info["tracking_error"])
        torques.append(info["joint_torque"])
    return np.array(thetas), np.array(torques), np.array(actions)


# ------------------------------------------------------------------------ the paper's pulses
@pytest.fixture(scope="module")
def paper_runs() -> dict[str, dict]:
    """Every controller at its defaults, the paper's scenario with and without the pulses."""
    kinds = ["pd", "afc", *NEW]
    scenarios = (Scenario(), Scenario(name="none", disturbance="none"))
    jobs = [job(kind, scen, 0, True) for scen in scenarios for kind in kinds]
    results = run_jobs(jobs, progress=False)
    n = len(kinds)
    return {kind: {"dist": results[i], "nodist": results[n + i]} for i, kind in enumerate(kinds)}


def _die(runs: dict) -> float:
    return metrics.disturbance_induced_error(runs["dist"]["trajectory"]["theta"],
                                             runs["nodist"]["trajectory"]["theta"])


@pytest.mark.parametrize("kind", list(NEW))
def test_rejects_the_papers_pulses_better_than_pd(paper_runs, kind) -> None:
    runs = paper_runs[kind]
    assert runs["dist"]["status"] == "stable" and runs["nodist"]["status"] == "stable"
    pd_die = _die(paper_runs["pd"])
    assert _die(runs) < 0.5 * pd_die  # the pulses move the links less than half as much as under PD
    assert runs["dist"]["ate"] < paper_runs["pd"]["dist"]["ate"]
    # physically meaningful: the pulse is rejected, not just the step transient shortened
    assert runs["dist"]["max_error_after_t0"] < paper_runs["pd"]["dist"]["max_error_after_t0"]


def test_registry_names_the_comparators() -> None:
    for kind, cls in NEW.items():
        assert REGISTRY[kind] is cls


# ------------------------------------------------------------------------ batch = N singles
def _batch_and_singles(plant, kind: str):
    if kind == "smc":
        k, phi = np.array([0.0, 50.0, 130.0, 400.0]), np.array([0.1, 0.4, 1.0, 3.0])
        return (SlidingModeController.from_env(plant, switching_gain=k, boundary_layer=phi),
                [SlidingModeController.from_env(plant, switching_gain=k[i], boundary_layer=phi[i])
                 for i in range(4)])
    if kind == "dob":
        g, s = np.array([20.0, 50.0, 76.0, 200.0]), np.array([0.8, 1.0, 1.2, 1.0])
        return (DOBController.from_env(plant, cutoff=g, inertia_scale=s),
                [DOBController.from_env(plant, cutoff=g[i], inertia_scale=s[i]) for i in range(4)])
    if kind == "adrc":
        w, b = np.array([100.0, 400.0, 795.0, 1500.0]), np.array([30.0, 25.0, 30.0, 40.0])
        return (ADRCController.from_env(plant, observer_bandwidth=w, bandwidth=b),
                [ADRCController.from_env(plant, observer_bandwidth=w[i], bandwidth=b[i]) for i in range(4)])
    k_in = np.array([0.05, 0.1, 0.12, 0.3])
    return (TimeDelayController.from_env(plant, k_in=k_in),
            [TimeDelayController.from_env(plant, k_in=k) for k in k_in])


@pytest.mark.parametrize("kind", list(NEW))
def test_batched_equals_single(plant, kind) -> None:
    rng = np.random.default_rng(11)
    batch, singles = _batch_and_singles(plant, kind)
    for _ in range(6):  # several steps: the observers' states must evolve the same way
        obs = random_obs(rng, (4,))
        actions = batch(obs)
        assert actions.shape == (4, 5) and actions.dtype == np.float64
        for i, single in enumerate(singles):
            expected = single({key: value[i] for key, value in obs.items()})
            np.testing.assert_allclose(actions[i], expected, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("kind", ["dob", "adrc"])
def test_batched_partial_reset(plant, kind) -> None:
    rng = np.random.default_rng(12)
    cls = NEW[kind]
    batch, fresh = cls.from_env(plant), cls.from_env(plant)
    for _ in range(4):
        batch(random_obs(rng, (3,)))
    batch.reset(mask=np.array([False, True, False]))
    obs = random_obs(rng, (3,))
    out = batch(obs)
    np.testing.assert_allclose(out[1], fresh({k: v[1] for k, v in obs.items()}), rtol=1e-12, atol=1e-9)
    untouched = cls.from_env(plant)  # the others keep their state: they differ from a fresh start
    assert not np.allclose(out[0], untouched({k: v[0] for k, v in obs.items()}))


@pytest.mark.parametrize("kind", ["dob", "adrc"])
def test_deepcopy_and_pickle_keep_state(plant, kind) -> None:
    rng = np.random.default_rng(13)
    ctrl = NEW[kind].from_env(plant)
    for _ in range(5):
        ctrl(random_obs(rng))
    clones = [copy.deepcopy(ctrl), pickle.loads(pickle.dumps(ctrl))]
    obs = random_obs(rng)
    expected = ctrl(obs)
    for clone in clones:
        np.testing.assert_array_equal(clone(obs), expected)


@pytest.mark.parametrize("kind", list(NEW))
def test_passive_ankle_gives_four_actions(kind) -> None:
    env = Biped5AFCEnv(actuated_ankle=False, disturbance=None)
    ctrl = NEW[kind].from_env(env)
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        action = ctrl(obs)
        assert action.shape == (4,) and np.isfinite(action).all()
        obs, _, terminated, _, _ = env.step(action)
        assert not terminated


# ------------------------------------------------------------------------ bad parameters
@pytest.mark.parametrize("cls, kwargs, field", [
    (SlidingModeController, {"switching_gain": -1.0}, "switching_gain"),
    (SlidingModeController, {"switching_gain": float("nan")}, "switching_gain"),
    (SlidingModeController, {"boundary_layer": 0.0}, "boundary_layer"),
    (SlidingModeController, {"boundary_layer": [[1.0]]}, "boundary_layer"),
    (SlidingModeController, {"surface_slope": -3.0}, "surface_slope"),
    (DOBController, {"cutoff": 0.0}, "cutoff"),
    (DOBController, {"cutoff": "fast"}, "cutoff"),
    (DOBController, {"inertia_scale": -1.0}, "inertia_scale"),
    (ADRCController, {"observer_bandwidth": -5.0}, "observer_bandwidth"),
    (ADRCController, {"observer_bandwidth": float("inf")}, "observer_bandwidth"),
    (ADRCController, {"inertia_scale": 0.0}, "inertia_scale"),
    (ADRCController, {"bandwidth": 0.0}, "bandwidth"),
    (TimeDelayController, {"k_in": 0.0}, "k_in"),
    (TimeDelayController, {"filter_tau": 0.02}, "filter_tau"),
])
def test_invalid_params_name_the_field(plant, cls, kwargs, field) -> None:
    with pytest.raises(ValueError, match=field):
        cls.from_env(plant, **kwargs)


@pytest.mark.parametrize("cls", list(NEW.values()))
def test_unknown_params_rejected(plant, cls) -> None:
    with pytest.raises(TypeError, match="unrecognized"):
        cls.from_env(plant, not_a_gain=1.0)


# ------------------------------------------------------------------------ sliding mode
def test_smc_without_switching_is_pd(plant) -> None:
    rng = np.random.default_rng(14)
    obs = random_obs(rng, (3,))
    np.testing.assert_allclose(SlidingModeController.from_env(plant, switching_gain=0.0)(obs),
                               PDController.from_env(plant)(obs), rtol=1e-13, atol=1e-12)


def test_smc_law_matches_hand_computation(plant) -> None:
    rng = np.random.default_rng(15)
    obs = random_obs(rng)
    k, phi, lam = 130.0, 0.4, 30.0
    e, e_dot = obs["theta_ref"] - obs["theta"], obs["theta_dot_ref"] - obs["theta_dot"]
    s = e_dot + lam * e
    a = obs["theta_ddot_ref"] + 2 * lam * e_dot + lam**2 * e
    torque = plant.inertia_diag * a + k * np.clip(s / phi, -1, 1)
    ctrl = SlidingModeController.from_env(plant, switching_gain=k, boundary_layer=phi)
    np.testing.assert_allclose(ctrl(obs), plant.action_from_axis_torque(torque), rtol=1e-12)
    np.testing.assert_allclose(ctrl.sliding_variable, s)


def test_smc_boundary_layer_does_not_chatter_and_sign_law_does() -> None:
    """At 1 kHz the default boundary layer gives a smooth torque; a layer 40× thinner (nearly
    the discontinuous sgn(s)) makes the torque reverse at most samples."""
    env = Biped5AFCEnv()
    _, smooth, _ = rollout(env, SlidingModeController.from_env(env), 2000)
    _, chatter, _ = rollout(env, SlidingModeController.from_env(env, boundary_layer=0.01), 2000)
    assert tuning.torque_reversals(smooth, env.dt) < tuning.CHATTER_LIMIT
    assert tuning.torque_reversals(chatter, env.dt) > 5 * tuning.CHATTER_LIMIT
    # the high-frequency content: mean |Δ²τ| is an order of magnitude smaller inside the layer
    assert np.abs(np.diff(smooth, 2, axis=0)).mean() < 0.1 * np.abs(np.diff(chatter, 2, axis=0)).mean()


def test_smc_gain_exceeds_the_measured_disturbance_bound() -> None:
    """The gain condition K > sup|Q| (regulation phase), with the bound re-measured here."""
    bound = tuning.disturbance_bound()
    assert smc.DEFAULT_SWITCHING_GAIN > bound["bound"]
    assert bound["switching_gain"] == smc.DEFAULT_SWITCHING_GAIN
    # the pulses are part of Q: the bound exceeds their 50 N·m on the heavily loaded axes
    assert bound["bound"] > 50.0


# ------------------------------------------------------------------------ disturbance observer
def test_dob_equals_afc_with_ideal_sensors() -> None:
    """Both estimate Q from IN·θ̈ − T through the same first-order filter: with ideal sensors
    (finite-differenced encoder rates = accelerometer θ̈, command = measured current) the two
    give the same torques to rounding."""
    env = Biped5AFCEnv()
    tau = 0.02
    _, _, afc_actions = rollout(env, AFCCAController.from_env(env, k_in=1.0, filter_tau=tau), 1200)
    _, _, dob_actions = rollout(env, DOBController.from_env(env, cutoff=1.0 / tau), 1200)
    np.testing.assert_allclose(dob_actions, afc_actions, rtol=1e-9, atol=1e-7)


def test_dob_differs_from_afc_where_its_inputs_do() -> None:
    """Under a current limit the DOB trusts its (clipped-away) command, AFC-CA measures the
    current: the DOB's estimate winds up and its error grows; measured here."""
    env = Biped5AFCEnv(current_limit=5000.0)  # 1315 N·m: clips the step transient
    tau = 0.02
    theta_afc, _, afc_actions = rollout(env, AFCCAController.from_env(env, k_in=1.0, filter_tau=tau), 2000)
    theta_dob, _, dob_actions = rollout(env, DOBController.from_env(env, cutoff=1.0 / tau), 2000)
    assert np.abs(dob_actions - afc_actions).max() > 100.0  # N·m
    target = np.asarray(PAPER_TARGET)
    ate_afc, ate_dob = metrics.ate(target - theta_afc[1:]), metrics.ate(target - theta_dob[1:])
    assert ate_dob > 1.03 * ate_afc  # benchmarks/tuning/experiment.py: 0.0113 against 0.0106 rad


def test_dob_reads_encoders_only(plant) -> None:
    rng = np.random.default_rng(16)
    a, b = DOBController.from_env(plant), DOBController.from_env(plant)
    for _ in range(5):
        obs = random_obs(rng)
        garbage = {**obs, "theta_ddot_meas": rng.normal(0, 1e6, 5), "current": rng.normal(0, 1e6, 5)}
        np.testing.assert_array_equal(a(obs), b(garbage))


def test_dob_cancels_a_constant_disturbance_on_a_toy_plant() -> None:
    """One axis of inertia J = J_n: J θ̈ = T + Q with Q = 20 N·m; the estimate converges to Q."""
    plant = Biped5AFCEnv().plant
    ctrl = DOBController.from_env(plant, cutoff=50.0)
    j = np.asarray(plant.inertia_diag)
    q_true = np.full(5, 20.0)
    theta, rate = np.zeros(5), np.zeros(5)
    dt = plant.dt
    zeros = np.zeros(5)
    for _ in range(600):
        obs = {"theta": theta, "theta_dot": rate, "theta_ref": zeros, "theta_dot_ref": zeros,
               "theta_ddot_ref": zeros}
        torque = plant.axis_torque_from_joint(ctrl(obs))
        acc = (torque + q_true) / j
        rate = rate + dt * acc
        theta = theta + dt * rate
    np.testing.assert_allclose(ctrl.disturbance_estimate, q_true, rtol=1e-3)
    assert np.abs(theta).max() < 1e-3


# ------------------------------------------------------------------------ ADRC
def test_adrc_eso_poles_sit_at_exp_minus_omega_dt() -> None:
    dt, w = 1e-3, 600.0
    l1, l2, l3 = adrc.eso_gains(w, dt)
    phi = np.array([[1, dt, dt * dt / 2], [0, 1, dt], [0, 0, 1]])
    closed = (np.eye(3) - np.outer([l1, l2, l3], [1, 0, 0])) @ phi
    poly = np.poly(closed)  # characteristic polynomial = (z − β)³
    np.testing.assert_allclose(poly, np.poly([np.exp(-w * dt)] * 3), atol=1e-12)


@pytest.mark.parametrize("view", ["encoders_only", "garbage"])
def test_adrc_works_from_encoders_alone(view) -> None:
    """Same torques with the rate, acceleration and current keys absent or garbage."""
    env = Biped5AFCEnv()
    rng = np.random.default_rng(17)
    keep = ("theta", "theta_ref", "theta_dot_ref", "theta_ddot_ref")

    def strip(obs):
        if view == "encoders_only":
            return {k: obs[k] for k in keep}
        return {**obs, **{k: rng.normal(0, 1e6, np.shape(obs[k])) for k in obs if k not in keep}}

    theta_full, _, full = rollout(env, ADRCController.from_env(env), 800)
    theta_enc, _, enc = rollout(env, ADRCController.from_env(env), 800, view=strip)
    np.testing.assert_array_equal(enc, full)
    np.testing.assert_array_equal(theta_enc, theta_full)


def test_adrc_estimates_the_total_disturbance_on_a_toy_plant() -> None:
    """Decoupled double integrators θ̈ = f + b₀T with f = −3 rad/s²: z₃ → f, the angle → θ̄ = 0."""
    plant = Biped5AFCEnv().plant
    ctrl = ADRCController.from_env(plant, observer_bandwidth=300.0)
    b0 = 1.0 / np.asarray(plant.inertia_diag)
    f = np.full(5, -3.0)
    theta, rate, zeros = np.full(5, 0.05), np.zeros(5), np.zeros(5)
    dt = plant.dt
    for _ in range(1500):
        obs = {"theta": theta, "theta_ref": zeros, "theta_dot_ref": zeros, "theta_ddot_ref": zeros}
        torque = plant.axis_torque_from_joint(ctrl(obs))
        acc = f + b0 * torque
        theta = theta + dt * rate + 0.5 * dt * dt * acc  # exact ZOH for constant acceleration
        rate = rate + dt * acc
    np.testing.assert_allclose(ctrl.state[2], f, rtol=1e-3)
    assert np.abs(theta).max() < 1e-4


# ------------------------------------------------------------------------ time-delay control
def test_tdc_is_afc_without_the_filter(plant) -> None:
    assert issubclass(TimeDelayController, AFCCAController)
    rng = np.random.default_rng(18)
    a = TimeDelayController.from_env(plant, k_in=0.12)
    b = AFCCAController.from_env(plant, k_in=0.12, filter_tau=None)
    for _ in range(5):
        obs = random_obs(rng, (2,))
        np.testing.assert_array_equal(a(obs), b(obs))


# ------------------------------------------------------------------------ the tuning procedure
def test_defaults_are_the_tuning_files_choices() -> None:
    data = json.loads((ROOT / "docs" / "results" / "tuning.json").read_text())
    ctrl = data["controllers"]
    assert not data["quick"]
    assert smc.DEFAULT_BOUNDARY_LAYER == pytest.approx(ctrl["smc"]["chosen"], rel=1e-3)
    assert smc.DEFAULT_SWITCHING_GAIN == ctrl["smc"]["fixed"]["switching_gain"]
    assert ctrl["smc"]["disturbance_bound"]["bound"] < smc.DEFAULT_SWITCHING_GAIN
    assert dob.DEFAULT_CUTOFF == pytest.approx(ctrl["dob"]["chosen"], rel=1e-3)
    assert adrc.DEFAULT_OBSERVER_BANDWIDTH == pytest.approx(ctrl["adrc"]["chosen"], rel=1e-3)
    assert tdc.DEFAULT_TDC_K_IN == pytest.approx(ctrl["tdc"]["chosen"], rel=1e-3)
    for entry in ctrl.values():  # the choice is the best admissible row of the file
        assert entry["chosen"] == tuning.choose(entry["rows"])[entry["parameter"]]


def test_torque_reversals_counts_direction_changes() -> None:
    t = np.arange(2000) * 1e-3
    smooth = np.sin(2 * np.pi * 5.0 * t)[:, None] * np.ones(5)  # 5 Hz: 10 extrema per second
    assert tuning.torque_reversals(smooth, 1e-3) == pytest.approx(10.0, abs=0.6)
    alternating = np.where(np.arange(2000) % 2 == 0, 1.0, -1.0)[:, None] * np.ones(5)
    assert tuning.torque_reversals(alternating, 1e-3) > 990.0


def test_choose_takes_the_best_admissible_row() -> None:
    def row(value, ates, reversals=(5, 5, 5), status="stable"):
        return {"v": value, "robots": {k: {"status": status, "ate": a, "reversals": r}
                                       for k, a, r in zip(("1", "0.8", "1.2"), ates, reversals, strict=True)}}

    rows = [row(1, (0.02, 0.02, 0.02)), row(2, (0.01, 0.01, 0.01)),
            row(3, (0.005, 0.01, 0.01), reversals=(5, 500, 5)),  # chatters on the light robot
            row(4, (0.001, 0.01, 0.01), status="limit_cycle")]
    assert tuning.choose(rows)["v"] == 2
    assert tuning.choose(rows[2:]) is None


def test_tune_rejects_a_cutoff_that_limit_cycles() -> None:
    out = tuning.tune("dob", [30.0, 300.0], {}, 0, progress=False)
    assert [r["admissible"] for r in out["rows"]] == [True, False]
    assert out["chosen"] == 30.0


# ------------------------------------------------------------------------ walking
@pytest.mark.parametrize("kind", list(NEW))
def test_comparators_walk_ten_seconds(kind) -> None:
    """Biped5Walk-v0 (floor, geared motors, point feet) for its whole 10 s episode at the
    comparators' defaults: no fall, the gait's speed to 10 %, the motors within their limits."""
    import gymnasium as gym

    import biped_env  # noqa: F401  (registers Biped5Walk-v0)
    from biped_env.world.gait import load_gait

    env = gym.make("Biped5Walk-v0")
    ctrl = NEW[kind].from_env(env)
    obs, _ = env.reset(seed=0)
    ctrl.reset()
    limit = np.asarray(env.unwrapped.plant.torque_limit)
    steps, info = 0, {}
    for _ in range(10_000):
        obs, _, terminated, truncated, info = env.step(ctrl(obs))
        steps += 1
        assert np.all(np.abs(info["joint_torque"]) <= limit + 1e-9)
        if terminated or truncated:
            break
    assert steps == 10_000 and not info["unstable"], info.get("termination_reason")
    speed = env.unwrapped.data.qpos[0] / info["time"]
    assert abs(speed - load_gait().speed) <= 0.10 * load_gait().speed
    assert info["step_count"] >= 20
