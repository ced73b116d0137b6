"""Reliability: bad actions, bad constructor arguments, bad model files, diverging simulations,
MuJoCo warnings, render/close cycles, and the opt-in soak (issue 6)."""

from __future__ import annotations

import copy
import gc
import importlib.util
import math
import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import biped_env  # noqa: F401  (registers Biped5AFC-v0)
from biped_env.model.params import RABBIT, BipedParams, LinkParams
from biped_env.pinned.env import Biped5AFCEnv
from biped_env.sim.sensors import REALISTIC_NOISE
from biped_env.world.disturbances import (
    BandLimitedNoise,
    Combined,
    Disturbance,
    PulseTrain,
    Sinusoid,
    StepDisturbance,
    TorsoPush,
)
from tests._reliability import assert_same_step, pd_action, run_pd

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(autouse=True)
def _no_mujoco_log_in_repo(tmp_path, monkeypatch):
    """MuJoCo writes MUJOCO_LOG.TXT into the working directory on a warning: keep it out of the repo."""
    monkeypatch.chdir(tmp_path)


def _noisy_env(**kwargs) -> Biped5AFCEnv:
    kwargs.setdefault("sensor_noise", REALISTIC_NOISE)
    kwargs.setdefault("disturbance", Combined(PulseTrain(), BandLimitedNoise(amplitude=10.0)))
    return Biped5AFCEnv(**kwargs)


def _state(env: Biped5AFCEnv) -> tuple:
    """Everything that evolves: MuJoCo state, sensor-filter state, both RNGs, the obs buffer."""
    d = env.data
    dist = env.disturbance
    sensors = env.sim.sensors
    return (
        d.time, d.qpos.tobytes(), d.qvel.tobytes(), d.act.tobytes(), d.ctrl.tobytes(),
        d.qfrc_applied.tobytes(), sensors._accel_state.tobytes(), sensors._primed.tobytes(),
        repr(env.np_random.bit_generator.state),
        repr([getattr(p, "_rng", None) and p._rng.bit_generator.state for p in getattr(dist, "parts", ())]),
        env.sim.obs.tobytes(),
    )


# ---------------------------------------------------------------------------------- actions
BAD_VALUES = [
    np.array([np.nan, 0.0, 0.0, 0.0, 0.0]),
    np.array([0.0, 0.0, np.inf, 0.0, 0.0]),
    np.array([0.0, 0.0, 0.0, 0.0, -np.inf]),
    [0.0, float("nan"), 0.0, 0.0, 0.0],
    np.full(5, np.nan, dtype=np.float32),
]
BAD_SHAPES_DTYPES = [
    np.zeros(4),
    np.zeros(6),
    np.zeros((5, 1)),
    np.zeros((1, 5)),
    np.float64(1.0),
    [],
    None,
    "ankle",
    ["1", "2", "3", "4", "5"],
    np.array(["a"] * 5),
    np.ones(5, dtype=complex),
    [1.0, 2.0, 3.0, 4.0, 5.0 + 1.0j],
    np.array([np.datetime64("2020-01-01")] * 5),
    [object()] * 5,
    {"ankle": 1.0},
]


@pytest.mark.parametrize("bad", BAD_VALUES + BAD_SHAPES_DTYPES,
                         ids=[f"bad{k}" for k in range(len(BAD_VALUES) + len(BAD_SHAPES_DTYPES))])
def test_bad_action_raises_and_leaves_the_trajectory_untouched(bad):
    """A rejected action changes nothing: the run continues bit for bit like one that never saw it."""
    env, twin = _noisy_env(), _noisy_env()
    obs, _ = env.reset(seed=3)
    obs_twin, _ = twin.reset(seed=3)
    plant = env.plant
    for _ in range(40):
        obs = env.step(pd_action(plant, obs))[0]
        obs_twin = twin.step(pd_action(plant, obs_twin))[0]
    before = _state(env)
    with pytest.raises(ValueError, match="action"):
        env.step(bad)
    assert _state(env) == before
    for k in range(60):
        r, r_twin = env.step(pd_action(plant, obs)), twin.step(pd_action(plant, obs_twin))
        assert_same_step(r, r_twin, k)
        obs, obs_twin = r[0], r_twin[0]
    assert not r[2]


