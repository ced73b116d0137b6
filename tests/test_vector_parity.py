"""The batched vector env against Gymnasium's own SyncVectorEnv of single envs, across partial
autoresets: observations, rewards, flags and info (keys, masks, values), in every autoreset mode,
both backends, every disturbance kind, sensor noise on."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import biped_env  # noqa: F401  (registers the env)
from biped_env.pinned.vector import Biped5AFCVectorEnv
from biped_env.sim.sensors import REALISTIC_NOISE
from biped_env.world.disturbances import (
    BandLimitedNoise,
    Combined,
    PulseTrain,
    Sinusoid,
    StepDisturbance,
    TorsoPush,
)
from biped_env.world.references import MinimumJerk
from tests.helpers import assert_info_equal, inline_pd

N = 3
EPISODE = 70  # steps: truncation happens too

DISTURBANCES = {
    "pulses": lambda: PulseTrain(50.0),  # the paper's pulses: the batched fast path
    "short_pulses": lambda: PulseTrain(50.0, period=0.05, duty=0.3),
    "step": lambda: StepDisturbance(30.0, start=0.01),
    "sinusoid": lambda: Sinusoid(40.0, frequency=20.0),
    "noise": lambda: BandLimitedNoise(30.0, 20.0),
    "push": lambda: TorsoPush(300.0, start=0.005, duration=0.01),
    "combined": lambda: Combined(PulseTrain(20.0, period=0.03), TorsoPush(100.0, start=0.0, duration=0.01)),
    "none": lambda: None,
}


def _actions(plant, obs, step):
    """PD for every copy; copy 1 (and copy 2, at other times) slammed to the torque limit so that
    it falls and autoresets alone, again and again (a single copy: that copy)."""
    a = np.asarray(inline_pd(plant, obs), dtype=np.float32)
    if step % 37 >= 12:
        a[1 % len(a)] = 1e4
    if step % 53 >= 30 and len(a) > 2:
        a[2] = -1e4
    return a


def _run(kind, backend, mode, steps=150, num=N, **extra):
    kwargs = {"sensor_noise": REALISTIC_NOISE, **extra}
    batch = Biped5AFCVectorEnv(num, disturbance=[DISTURBANCES[kind]() for _ in range(num)], backend=backend,
                               max_episode_steps=EPISODE, autoreset_mode=mode, **kwargs)
    sync = SyncVectorEnv([lambda: gym.make("Biped5AFC-v0", max_episode_steps=EPISODE,
                                           disturbance=DISTURBANCES[kind](), **kwargs) for _ in range(num)],
                         autoreset_mode=mode)
    assert batch.metadata["autoreset_mode"] is sync.metadata["autoreset_mode"] is AutoresetMode(mode)
    obs_b, info_b = batch.reset(seed=5)
    obs_s, info_s = sync.reset(seed=5)
    assert_info_equal(info_b, info_s, "reset")
    partial = 0
    for step in range(steps):
        actions = _actions(batch.plant, obs_s, step)
        if mode == AutoresetMode.DISABLED:
            ended = sync._autoreset_envs
            if ended.any():
                partial += not ended.all()
                obs_b, info_b = batch.reset(options={"reset_mask": ended.copy()})
                obs_s, info_s = sync.reset(options={"reset_mask": ended.copy()})
                assert_info_equal(info_b, info_s, f"reset_mask at {step}")
                for key in obs_s:
                    np.testing.assert_array_equal(obs_b[key], obs_s[key])
        out_b = batch.step(actions)
        out_s = sync.step(actions)
        obs_b, obs_s = out_b[0], out_s[0]
        where = f"{kind}/{backend}/{mode} step {step}"
        for key in obs_s:
            np.testing.assert_array_equal(obs_b[key], obs_s[key], err_msg=f"{where}: {key}")
        np.testing.assert_array_equal(out_b[1], out_s[1], err_msg=f"{where}: reward")
        np.testing.assert_array_equal(out_b[2], out_s[2], err_msg=f"{where}: terminated")
        np.testing.assert_array_equal(out_b[3], out_s[3], err_msg=f"{where}: truncated")
        info_s = {k: v for k, v in out_s[4].items() if k not in ("mujoco_warnings", "_mujoco_warnings")}
        if "final_info" in info_s:
            info_s["final_info"] = {k: v for k, v in info_s["final_info"].items()
                                    if k not in ("mujoco_warnings", "_mujoco_warnings")}
        assert_info_equal(out_b[4], info_s, where)
        done = out_s[2] | out_s[3]
        partial += bool(done.any() and not done.all())
    batch.close()
    sync.close()
    return partial


@pytest.mark.parametrize("backend", ["loop", "rollout"])
@pytest.mark.parametrize("kind", list(DISTURBANCES))
def test_batch_matches_sync_vector_env_across_partial_autoresets(kind, backend):
    assert _run(kind, backend, AutoresetMode.NEXT_STEP) >= 3


@pytest.mark.parametrize("backend", ["loop", "rollout"])
@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.DISABLED])
@pytest.mark.parametrize("kind", ["pulses", "noise"])
def test_batch_matches_sync_vector_env_in_every_autoreset_mode(kind, mode, backend):
    assert _run(kind, backend, mode) >= 3


@pytest.mark.parametrize("kind", ["pulses", "short_pulses"])
def test_one_copy_on_the_rollout_backend_takes_the_pulse_batch_and_matches(kind):
    """One copy on the rollout backend evaluates its pulses as every batch does (PulseBatch, with
    the skip between edges) and still follows the single env bit for bit, across resets."""
    probe = Biped5AFCVectorEnv(1, disturbance=[DISTURBANCES[kind]()], backend="rollout")
    assert probe.sim._pulses is not None
    probe.close()
    _run(kind, "rollout", AutoresetMode.NEXT_STEP, num=1, steps=160)


def test_pulses_after_a_partial_autoreset_start_at_t0():
    """The issue's repro: copy 1 falls and autoresets alone; its first step has the paper's
    50 N·m pulse on, as a fresh env's has."""
    for backend in ("loop", "rollout"):
        envs = gym.make_vec("Biped5AFC-v0", num_envs=2, backend=backend)
        envs.reset(seed=0)
        act = np.array([np.zeros(5), np.full(5, 1e4)], np.float32)
        while not envs.step(act)[2][1]:
            pass
        envs.step(np.zeros((2, 5), np.float32))  # the autoreset of copy 1 only
        info = envs.step(np.zeros((2, 5), np.float32))[4]
        np.testing.assert_array_equal(info["disturbance"][1], np.full(5, 50.0))


