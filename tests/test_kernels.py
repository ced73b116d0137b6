"""The compiled loops (biped_env.sim.kernels, controllers.kernels) against numpy transcriptions of the
same formulas: bit-identical results, on random inputs that reach every branch."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from biped_env.model.foot import DEFAULT_FOOT
from biped_env.pinned.env import Biped5AFCEnv
from biped_env.sim import kernels
from biped_env.sim.foot_reaction import ground_reaction
from controllers import AFCCAController, PDController, TimeDelayController
from tests import laws as laws_numpy

OBS_KEYS = ("theta", "theta_dot", "theta_ddot_meas", "current", "theta_ref", "theta_dot_ref",
            "theta_ddot_ref")


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal bits (NaN-free arrays): values equal and the signs of zeros too."""
    return a.shape == b.shape and np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))


@pytest.fixture(scope="module", params=[True, False], ids=["ankle-actuated", "ankle-passive"])
def plant(request):
    return Biped5AFCEnv(actuated_ankle=request.param).plant


# ----------------------------------------------------------------------------- env kernels
def test_scan_and_clip_actions_match_numpy():
    rng = np.random.default_rng(0)
    limit = np.array([50.0, 80.0, 80.0, 120.0, 150.0])
    for scale in (10.0, 100.0, 400.0):
        a = rng.normal(0.0, scale, (16, 5))
        verdict = kernels.scan_actions(a, float(limit.min()))
        within = np.abs(a).max() <= limit.min()
        assert verdict == (kernels.ACTIONS_WITHIN if within else kernels.ACTIONS_BEYOND)
        u, clipped = np.empty_like(a), np.empty(16, dtype=bool)
        kernels.clip_actions(a, limit, u, clipped)
        expected = np.maximum(np.minimum(a, limit), -limit)
        assert _same(u, expected)
        assert np.array_equal(clipped, (expected != a).any(axis=1))
    for bad in (np.nan, np.inf, -np.inf):
        a = rng.normal(0.0, 1.0, (4, 5))
        a[2, 3] = bad
        assert kernels.scan_actions(a, 10.0) == kernels.ACTIONS_NONFINITE


@pytest.mark.parametrize("pushed", [False, True])
@pytest.mark.parametrize("foot", [False, True])
def test_the_fused_step_is_the_separate_passes(foot, pushed):
    """measured_step = measure_rows, then link_acceleration on the readings, then the tracking
    error θ̄ − θ (numpy's subtraction), then (with a wrench) foot_reaction: every output bit for
    bit, including feet that lift, tip or slip. (The reward is the task's: tests/test_reward.py.)"""
    rng = np.random.default_rng(6)
    n = 16
    qv, sensors = rng.normal(0.0, 0.5, (n, 2, 5)), rng.normal(0.0, 3.0, (n, 35))
    qv[3] = 2.0  # θ far beyond the limit
    km, inv_spacing = rng.uniform(0.1, 1.0, 5), rng.uniform(5.0, 20.0, 5)
    ref = rng.normal(0.0, 1.0, (n, 5))
    foot_constants = kernels.foot_constants(DEFAULT_FOOT)
    wrench = np.column_stack([rng.normal(0.0, 40.0, (n, 2)), rng.normal(300.0, 300.0, n),
                              rng.normal(0.0, 20.0, (n, 3)), np.cos(q := rng.normal(0, 0.3, n)),
                              np.zeros(n), -np.sin(q)]) if foot else np.zeros((0, 9))
    dist, ankle_row = rng.normal(0.0, 30.0, (n, 5)), np.ones(5)
    push = rng.normal(0.0, 50.0, (n, 3)) if pushed else np.zeros((0, 3))
    outputs = []
    for fused in (True, False):
        pair, readings, torque = np.zeros((n, 2, 5)), np.zeros((n, 35)), np.zeros((n, 5))
        ddot, err, extent = np.zeros((n, 5)), np.zeros((n, 5)), np.zeros(n)
        force, cop, flags = np.zeros((n, 2)), np.zeros(n), np.zeros((2, n), dtype=bool)
        if fused:
            kernels.measured_step(qv, sensors, km, pair, readings, torque, inv_spacing, ddot, ref, pair[:, 0],
                                  err, extent, wrench, dist, ankle_row, push, foot_constants, force, cop,
                                  flags)
        else:
            rows = np.arange(n, dtype=np.int64)
            kernels.measure_rows(rows, qv, sensors, km, pair, readings, torque)
            kernels.link_acceleration(rows, readings[:, :30], inv_spacing, ddot)
            np.subtract(ref, pair[:, 0], out=err)
            np.maximum.reduce(np.abs(pair[:, 0]), axis=1, out=extent)
            if foot:
                f = DEFAULT_FOOT
                kernels.foot_reaction(wrench, dist, ankle_row, push, f.ankle_height, f.friction, f.heel,
                                      f.toe, force, cop, flags[0], flags[1])
        outputs.append((pair, readings, torque, ddot, err, extent, force, cop, flags))
    for got, want in zip(outputs[0], outputs[1], strict=True):
        assert got.tobytes() == want.tobytes()
    if foot:  # (the draws reach both outcomes of each check)
        assert 0 < outputs[0][-1].sum() < 2 * n