def test_bad_action_is_rejected_even_after_termination():
    env = Biped5AFCEnv(disturbance=StepDisturbance(1e12))
    env.reset(seed=0)
    assert env.step(np.zeros(5))[2]
    with pytest.raises(ValueError):
        env.step(np.full(5, np.nan))
    assert env.step(np.zeros(5))[2]  # still terminated, no exception


@pytest.mark.parametrize("action", [np.zeros(5, np.float32), [0, 0, 0, 0, 0], (0.0,) * 5,
                                    np.zeros(5, np.int64), np.zeros(5, object), np.zeros(5, bool)])
def test_castable_actions_are_accepted_as_float64(action):
    env, twin = Biped5AFCEnv(), Biped5AFCEnv()
    env.reset(seed=0)
    twin.reset(seed=0)
    assert_same_step(env.step(action), twin.step(np.zeros(5)))


def test_action_space_samples_are_accepted():
    env = Biped5AFCEnv(torque_limit=5.0)
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(20):
        obs, _, _, _, info = env.step(env.action_space.sample())
        assert not info["action_clipped"]
        assert env.observation_space.contains(obs)


def test_out_of_bounds_action_is_clipped_to_the_motor_limit():
    limit = np.array([40.0, 30.0, 20.0, 10.0, 5.0])
    env, twin = Biped5AFCEnv(torque_limit=limit), Biped5AFCEnv(torque_limit=limit)
    env.reset(seed=0)
    twin.reset(seed=0)
    action = np.array([1e9, -1e300, 25.0, -10.5, 4.0])
    clipped = np.clip(action, -limit, limit)
    r, r_twin = env.step(action), twin.step(clipped)
    assert r[4]["action_clipped"] and not r_twin[4]["action_clipped"]
    np.testing.assert_allclose(r[4]["joint_torque"], clipped, rtol=1e-12)  # the motor gave its limit
    r[4]["action_clipped"] = False
    assert_same_step(r, r_twin)
    # Exactly at the limit is not clipping.
    assert not env.step(limit)[4]["action_clipped"]


def test_clipping_uses_float64_limits_not_the_float32_box():
    env = Biped5AFCEnv(torque_limit=0.1)  # 0.1 is not a float32
    env.reset(seed=0)
    info = env.step(np.full(5, np.float32(0.1), dtype=np.float32))[4]
    assert info["action_clipped"] == bool(np.float64(np.float32(0.1)) > 0.1)


def test_action_is_not_modified_in_place():
    env = Biped5AFCEnv(torque_limit=1.0)
    env.reset(seed=0)
    action = np.array([5.0, -5.0, 0.5, 0.0, 2.0])
    kept = action.copy()
    env.step(action)
    np.testing.assert_array_equal(action, kept)