def test_make_vec_autoreset_mode_and_rgb_array():
    envs = gym.make_vec("Biped5AFC-v0", num_envs=2, autoreset_mode="SameStep",
                        render_mode="rgb_array", width=64, height=48)
    assert envs.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    envs.reset(seed=0)
    frames = envs.render()
    assert isinstance(frames, tuple) and len(frames) == 2
    assert all(f.shape == (48, 64, 3) and f.dtype == np.uint8 for f in frames)
    single = gym.make("Biped5AFC-v0", render_mode="rgb_array", width=64, height=48)
    single.reset(seed=0)
    np.testing.assert_array_equal(frames[0], single.render())
    envs.close()
    single.close()
    with pytest.raises(ValueError, match="autoreset_mode"):
        Biped5AFCVectorEnv(2, autoreset_mode="sometimes")
    with pytest.raises(ValueError, match="render_mode"):
        Biped5AFCVectorEnv(2, render_mode="human")
    disabled = Biped5AFCVectorEnv(2, autoreset_mode="Disabled", max_episode_steps=1, disturbance=None)
    disabled.reset(seed=0)
    disabled.step(np.zeros((2, 5)))
    with pytest.raises(RuntimeError, match="reset_mask"):
        disabled.step(np.zeros((2, 5)))


class _LateNaNReference(MinimumJerk):
    """A minimum-jerk move that turns non-finite from 0.04 s on."""

    def __call__(self, t):
        ref, ref_dot, ref_ddot = super().__call__(t)
        return (ref * np.nan, ref_dot, ref_ddot) if t >= 0.04 else (ref, ref_dot, ref_ddot)


@pytest.mark.parametrize("backend", ["loop", "rollout"])
def test_time_varying_reference_matches_sync_vector_env_across_partial_autoresets(backend):
    """The batch evaluates the reference once per distinct clock: after partial autoresets the
    copies' clocks differ, and every copy still sees its own θ̄(t)."""
    _run("pulses", backend, AutoresetMode.NEXT_STEP, reference=MinimumJerk(duration=0.06))


@pytest.mark.parametrize("backend", ["loop", "rollout"])
def test_non_finite_reference_ends_each_copy_at_its_own_clock(backend):
    batch = Biped5AFCVectorEnv(8, reference=_LateNaNReference(duration=0.2), backend=backend)
    obs, _ = batch.reset(seed=0)
    ended_at = np.full(8, -1)
    for k in range(60):
        if k == 10:  # copies 2 and 5 restart: their clocks lag the others' by 10 steps
            obs, _ = batch.reset(options={"reset_mask": np.isin(np.arange(8), [2, 5])})
        if (ended_at >= 0).all():
            break
        live = ended_at < 0
        action = inline_pd(batch.plant, obs)
        action[~np.isfinite(action).all(axis=1)] = 0.0  # (ended copies: their last obs is NaN)
        obs, _, terminated, _, info = batch.step(action)
        for i in np.flatnonzero(terminated & live):  # (the first end of each copy)
            assert info["termination_reason"][i] == "nonfinite_observation"
            ended_at[i] = k
    # t = 0.04 s is reached at step 40 (first measurement at t = 0.001 after step 0) — or 10 later
    expected = np.where(np.isin(np.arange(8), [2, 5]), 49, 39)
    np.testing.assert_array_equal(ended_at, expected)


def test_backends_agree_with_the_geared_motors_friction_constraints():
    """The RABBIT-class motors' frictionloss makes MuJoCo solve constraints, whose answer depends
    on the solver's starting point: the model disables warmstart (mujoco.rollout cannot carry a
    copy's warmstart between calls), so the two backends still agree bit for bit."""
    from controllers import AFCCAController

    def run(backend):
        env = Biped5AFCVectorEnv(8, backend=backend, actuators="rabbit")
        obs, _ = env.reset(seed=1)
        ctrl = AFCCAController.from_env(env, k_in=1.4, filter_tau=None)  # a torque-limit cycle
        out = []
        for _ in range(400):
            obs, *_ = env.step(ctrl(obs))
            out.append(obs["theta"].copy())
        return np.array(out)

    assert run("loop").tobytes() == run("rollout").tobytes()
