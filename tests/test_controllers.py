"""The control laws: PD (eq. 2–4), AFC-CA (eq. 7–10), computed torque (eq. 1), batch and state."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from biped_env.model.dynamics import LinkDynamics
from biped_env.model.params import RABBIT
from biped_env.model.plant import PlantConstants
from biped_env.pinned.env import Biped5AFCEnv
from biped_env.world.references import PAPER_TARGET
from controllers import (
    AFCCAController,
    AFCCAParams,
    ComputedTorqueController,
    ComputedTorqueParams,
    PDController,
    PDParams,
)

OBS_KEYS = ("theta", "theta_dot", "theta_ddot_meas", "current", "theta_ref", "theta_dot_ref",
            "theta_ddot_ref")


@pytest.fixture(scope="module")
def plant() -> PlantConstants:
    env = Biped5AFCEnv()
    return env.plant


def random_obs(rng: np.random.Generator, batch: tuple[int, ...] = ()) -> dict[str, np.ndarray]:
    return {key: rng.normal(0.0, 1.0, batch + (5,)) for key in OBS_KEYS}


def rollout(env: Biped5AFCEnv, ctrl, n_steps: int, seed: int = 0):
    """Run ctrl on env for n_steps; the observations seen and the actions taken."""
    obs, _ = env.reset(seed=seed)
    ctrl.reset()
    seen, actions = [], []
    for _ in range(n_steps):
        action = ctrl(obs)
        seen.append(obs)
        actions.append(action)
        obs, _, terminated, _, _ = env.step(action)
        assert not terminated
    return seen, np.array(actions)


# ------------------------------------------------------------------------------ parameters
def test_default_gains_are_the_papers() -> None:
    p = PDParams()
    assert p.gain_p == pytest.approx(900.0) and p.gain_d == pytest.approx(60.0)  # λ = 30/s, eq. (3)–(4)
    assert AFCCAParams(bandwidth=10.0).gain_p == pytest.approx(100.0)
    assert PDParams(kp=5.0, kd=1.0).gain_p == 5.0


@pytest.mark.parametrize(
    ("cls", "kwargs", "field"),
    [
        (AFCCAParams, {"k_in": -1.0}, "k_in"),
        (AFCCAParams, {"k_in": 0.0}, "k_in"),
        (AFCCAParams, {"k_in": float("nan")}, "k_in"),
        (AFCCAParams, {"filter_tau": 0.0}, "filter_tau"),
        (AFCCAParams, {"k_in": np.ones((2, 2))}, "k_in"),
        (AFCCAParams, {"bandwidth": -3.0}, "bandwidth"),
        (PDParams, {"mode": "sideways"}, "mode"),
        (PDParams, {"kp": -1.0}, "kp"),
        (ComputedTorqueParams, {"mass_scale": 0.0}, "mass_scale"),
        (ComputedTorqueParams, {"mass_scale": [1.0, 2.0]}, "mass_scale"),
    ],
)
def test_invalid_params_name_the_field(cls, kwargs, field) -> None:
    with pytest.raises(ValueError, match=field):
        cls(**kwargs)


def test_params_are_frozen_and_unknown_kwargs_rejected(plant) -> None:
    params = AFCCAParams()
    with pytest.raises(AttributeError):
        params.k_in = 2.0  # type: ignore[misc]
    with pytest.raises(TypeError, match="kin"):
        AFCCAController.from_env(plant, kin=1.0)


def test_missing_or_misshapen_obs_key_is_named(plant) -> None:
    obs = random_obs(np.random.default_rng(0))
    ctrl = AFCCAController.from_env(plant)
    del obs["current"]
    with pytest.raises(KeyError, match="current"):
        ctrl(obs)
    obs = random_obs(np.random.default_rng(0))
    obs["theta_dot"] = np.zeros(4)
    with pytest.raises(ValueError, match="theta_dot"):
        PDController.from_env(plant)(obs)


def test_from_env_accepts_wrapped_env_and_plant(plant) -> None:
    import gymnasium as gym

    env = gym.make("biped_env:Biped5AFC-v0")
    obs, _ = env.reset(seed=0)
    a1 = PDController.from_env(env)(obs)
    a2 = PDController.from_env(plant)(obs)
    assert a1.dtype == np.float64 and a1.shape == (5,)
    np.testing.assert_array_equal(a1, a2)
    env.close()


# ------------------------------------------------------------------------------ PD
def test_pd_laws_match_hand_computation(plant) -> None:
    rng = np.random.default_rng(1)
    obs = random_obs(rng)
    e, e_dot = obs["theta_ref"] - obs["theta"], obs["theta_dot_ref"] - obs["theta_dot"]
    a = obs["theta_ddot_ref"] + 60.0 * e_dot + 900.0 * e  # eq. (2)
    a_t = np.asarray(plant.axis_from_joint).T
    expected_inertia = a_t @ (np.asarray(plant.inertia_diag) * a)
    expected_direct = a_t @ a
    np.testing.assert_allclose(PDController.from_env(plant)(obs), expected_inertia, rtol=1e-13)
    np.testing.assert_allclose(PDController.from_env(plant, mode="direct")(obs), expected_direct, rtol=1e-13)


def test_pd_without_disturbance_settles_to_its_gravity_equilibrium() -> None:
    """PD (no gravity compensation) converges to the static equilibrium diag(H)·Kp·e = G(θ̄ − e)."""
    env = Biped5AFCEnv(disturbance=None)
    ctrl = PDController.from_env(env)
    obs, _ = env.reset(seed=0)
    thetas = []
    for _ in range(2000):
        obs, _, terminated, _, info = env.step(ctrl(obs))
        assert not terminated
        thetas.append(obs["theta"])
    thetas = np.array(thetas)
    assert np.abs(thetas[-500:] - thetas[-1]).max() < 1e-5  # settled: no motion in the last 0.5 s
    assert np.abs(obs["theta_dot"]).max() < 1e-4
    # The equilibrium it settled to: T = G(θ) with T = diag(H)·Kp·(θ̄ − θ), solved by fixed point.
    dyn = LinkDynamics(RABBIT)
    target = np.array(PAPER_TARGET)
    theta = target.copy()
    for _ in range(200):
        theta = target - dyn.gravity(theta) / (env.plant.inertia_diag * 900.0)
    np.testing.assert_allclose(thetas[-1], theta, atol=2e-6)
    assert np.abs(info["tracking_error"]).max() < 0.02  # within 0.02 rad of the setpoint


# ------------------------------------------------------------------------------ AFC-CA
def test_afc_equals_time_delay_control(plant) -> None:
    """Unfiltered AFC-CA = TDC: u_k = u_{k−1} + IN(a_k − θ̈_{k−1}), written independently."""
    env = Biped5AFCEnv()  # the paper's disturbance, exact sensors
    k_in = 0.12  # stable without a filter (the bare loop is stable up to K_in ≈ 0.15)
    ctrl = AFCCAController.from_env(env, k_in=k_in, filter_tau=None)
    seen, actions = rollout(env, ctrl, 600)
    inertia = k_in * np.asarray(plant.inertia_diag)
    a_t = np.asarray(plant.axis_from_joint).T
    torque_prev = np.zeros(5)  # axis torque of the previous sample (0 before the first)
    for k, obs in enumerate(seen):
        a = obs["theta_ddot_ref"] + 60.0 * (obs["theta_dot_ref"] - obs["theta_dot"]) \
            + 900.0 * (obs["theta_ref"] - obs["theta"])
        accel_prev = obs["theta_ddot_meas"]  # θ̈ measured during the previous step
        torque = torque_prev + inertia * (a - accel_prev)  # TDC
        expected = a_t @ torque
        np.testing.assert_allclose(actions[k], expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())
        torque_prev = torque


def test_afc_filter_is_first_order_low_pass_of_estimate(plant) -> None:
    """Q̂_k = Q̂_{k−1} + β(Q'_k − Q̂_{k−1}), β = 1 − exp(−Δt/τ), primed with the first Q'."""
    rng = np.random.default_rng(3)
    tau = 0.004
    ctrl = AFCCAController.from_env(plant, k_in=0.7, filter_tau=tau)
    raw = AFCCAController.from_env(plant, k_in=0.7, filter_tau=None)
    beta = 1.0 - np.exp(-plant.dt / tau)
    q_hat = None
    for _ in range(20):
        obs = random_obs(rng)
        q = raw.estimate(obs)
        q_hat = q if q_hat is None else q_hat + beta * (q - q_hat)
        torque = ctrl.axis_torque(obs)
        np.testing.assert_allclose(ctrl.disturbance_estimate, q_hat, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(torque, ctrl.command_torque - q_hat, rtol=1e-12, atol=1e-10)


def test_afc_measured_torque_uses_per_joint_current(plant) -> None:
    """Q' = IN·θ̈' − A⁻ᵀ(Km·I'): a current pattern that is a pure joint-1 torque maps onto every axis."""
    ctrl = AFCCAController.from_env(plant, k_in=1.0, filter_tau=None)
    obs = {key: np.zeros(5) for key in OBS_KEYS}
    obs["current"] = np.array([10.0, 0.0, 0.0, 0.0, 0.0])  # ankle motor only
    q = ctrl.estimate(obs)
    u = 0.263 * obs["current"]
    expected_axis = np.linalg.solve(np.asarray(plant.axis_from_joint).T, u)  # T = A⁻ᵀu
    np.testing.assert_allclose(q, -expected_axis, rtol=1e-14)
    np.testing.assert_allclose(np.asarray(plant.axis_from_joint).T @ expected_axis, u, atol=1e-14)


def toy_plant(inertia: float = 2.0, dt: float = 0.001) -> PlantConstants:
    """A single axis: I·θ̈ = T + d, one motor, A = 1."""
    one = np.eye(1)
    return PlantConstants(
        dt=dt, axis_names=("x",), joint_names=("j",), axis_from_joint=one, joint_from_axis_torque=one,
        actuated_joints=(0,), inertia_diag=np.array([inertia]), motor_constant=np.array([0.263]),
        torque_limit=np.array([1e4]), params=RABBIT, gravity=9.81,
    )


def simulate_toy(ctrl, disturbance: float, n_steps: int, inertia: float = 2.0, dt: float = 0.001):
    """Semi-implicit Euler; the controller sees θ̈ and current of the previous sample (as in the env)."""
    theta = theta_dot = accel_prev = current_prev = 0.0
    ctrl.reset()
    log = []
    for _ in range(n_steps):
        obs = {"theta": np.array([theta]), "theta_dot": np.array([theta_dot]),
               "theta_ddot_meas": np.array([accel_prev]), "current": np.array([current_prev]),
               "theta_ref": np.zeros(1), "theta_dot_ref": np.zeros(1), "theta_ddot_ref": np.zeros(1)}
        torque = float(ctrl(obs)[0])
        a = -60.0 * theta_dot - 900.0 * theta
        accel = (torque + disturbance) / inertia
        theta_dot += dt * accel
        theta += dt * theta_dot
        accel_prev, current_prev = accel, torque / 0.263
        log.append((theta, accel, a, getattr(ctrl, "disturbance_estimate", None)))
    return log


@pytest.mark.parametrize("k_in", [1.0, 0.8, 1.3])
def test_afc_cancels_constant_disturbance_on_toy_plant(k_in: float) -> None:
    d = 50.0  # N·m
    plant = toy_plant()
    ctrl = AFCCAController.from_env(plant, k_in=k_in, filter_tau=None)
    log = simulate_toy(ctrl, d, 400)
    # Within a few samples the plant follows the commanded acceleration: θ̈ = a despite d
    # (the estimate's error shrinks by |1 − K_in| per sample).
    for _, accel, a, _ in log[8:]:
        assert abs(accel - a) < 1e-3 * d / 2.0
    # K_in = 1: the estimate is exact after one sample, Q' = d.
    if k_in == 1.0:
        assert log[1][3][0] == pytest.approx(d, rel=1e-12)
    # The angle is not pushed away (PD alone would sit at d/(I·Kp) = 0.028 rad).
    assert max(abs(theta) for theta, *_ in log) < 1e-3  # transient of the first, uncompensated samples
    assert abs(log[-1][0]) < 1e-6
    pd_log = simulate_toy(PDController.from_env(plant), d, 400)
    assert pd_log[-1][0] == pytest.approx(d / (2.0 * 900.0), rel=0.02)


def test_afc_with_filter_converges_on_toy_plant() -> None:
    d, tau = 50.0, 0.002
    ctrl = AFCCAController.from_env(toy_plant(), k_in=1.0, filter_tau=tau)
    log = simulate_toy(ctrl, d, 200)
    # K_in = 1: Q' = d exactly, so Q̂ = d (1 − (1 − β)^k): 99 % after ≈ 10 samples at τ = 2 Δt.
    assert abs(log[12][3][0] - d) < 0.01 * d
    assert abs(log[-1][0]) < 1e-4


# ------------------------------------------------------------------------------ computed torque
def test_computed_torque_is_inverse_dynamics(plant) -> None:
    rng = np.random.default_rng(5)
    obs = random_obs(rng)
    for scale in (1.0, 0.5):
        ctrl = ComputedTorqueController.from_env(plant, mass_scale=scale)
        a = obs["theta_ddot_ref"] + 60.0 * (obs["theta_dot_ref"] - obs["theta_dot"]) \
            + 900.0 * (obs["theta_ref"] - obs["theta"])
        dyn = LinkDynamics(RABBIT.scaled(scale))
        torque = dyn.inverse_dynamics(obs["theta"], obs["theta_dot"], a)
        expected = np.asarray(plant.axis_from_joint).T @ torque
        np.testing.assert_allclose(ctrl(obs), expected, rtol=1e-12)


def test_computed_torque_exact_model_gives_linear_error_dynamics() -> None:
    """No disturbance, exact model: e(t) = e0(1 + λt)e^(−λt), so the mean |e| over 2 s ≈ e0/λ."""
    env = Biped5AFCEnv(disturbance=None)
    ctrl = ComputedTorqueController.from_env(env)
    obs, info = env.reset(seed=0)
    errs = [info["tracking_error"]]
    for _ in range(2000):
        obs, _, _, _, info = env.step(ctrl(obs))
        errs.append(info["tracking_error"])
    errs = np.array(errs)
    t = np.arange(2001) * 1e-3
    e0 = np.array(PAPER_TARGET)
    predicted = e0 * ((1 + 30.0 * t) * np.exp(-30.0 * t))[:, None]
    np.testing.assert_allclose(errs, predicted, atol=0.01 * e0.max())


# ------------------------------------------------------------------------------ batch, copies
@pytest.mark.parametrize("kind", ["pd", "pd_direct", "afc", "ct"])
def test_batched_equals_single(plant, kind) -> None:
    n = 4
    rng = np.random.default_rng(7)
    bandwidth = np.array([20.0, 25.0, 30.0, 35.0])
    if kind == "afc":
        k_in = np.array([0.3, 0.8, 1.0, 2.5])
        tau = np.array([0.002, 0.005, 0.01, 0.02])
        batch = AFCCAController.from_env(plant, k_in=k_in, filter_tau=tau, bandwidth=bandwidth)
        singles = [AFCCAController.from_env(plant, k_in=k_in[i], filter_tau=tau[i], bandwidth=bandwidth[i])
                   for i in range(n)]
    elif kind == "ct":
        batch = ComputedTorqueController.from_env(plant, bandwidth=bandwidth, mass_scale=0.8)
        singles = [ComputedTorqueController.from_env(plant, bandwidth=b, mass_scale=0.8) for b in bandwidth]
    else:
        mode = "direct" if kind == "pd_direct" else "inertia"
        batch = PDController.from_env(plant, bandwidth=bandwidth, mode=mode)
        singles = [PDController.from_env(plant, bandwidth=b, mode=mode) for b in bandwidth]
    for _ in range(5):  # several steps: the AFC filter state must evolve the same way
        obs = random_obs(rng, (n,))
        actions = batch(obs)
        assert actions.shape == (n, 5) and actions.dtype == np.float64
        for i in range(n):
            single = singles[i]({key: value[i] for key, value in obs.items()})
            np.testing.assert_allclose(actions[i], single, rtol=1e-12, atol=1e-12)


def test_batched_partial_reset(plant) -> None:
    rng = np.random.default_rng(8)
    batch = AFCCAController.from_env(plant, k_in=np.array([0.5, 1.0]))
    fresh = AFCCAController.from_env(plant, k_in=1.0)
    for _ in range(3):
        batch(random_obs(rng, (2,)))
    batch.reset(mask=np.array([False, True]))
    obs = random_obs(rng, (2,))
    np.testing.assert_allclose(batch(obs)[1], fresh({k: v[1] for k, v in obs.items()}), rtol=1e-12)


def test_deepcopy_and_pickle_keep_state(plant) -> None:
    rng = np.random.default_rng(9)
    ctrl = AFCCAController.from_env(plant, k_in=0.9)
    for _ in range(5):
        ctrl(random_obs(rng))
    clones = [copy.deepcopy(ctrl), pickle.loads(pickle.dumps(ctrl))]
    obs = random_obs(rng)
    expected = ctrl(obs)
    for clone in clones:
        np.testing.assert_array_equal(clone(obs), expected)
    # the clones do not share state with the original
    clones[0](random_obs(rng))
    obs2 = random_obs(rng)
    np.testing.assert_array_equal(ctrl(obs2), clones[1](obs2))


def test_two_controllers_two_envs_do_not_interfere() -> None:
    env1, env2 = Biped5AFCEnv(), Biped5AFCEnv()
    c1, c2 = AFCCAController.from_env(env1), AFCCAController.from_env(env2)
    _, alone = rollout(Biped5AFCEnv(), AFCCAController.from_env(env1), 100)
    o1, _ = env1.reset(seed=0)
    o2, _ = env2.reset(seed=0)
    acts = []
    for _ in range(100):
        a1 = c1(o1)
        acts.append(a1)
        o1, *_ = env1.step(a1)
        o2, *_ = env2.step(c2(o2) * 0.5)  # a different trajectory in between
    np.testing.assert_array_equal(np.array(acts), alone)


@pytest.mark.parametrize("cls", [PDController, AFCCAController, ComputedTorqueController])
def test_passive_ankle_gives_four_actions(cls) -> None:
    env = Biped5AFCEnv(actuated_ankle=False, disturbance=None)
    ctrl = cls.from_env(env)
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        action = ctrl(obs)
        assert action.shape == (4,) and np.isfinite(action).all()
        obs, _, terminated, _, _ = env.step(action)
        assert not terminated