# ---------------------------------------------------------------------------------- kwargs
BAD_KWARGS = [
    # (kwargs, error type, text the message must contain)
    ({"timestep": -0.001}, ValueError, "timestep"),
    ({"timestep": 0.0}, ValueError, "timestep"),
    ({"timestep": float("nan")}, ValueError, "timestep"),
    ({"timestep": float("inf")}, ValueError, "timestep"),
    ({"timestep": "0.001"}, TypeError, "timestep"),
    ({"timestep": True}, TypeError, "timestep"),
    ({"control_period": -0.002}, ValueError, "control_period"),
    ({"control_period": 0.0015}, ValueError, "control_period"),
    ({"control_period": 0.0005}, ValueError, "control_period"),
    ({"control_period": "2ms"}, TypeError, "control_period"),
    ({"control_period": 1e300}, ValueError, "control_period"),  # more steps than MuJoCo's nstep holds
    ({"torque_limit": [[1.0], [1.0, 2.0]]}, TypeError, "torque_limit"),
    ({"torque_limit": -1.0}, ValueError, "torque_limit"),
    ({"torque_limit": 0.0}, ValueError, "torque_limit"),
    ({"torque_limit": [1.0, 2.0]}, ValueError, "torque_limit"),
    ({"torque_limit": [1.0, 2.0, 3.0, 4.0, float("nan")]}, ValueError, "torque_limit"),
    ({"torque_limit": "lots"}, TypeError, "torque_limit"),
    ({"torque_limit": True}, TypeError, "torque_limit"),
    ({"torque_limit": [10.0] * 5, "actuated_ankle": False}, ValueError, "torque_limit"),
    ({"current_limit": 0.0}, ValueError, "current_limit"),
    ({"current_limit": -5.0}, ValueError, "current_limit"),
    ({"current_lag": -0.001}, ValueError, "current_lag"),
    ({"current_lag": "fast"}, TypeError, "current_lag"),
    ({"actuated_ankle": "yes"}, TypeError, "actuated_ankle"),
    ({"actuated_ankle": 1}, TypeError, "actuated_ankle"),
    ({"reference": [0.1, 0.2, 0.3, 0.4]}, ValueError, "reference"),
    ({"reference": [0.1] * 6}, ValueError, "reference"),
    ({"reference": [[0.1] * 5]}, ValueError, "reference"),
    ({"reference": [0.1, 0.2, float("nan"), 0.4, 0.5]}, ValueError, "reference"),
    ({"reference": "paper"}, TypeError, "reference"),
    ({"reference": [True] * 5}, TypeError, "reference"),
    ({"disturbance": "bogus"}, ValueError, "disturbance"),
    ({"disturbance": 50.0}, TypeError, "disturbance"),
    ({"disturbance": [PulseTrain()]}, TypeError, "disturbance"),
    ({"sensor_noise": {"accel_nosie": 0.1}}, ValueError, "accel_nosie"),
    ({"sensor_noise": {"accel_noise": -0.1}}, ValueError, "accel_noise"),
    ({"sensor_noise": {"accel_bandwidth": 0.0}}, ValueError, "accel_bandwidth"),
    ({"sensor_noise": {"encoder_resolution": float("inf")}}, ValueError, "encoder_resolution"),
    ({"sensor_noise": {"current_noise": "low"}}, TypeError, "current_noise"),
    ({"sensor_noise": 0.1}, TypeError, "sensor_noise"),
    ({"sensor_noise": "realistic"}, TypeError, "sensor_noise"),
    ({"ctrl_cost_weight": -1.0}, ValueError, "ctrl_cost_weight"),
    ({"ctrl_cost_weight": None}, TypeError, "ctrl_cost_weight"),
    ({"theta_limit": 0.0}, ValueError, "theta_limit"),
    ({"theta_limit": float("nan")}, ValueError, "theta_limit"),
    ({"reset_noise_scale": -0.1}, ValueError, "reset_noise_scale"),
    ({"reset_noise_scale": float("inf")}, ValueError, "reset_noise_scale"),
    ({"params": "RABBIT"}, TypeError, "params"),
    ({"params": RABBIT.links}, TypeError, "params"),
    ({"width": 0}, ValueError, "width"),
    ({"height": -480}, ValueError, "height"),
    ({"width": 64.0}, ValueError, "width"),
    ({"render_mode": "rgb"}, ValueError, "render_mode"),
    ({"render_mode": "rgb_array", "camera": "top"}, ValueError, "camera"),
    ({"render_mode": "rgb_array", "camera": 99}, ValueError, "camera"),
    ({"render_mode": "rgb_array", "camera": 1.5}, TypeError, "camera"),
    ({"render_fast": "yes"}, TypeError, "fast"),
    ({"xml_file": 42}, TypeError, "xml_file"),
    ({"frame_skip": 2}, TypeError, "frame_skip"),
    ({"timestp": 0.001}, TypeError, "timestp"),
]