def test_the_single_envs_measurement_is_the_running_sums(monkeypatch):
    """measure_split = np.add.accumulate of q and q̇ and a copy of the readings, bit for bit;
    the single env (read from MjData) measures through it on every step."""
    rng = np.random.default_rng(8)
    q, v, sensors = rng.normal(0.0, 1.0, (3, 5)), rng.normal(0.0, 5.0, (3, 5)), rng.normal(0.0, 9.0, (3, 35))
    theta, theta_dot, readings = np.empty((3, 5)), np.empty((3, 5)), np.empty((3, 35))
    kernels.measure_split(q, v, sensors, theta, theta_dot, readings)
    assert theta.tobytes() == np.add.accumulate(q, axis=1).tobytes()
    assert theta_dot.tobytes() == np.add.accumulate(v, axis=1).tobytes()
    assert readings.tobytes() == sensors.tobytes()
    calls = []
    split = kernels.measure_split
    monkeypatch.setattr(kernels, "measure_split", lambda *a: calls.append(1) or split(*a))
    env = Biped5AFCEnv()
    obs, _ = env.reset(seed=0)
    ctrl = AFCCAController.from_env(env)
    for _ in range(10):
        obs, *_ = env.step(ctrl(obs))
    assert len(calls) == 11  # (the reset's measurement too)


@pytest.mark.parametrize("encoders", [True, False])
def test_the_general_measurement_is_the_numpy_derivation(encoders):
    """measure_any (a passive joint, sensors apart, the single env's other cases) = the numpy
    measurement it replaced: np.add.accumulate of q and q̇, the readings copied, the currents into
    the actuated columns and τ = Km·I (eq. 9) there, bit for bit; the others left as they were."""
    rng = np.random.default_rng(9)
    n, actuated = 6, np.array([1, 2, 3, 4], dtype=np.int64)
    q, v = rng.normal(0.0, 1.0, (n, 5)), rng.normal(0.0, 5.0, (n, 5))
    sens_accel, sens_current = rng.normal(0.0, 9.0, (n, 30)), rng.normal(0.0, 20.0, (n, 4))
    km = rng.uniform(0.1, 1.0, 4)
    theta, theta_dot, accel = np.full((n, 5), 7.0), np.full((n, 5), 7.0), np.empty((n, 30))
    current, torque = np.full((n, 5), 7.0), np.full((n, 5), 7.0)
    none = np.empty((0, 0))
    kernels.measure_any(q if encoders else none, v if encoders else none, sens_accel, sens_current, km,
                        actuated, theta, theta_dot, accel, current, torque)
    want_theta = np.add.accumulate(q, axis=1) if encoders else np.full((n, 5), 7.0)
    want_rate = np.add.accumulate(v, axis=1) if encoders else np.full((n, 5), 7.0)
    want_current, want_torque = np.full((n, 5), 7.0), np.full((n, 5), 7.0)
    want_current[:, actuated] = sens_current
    want_torque[:, actuated] = sens_current * km
    for got, want in ((theta, want_theta), (theta_dot, want_rate), (accel, sens_accel),
                      (current, want_current), (torque, want_torque)):
        assert got.tobytes() == want.tobytes()