@pytest.mark.parametrize(("kwargs", "error", "name"), BAD_KWARGS,
                         ids=[f"{next(iter(k))}-{k!r:.40}" for k, _, _ in BAD_KWARGS])
def test_bad_kwargs_raise_at_construction_naming_the_parameter(kwargs, error, name):
    with pytest.raises(error, match=name):
        Biped5AFCEnv(**kwargs)


@pytest.mark.parametrize(("kwargs", "error", "name"), [
    ({"timestep": -1.0}, ValueError, "timestep"),
    ({"sensor_noise": {"bogus": 1.0}}, ValueError, "bogus"),
    ({"no_such_option": 1}, TypeError, "no_such_option"),
])
def test_bad_kwargs_raise_through_gymnasium_make(kwargs, error, name):
    with pytest.raises(error, match=name):
        gym.make("biped_env:Biped5AFC-v0", **kwargs)


@pytest.mark.parametrize(("make", "name"), [
    (lambda: PulseTrain(duty=0.0), "duty"),
    (lambda: PulseTrain(duty=1.5), "duty"),
    (lambda: PulseTrain(duty=-0.1), "duty"),
    (lambda: PulseTrain(duty=float("nan")), "duty"),
    (lambda: PulseTrain(period=0.0), "period"),
    (lambda: PulseTrain(amplitude=float("inf")), "amplitude"),
    (lambda: PulseTrain(axes=[5]), "axes"),
    (lambda: PulseTrain(start=-1.0), "start"),
    (lambda: Sinusoid(frequency=-2.0), "frequency"),
    (lambda: BandLimitedNoise(bandwidth=0.0), "bandwidth"),
    (lambda: TorsoPush(duration=0.0), "duration"),
    (lambda: TorsoPush(force=float("nan")), "force"),
    (lambda: LinkParams("shank", mass=-1.0, length=0.4, inertia=0.2, com=0.1), "mass"),
    (lambda: BipedParams(links=RABBIT.links[:4]), "links"),
])
def test_bad_disturbance_and_params_values_raise_value_error(make, name):
    with pytest.raises(ValueError, match=name):
        make()


def test_duty_of_one_is_allowed():
    assert PulseTrain(duty=1.0).is_on(0.49)


def test_combined_rejects_non_disturbances():
    with pytest.raises(TypeError, match="Combined"):
        Combined(PulseTrain(), 5.0)


def test_huge_but_finite_limits_are_accepted():
    env = Biped5AFCEnv(torque_limit=2**70, theta_limit=1e300, current_limit=1e300)
    env.reset(seed=0)
    assert not env.step(np.zeros(5))[2]
    assert Biped5AFCEnv(torque_limit=1e300).sim.torque_limit[0] == 1e300


def test_numpy_scalars_are_accepted_as_numbers():
    env = Biped5AFCEnv(timestep=np.float64(0.001), control_period=np.float64(0.002),
                       torque_limit=np.float32(100.0), theta_limit=np.int64(1),
                       ctrl_cost_weight=np.float64(0.5), reset_noise_scale=np.float32(0.01),
                       sensor_noise={"accel_noise": np.float64(0.1), "current_resolution": np.int64(1)})
    env.reset(seed=0)
    assert env.frame_skip == 2


# ---------------------------------------------------------------------------------- model files
def test_missing_model_file_names_the_file(tmp_path):
    path = tmp_path / "nowhere" / "scene.xml"
    with pytest.raises(FileNotFoundError, match="scene.xml") as info:
        Biped5AFCEnv(xml_file=path)
    assert str(path) in str(info.value)


def test_model_path_that_is_a_directory_names_it(tmp_path):
    with pytest.raises(FileNotFoundError, match=str(tmp_path)):
        Biped5AFCEnv(xml_file=tmp_path)


@pytest.mark.parametrize("text", [
    "<mujoco><worldbody><body name='torso'>",  # truncated
    "this is not XML at all",
    "",
    "<mujoco><worldbody><geom type='sphere' size='-1'/></worldbody></mujoco>",
    "<mujoco><nonsense_element/></mujoco>",
])
def test_unparsable_model_file_names_the_file(tmp_path, text):
    path = tmp_path / "broken_model.xml"
    path.write_text(text)
    with pytest.raises(ValueError, match="broken_model.xml"):
        Biped5AFCEnv(xml_file=str(path))


def test_model_without_the_robot_names_the_file_and_the_element(tmp_path):
    path = tmp_path / "empty_scene.xml"
    path.write_text("<mujoco><worldbody><geom type='plane' size='1 1 0.1'/></worldbody></mujoco>")
    with pytest.raises(ValueError, match=r"empty_scene\.xml.*stance_shank"):
        Biped5AFCEnv(xml_file=path)


def test_a_copy_of_the_shipped_scene_loads(tmp_path):
    for name in ("scene.xml", "biped5.xml"):
        (tmp_path / name).write_text((REPO / "assets" / name).read_text())
    env = Biped5AFCEnv(xml_file=tmp_path / "scene.xml")
    ref = Biped5AFCEnv()
    env.reset(seed=0)
    ref.reset(seed=0)
    assert_same_step(env.step(np.ones(5)), ref.step(np.ones(5)))


# ---------------------------------------------------------------------------------- faults
def _assert_clean_after_reset(env: Biped5AFCEnv, seed: int, drop_disturbance: bool = False,
                              **kwargs) -> None:
    """reset() after a fault gives the same episode as a fresh env (and a stable one)."""
    fresh = Biped5AFCEnv(**kwargs)
    if drop_disturbance:  # the fault's cause; without it the episode after reset must be fine
        env.sim.disturbances[0] = fresh.sim.disturbances[0] = None
    r, r_fresh = env.reset(seed=seed), fresh.reset(seed=seed)
    assert_same_step(r, r_fresh)
    assert r[1]["unstable"] is False and env.time == 0.0
    assert np.all(env.data.warning.number == 0)
    for k, (a, b) in enumerate(zip(run_pd(env, 50, r[0]), run_pd(fresh, 50, r_fresh[0]), strict=True)):
        assert_same_step(a, b, k)
        assert not a[2]


def _run_until_terminated(env, policy, obs, steps: int):
    """Step under ``policy`` checking the fault contract at every step; returns the terminal info."""
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        finite = all(np.isfinite(v).all() for v in obs.values()) and math.isfinite(reward)
        assert finite or info["unstable"], "non-finite observation passed off as fine"
        assert isinstance(reward, float) and math.isfinite(reward)
        assert terminated == info["unstable"]
        if terminated:
            return obs, info
    pytest.fail(f"no termination within {steps} steps")


@pytest.mark.parametrize("kp", [1e7, 1e9, -1e5])
def test_absurd_gains_terminate_as_unstable_never_raise(kp):
    kwargs = {"torque_limit": 1e12, "theta_limit": 1e9}  # nothing saves it but the fault detection
    env = Biped5AFCEnv(**kwargs)
    obs, _ = env.reset(seed=1)
    plant = env.plant
    obs, info = _run_until_terminated(env, lambda o: pd_action(plant, o, kp=kp, kd=2 * math.sqrt(abs(kp))),
                                      obs, 5000)
    assert info["termination_reason"] == "mujoco_warning"  # MuJoCo flags NaN/huge states
    assert all(np.isfinite(v).all() for v in obs.values())  # the last valid observation
    # It stays terminated, without raising, until reset.
    for _ in range(3):
        obs2, reward, terminated, truncated, info2 = env.step(np.zeros(5))
        assert terminated and info2["unstable"] and reward == 0.0
        assert info2["termination_reason"] == info["termination_reason"]
        assert info2["time"] == info["time"] > 0.0
    _assert_clean_after_reset(env, 4, **kwargs)