def test_a_clean_batch_step_is_one_compiled_call(monkeypatch):
    """Exact sensors and a constant reference: every all-copies step takes measured_step (the
    batch still follows its single envs bit for bit: tests/test_vector_parity.py)."""
    from biped_env.pinned.vector import Biped5AFCVectorEnv

    calls = []
    fused = kernels.measured_step
    monkeypatch.setattr(kernels, "measured_step", lambda *a: calls.append(1) or fused(*a))
    env = Biped5AFCVectorEnv(4, backend="rollout")
    obs, _ = env.reset(seed=0)
    ctrl = AFCCAController.from_env(env)
    for _ in range(20):
        obs, *_ = env.step(ctrl(obs))
    assert len(calls) == 20


def _numpy_foot(wrench, ankle_applied, push, foot):
    """The ground reaction before the kernel: ±1-weighted products, then the checks."""
    fx = wrench[:, 6] * wrench[:, 0] - wrench[:, 8] * wrench[:, 2]
    fz = wrench[:, 6] * wrench[:, 2] + wrench[:, 8] * wrench[:, 0]
    if push is not None:
        fx, fz = fx - push[:, 0], fz - push[:, 2]
    minus_moment = ankle_applied - wrench[:, 4]
    minus_moment -= foot.ankle_height * fx
    lifting = fz <= 0.0
    cop = np.full(fz.shape, np.inf)
    np.divide(minus_moment, fz, out=cop, where=~lifting)
    slipping = (np.abs(fx) > foot.friction * fz) | lifting
    tipping = (cop < -foot.heel) | (cop > foot.toe)
    return np.column_stack([fx, fz]), cop, tipping, slipping


@pytest.mark.parametrize("pushed", [False, True])
def test_foot_reaction_matches_numpy(pushed):
    rng = np.random.default_rng(2)
    n = 200
    angle = rng.uniform(-0.5, 0.5, n)
    wrench = np.column_stack([rng.normal(0, 100, n), np.zeros(n), rng.normal(300, 250, n),  # force
                              np.zeros(n), rng.normal(0, 40, n), np.zeros(n),  # torque
                              np.cos(angle), np.zeros(n), -np.sin(angle)])  # the site's x axis
    applied = rng.normal(0.0, 20.0, n)
    push = np.column_stack([rng.normal(0, 200, n), np.zeros(n), rng.normal(0, 50, n)]) if pushed else None
    got = ground_reaction(wrench, applied, push, DEFAULT_FOOT)
    want = _numpy_foot(wrench, applied, push, DEFAULT_FOOT)
    for key, value in zip(("ground_force", "cop", "foot_tipping", "foot_slipping"), want, strict=True):
        assert np.array_equal(got[key], value), key
    # every branch reached: lifting, tipping without lifting, slipping, and a planted foot
    fz = want[0][:, 1]
    assert (fz <= 0).any() and (want[2] & (fz > 0)).any() and (want[3] & (fz > 0)).any() and (~want[2]).any()


def test_the_ankle_moment_of_axis_torques_is_the_applied_hinge_force():
    """reaction_rows' Σ_k A[k, 0]·d_k (from the last axis) is (Aᵀ·d)_ankle as the chain's running
    sum gives it (what qfrc_applied holds and the single env reads), to the bit."""
    from biped_env.model.axes import AxisMap
    from biped_env.sim.foot_reaction import reaction_rows

    rng = np.random.default_rng(5)
    n = 64
    wrench = np.column_stack([rng.normal(0, 100, n), np.zeros(n), rng.normal(400, 50, n), np.zeros(n),
                              rng.normal(0, 40, n), np.zeros(n), np.ones(n), np.zeros(n), np.zeros(n)])
    d = rng.normal(0.0, 30.0, (n, 5))
    axes = AxisMap(np.tril(np.ones((5, 5))))
    got = reaction_rows(wrench, d, axes.matrix[:, 0].copy(), None, DEFAULT_FOOT)
    want = ground_reaction(wrench, axes.joint_torque(d)[:, 0], None, DEFAULT_FOOT)
    for key in want:
        assert got[key].tobytes() == want[key].tobytes(), key


# ----------------------------------------------------------------------------- control laws
def _obs(rng: np.random.Generator, batch: tuple[int, ...]) -> dict[str, np.ndarray]:
    return {key: rng.normal(0.0, 1.0, batch + (5,)) for key in OBS_KEYS}


def _numpy_path(ctrl, obs):
    return laws_numpy.action(ctrl, obs)