@pytest.mark.parametrize("disturbance", [StepDisturbance(1e12), StepDisturbance(-1e15, axes=[2]),
                                         TorsoPush(force=1e13, start=0.0), PulseTrain(amplitude=1e12)],
                         ids=["step-all", "step-torso", "push", "pulse"])
def test_huge_disturbance_terminates_as_unstable(disturbance, capfd):
    kwargs = {"disturbance": disturbance, "sensor_noise": REALISTIC_NOISE}
    env = Biped5AFCEnv(**kwargs)
    obs, _ = env.reset(seed=2)
    obs, info = _run_until_terminated(env, lambda o: pd_action(env.plant, o), obs, 100)
    assert info["termination_reason"] == "mujoco_warning"
    assert info["mujoco_warnings"] >= 1  # surfaced in info, not only printed by MuJoCo
    capfd.readouterr()
    _assert_clean_after_reset(env, 5, drop_disturbance=True, **kwargs)


def test_theta_limit_terminates_with_finite_observation():
    kwargs = {"disturbance": None, "reset_noise_scale": 0.01}
    env = Biped5AFCEnv(**kwargs)
    obs, _ = env.reset(seed=0)
    obs, info = _run_until_terminated(env, lambda o: np.zeros(5), obs, 5000)  # it falls over
    assert info["termination_reason"] == "theta_limit"
    assert np.abs(obs["theta"]).max() > env.task.theta_limit - 0.01
    _assert_clean_after_reset(env, 0, **kwargs)


def test_diverging_with_frame_skip_and_current_lag():
    kwargs = {"control_period": 0.005, "current_lag": 0.002, "disturbance": StepDisturbance(1e13)}
    env = Biped5AFCEnv(**kwargs)
    obs, _ = env.reset(seed=0)
    obs, info = _run_until_terminated(env, lambda o: np.zeros(5), obs, 50)
    assert info["time"] == pytest.approx(0.005)
    _assert_clean_after_reset(env, 1, drop_disturbance=True, **kwargs)


class _NaNDisturbance(Disturbance):
    """A user disturbance that goes bad after 20 ms."""

    def axis_torque(self, t: float) -> np.ndarray:
        return np.full(5, np.nan) if t >= 0.02 else self._zero


class _NaNReference:
    """A user reference that goes bad at t = 30 ms."""

    def __call__(self, t: float):
        target = np.full(5, np.nan) if t >= 0.03 else np.full(5, 0.1)
        return target, np.zeros(5), np.zeros(5)


@pytest.mark.parametrize(("kwargs", "reason"), [
    ({"disturbance": _NaNDisturbance()}, "mujoco_warning"),
    ({"reference": _NaNReference()}, "nonfinite_observation"),
])
def test_user_objects_returning_nan_end_the_episode_as_unstable(kwargs, reason):
    env = Biped5AFCEnv(**kwargs)
    obs, _ = env.reset(seed=0)
    obs, info = _run_until_terminated(env, lambda o: np.zeros(5), obs, 100)
    assert info["termination_reason"] == reason
    assert 0.02 <= info["time"] <= 0.031


def test_nan_reference_at_reset_is_reported_unstable():
    class AlwaysNaN:
        def __call__(self, t):
            return (np.full(5, np.nan),) * 3

    env = Biped5AFCEnv(reference=AlwaysNaN())
    _, info = env.reset(seed=0)
    assert info["unstable"] is True
    obs, reward, terminated, _, info = env.step(np.zeros(5))
    assert terminated and info["unstable"] and info["termination_reason"] == "nonfinite_observation"
    assert reward == 0.0


def test_mujoco_warning_is_counted_in_info(capfd):
    env = Biped5AFCEnv(disturbance=StepDisturbance(1e14))
    env.reset(seed=0)
    info = env.step(np.zeros(5))[4]
    assert info["unstable"] and info["termination_reason"] == "mujoco_warning"
    assert info["mujoco_warnings"] == int(env.data.warning.number.sum()) >= 1
    capfd.readouterr()
    env.sim.disturbances[0] = None
    _, info = env.reset(seed=0)
    info = env.step(np.zeros(5) + 1.0)[4]
    assert info["mujoco_warnings"] == 0  # counted per episode