@pytest.mark.parametrize("batch", [(), (1,), (6,)])
@pytest.mark.parametrize("make", [
    lambda p, n: PDController.from_env(p),
    lambda p, n: PDController.from_env(p, mode="direct", bandwidth=np.linspace(10, 40, n) if n else 20.0),
    lambda p, n: AFCCAController.from_env(p),
    lambda p, n: AFCCAController.from_env(p, k_in=np.linspace(0.2, 2.0, n) if n else 0.5,
                                          filter_tau=np.linspace(0.005, 0.03, n) if n else 0.01),
    lambda p, n: AFCCAController.from_env(p, filter_tau=None),
    lambda p, n: TimeDelayController.from_env(p),
], ids=["pd", "pd-direct-batched", "afc", "afc-batched", "afc-nofilter", "tdc"])
def test_control_laws_match_the_numpy_path(plant, make, batch, monkeypatch):
    """Actions, the estimate Q̂ and the command T_c after each call are those of the numpy path,
    over calls that prime, run and (batched) re-prime the filter; every call took the kernel."""
    from controllers import kernels as laws

    calls = []
    for name in ("pd_step", "pd_step_one", "afc_step", "afc_step_one"):
        law = getattr(laws, name)
        monkeypatch.setattr(laws, name, lambda *args, _law=law: calls.append(1) or _law(*args))
    n = batch[0] if batch else 0
    rng = np.random.default_rng(3)
    fast = make(plant, n)
    slow = copy.deepcopy(fast)
    for step in range(6):
        if step == 3 and n > 1 and isinstance(fast, AFCCAController):
            mask = np.zeros(n, dtype=bool)
            mask[1] = True
            fast.reset(mask)
            slow.reset(mask)
        obs = _obs(rng, batch)
        got, want = fast(obs), _numpy_path(slow, obs)
        assert got.shape == want.shape == batch + (len(plant.actuated_joints),)
        assert _same(got, want), step
        for attr in ("disturbance_estimate", "command_torque"):
            if hasattr(slow, attr):
                assert _same(getattr(fast, attr), getattr(slow, attr)), (attr, step)
    assert len(calls) == 6


def test_a_batch_of_gains_on_one_observation_broadcasts(plant):
    """(N,) gains on a (5,) observation give (N, nu) actions (the numpy path's broadcast)."""
    rng = np.random.default_rng(4)
    a = AFCCAController.from_env(plant, k_in=np.array([0.5, 1.0, 2.0]))
    b = copy.deepcopy(a)
    for _ in range(3):
        obs = _obs(rng, ())
        got = a(obs)
        assert got.shape == (3, len(plant.actuated_joints))
        assert _same(got, _numpy_path(b, obs))


@pytest.mark.parametrize("kind", ["afc", "afc-nofilter", "pd"])
def test_walking_laws_match_the_numpy_path_across_touchdowns(kind):
    """On Biped5Walk-v0 the compiled law relabels and holds the estimate at each touchdown exactly
    as the numpy path does (actions, Q̂ and T_c bit-identical over several steps)."""
    from biped_env.walking.env import Biped5WalkEnv

    env = Biped5WalkEnv()
    fast = {"afc": lambda: AFCCAController.from_env(env),
            "afc-nofilter": lambda: AFCCAController.from_env(env, filter_tau=None),
            "pd": lambda: PDController.from_env(env)}[kind]()
    slow = copy.deepcopy(fast)
    obs, _ = env.reset(seed=0)
    stances, holds = set(), 0
    for _ in range(1200):
        got, want = fast(obs), _numpy_path(slow, obs)
        assert _same(got, want)
        if kind != "pd":
            assert _same(fast.disturbance_estimate, slow.disturbance_estimate)
            holds += float(obs["time_in_step"][0]) < fast.params.impact_hold and len(stances) > 1
        stances.add(float(obs["stance"][0]))
        obs, _, terminated, _, _ = env.step(got)
        assert not terminated
    assert stances == {0.0, 1.0}  # touchdowns happened
    assert kind == "pd" or holds > 0  # and the hold window was exercised