def test_normal_run_has_no_mujoco_warnings():
    env = _noisy_env()
    obs, _ = env.reset(seed=0)
    for _obs, _, terminated, _, info in run_pd(env, 2000, obs):
        assert not terminated and info["mujoco_warnings"] == 0
    assert np.all(env.data.warning.number == 0)


# ---------------------------------------------------------------------------------- render cycles
def _open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def _rss_mib() -> float:
    psutil = pytest.importorskip("psutil")
    return psutil.Process().memory_info().rss / 2**20


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/fd").is_dir(), reason="needs /proc")
def test_render_close_cycles_leak_no_gl_contexts():
    env = Biped5AFCEnv(render_mode="rgb_array", width=64, height=48, render_fast=True)
    obs, _ = env.reset(seed=0)
    assert env._renderer is None  # lazy: nothing until the first render

    def cycle():
        env.step(pd_action(env.plant, obs))
        frame = env.render()
        assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.any()
        assert env._renderer is not None and env._renderer.is_open
        env.close()
        assert env._renderer is None

    for _ in range(3):  # warm up: EGL/Mesa load their libraries once
        cycle()
    gc.collect()
    fds, rss = _open_fds(), _rss_mib()
    for _ in range(20):
        cycle()
    gc.collect()
    assert _open_fds() <= fds + 2
    # A leaked context keeps its framebuffers, measured at ~170 MiB each here (Mesa llvmpipe): 20
    # leaked cycles would add GiBs. The allowance absorbs allocator noise from the rest of the suite.
    assert _rss_mib() - rss < 120.0
    env.close()  # idempotent
    env.close()


@pytest.mark.slow
def test_many_envs_rendering_then_closing():
    fds = None
    for k in range(8):
        env = gym.make("biped_env:Biped5AFC-v0", render_mode="rgb_array", width=32, height=24,
                       render_fast=True)
        env.reset(seed=k)
        assert env.render().shape == (24, 32, 3)
        env.close()
        assert env.unwrapped._renderer is None
        del env
        gc.collect()
        if k == 1:
            fds = _open_fds()
    assert _open_fds() <= fds + 2


def test_depth_and_rgb_alternate_and_a_copy_renders_its_own_state():
    env = Biped5AFCEnv(render_mode="rgb_array", width=64, height=48, render_fast=True)
    obs, _ = env.reset(seed=0)
    run_pd(env, 30, obs)
    frame = env.render()
    clone = copy.deepcopy(env)
    assert clone._renderer is None or not clone._renderer.is_open  # the GL context was not copied
    np.testing.assert_array_equal(clone.render(), frame)
    env.render_mode = "depth_array"
    depth = env.render()
    assert depth.shape == (48, 64) and np.isfinite(depth).all() and depth.min() > 0
    env.close()
    clone.close()


# ---------------------------------------------------------------------------------- soak (opt-in)
@pytest.mark.soak
def test_soak_million_steps_memory_flat():
    """10⁶ steps (500 episodes) under PD with noise and disturbances: RSS and peak RSS stay flat."""
    spec = importlib.util.spec_from_file_location("soak", REPO / "benchmarks" / "soak.py")
    soak = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(soak)
    result = soak.run(steps=soak.DEFAULT_STEPS)
    print({k: v for k, v in result.items() if k != "rss_samples_mib"})
    assert result["terminated_episodes"] == 0
    assert result["rss_growth_mib"] < soak.DEFAULT_TOLERANCE_MIB
    assert result["peak_rss_growth_mib"] < soak.DEFAULT_TOLERANCE_MIB
    rss = [r for _, r in result["rss_samples_mib"]]
    assert max(rss[len(rss) // 2:]) - min(rss[: len(rss) // 2]) < soak.DEFAULT_TOLERANCE_MIB