def test_converted_observations_take_the_same_law_across_touchdowns(monkeypatch):
    """Observations the law does not take as they come (lists, float32) are converted first and
    go through the same law; alternating them with plain float64 ones on one walking AFC-CA
    controller gives the numpy derivation's actions throughout (one filter and touchdown state),
    and the law ran once per call."""
    from biped_env.walking.env import Biped5WalkEnv
    from controllers import kernels as laws

    calls = []
    law = laws.afc_step_one

    def counted(*args):
        status = law(*args)  # (a TypeError for lists, float32: not counted; then converted)
        calls.append(status)
        return status

    monkeypatch.setattr(laws, "afc_step_one", counted)
    env = Biped5WalkEnv()
    mixed = AFCCAController.from_env(env)
    slow = copy.deepcopy(mixed)
    obs, _ = env.reset(seed=1)
    stances = set()
    for k in range(700):
        given = obs
        if k % 3 == 1:
            given = {key: value.tolist() for key, value in obs.items()}
        elif k % 3 == 2:
            given = {key: value.astype(np.float32).astype(np.float64) if key == "theta" else value
                     for key, value in obs.items()}
            given["current"] = given["current"].astype(np.float32)  # (not exact: both paths see it)
        got, want = mixed(given), _numpy_path(slow, given)
        assert _same(got, want), k
        assert _same(mixed.disturbance_estimate, slow.disturbance_estimate), k
        stances.add(float(obs["stance"][0]))
        obs, _, terminated, _, _ = env.step(got)
        assert not terminated
    assert stances == {0.0, 1.0}
    assert calls == [laws.OK] * 700


def test_observations_the_kernel_cannot_take_raise_the_numpy_paths_errors(plant):
    """A key missing or of the wrong width: the same error (naming the key) on either path,
    and the controller's state is untouched by the failed call."""
    rng = np.random.default_rng(5)
    for ctrl in (AFCCAController.from_env(plant), PDController.from_env(plant)):
        ctrl(_obs(rng, ()))
        before = copy.deepcopy(getattr(ctrl, "disturbance_estimate", None))
        bad = _obs(rng, ())
        bad["theta_ref"] = bad["theta_ref"][:4]
        with pytest.raises(ValueError, match="theta_ref"):
            ctrl(bad)
        del bad["theta_ref"]
        with pytest.raises(KeyError, match="theta_ref"):
            ctrl(bad)
        if before is not None:
            assert _same(ctrl.disturbance_estimate, before)


def test_a_noisy_batch_takes_the_compiled_sensor_chain(monkeypatch):
    """Every all-copies step of a noisy batch goes through kernels.sensor_chain in one call, and a
    reset's readings through it too, sensor by sensor (test_sensor_noise checks the readings bit
    for bit against a numpy chain drawing reading by reading)."""
    from biped_env.pinned.vector import Biped5AFCVectorEnv
    from biped_env.sim import sensors
    from biped_env.sim.sensors import REALISTIC_NOISE

    calls = []
    chain = kernels.sensor_chain
    monkeypatch.setattr(sensors.kernels, "sensor_chain", lambda *a: calls.append(1) or chain(*a))
    env = Biped5AFCVectorEnv(4, sensor_noise=REALISTIC_NOISE, backend="rollout")
    obs, _ = env.reset(seed=0)
    assert len(calls) == 4 * 4  # (θ, θ̇, accelerometers, currents of each copy)
    calls.clear()
    ctrl = AFCCAController.from_env(env)
    for _ in range(20):
        obs, *_ = env.step(ctrl(obs))
    assert len(calls) == 20


def test_the_laws_on_another_axis_map_and_more_batch_dimensions_match_the_numpy_derivation(plant):
    """The one law also covers what has no running sum: an axis map that is not the serial chain
    (A = a permutation: matrix products, to 1e-12) and observations with two batch dimensions."""
    import dataclasses

    perm = np.eye(5)[[1, 0, 2, 4, 3]]
    other = dataclasses.replace(plant, axis_from_joint=perm, joint_from_axis_torque=perm.T.copy())
    assert not other.axes.chain
    rng = np.random.default_rng(11)
    for make in (lambda p: PDController.from_env(p), lambda p: AFCCAController.from_env(p, k_in=0.7)):
        for target, batch in ((other, ()), (other, (4,)), (plant, (2, 3))):
            fast = make(target)
            slow = copy.deepcopy(fast)
            for _ in range(3):
                obs = _obs(rng, batch)
                got, want = fast(obs), _numpy_path(slow, obs)
                assert got.shape == want.shape == batch + (len(plant.actuated_joints),)
                np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)
