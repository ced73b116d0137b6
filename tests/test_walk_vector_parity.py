"""The batched walking vector env (``Biped5Walk-v0`` under ``gym.make_vec``) against Gymnasium's own
SyncVectorEnv of single envs, on both backends ("loop": each copy's MjData stepped in turn;
"rollout": one MuJoCo batch call per step): observations, rewards, flags and info (keys, masks,
values) bit for bit, across touchdowns, torso pushes, axis disturbances, terrain (slope, steps, a
seeded rough ground: one model per copy), sensor noise, the default contact (the foot pad with its
contact switches) and partial autoresets (copies slammed to the torque limit fall and reset alone
while the others walk; episodes truncate)."""

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import biped_env  # noqa: F401  (registers the envs)
from biped_env.sim.sensors import REALISTIC_NOISE
from biped_env.walking.vector import Biped5WalkVectorEnv
from biped_env.world.disturbances import Combined, Sinusoid, StepDisturbance, TorsoImpulse, TorsoPush
from biped_env.world.terrain import Rough, Slope, Steps
from controllers import AFCCAController
from tests.helpers import assert_info_equal

N = 3
EPISODE = 560  # steps: the walking copies truncate after their first touchdown (≈ step 480)
STEPS = 620
BACKENDS = ["loop", "rollout"]

DISTURBANCES = {
    "none": lambda: None,
    # pushes in the first step (the first touchdown comes at ≈ 0.48 s), by time and by phase
    "impulse": lambda: TorsoImpulse(8.0, duration=0.02, start=0.05),
    "impulse_phase": lambda: TorsoImpulse(-2.0, duration=0.02, phase=0.3, step=0),
    "push_and_torque": lambda: Combined(TorsoPush(60.0, start=0.02, duration=0.03),
                                        StepDisturbance(3.0, start=0.01)),
    "sinusoid": lambda: Sinusoid(4.0, frequency=5.0),
}
TERRAINS = {
    "slope": lambda: Slope(2.0),
    "steps": lambda: Steps([0.004, -0.003], at=[0.05, 0.2]),
    "rough": lambda: Rough(0.004, 0.3),
}


def _actions(ctrl, obs, step):
    """AFC-CA for every copy; copy 1 (and copy 2 from step 200 on) driven at the torque limit so
    that it falls (≈ 130 steps after its reset) and autoresets alone, again and again; copy 0 walks."""
    a = np.array(ctrl(obs), dtype=np.float64)
    if len(a) > 1:
        a[1] = (150.0, 150.0, -150.0, -150.0)
    if step >= 200 and len(a) > 2:
        a[2] = (-150.0, 150.0, 150.0, -150.0)
    return a


def _run(backend, kind="none", terrain=None, mode=AutoresetMode.NEXT_STEP, steps=STEPS, num=N, **extra):
    """Step both vector envs side by side and compare everything; returns (partial ends, touchdowns)."""
    kwargs = dict(extra)
    if terrain is not None:
        kwargs["terrain"] = TERRAINS[terrain]()
    batch = Biped5WalkVectorEnv(num, disturbance=[DISTURBANCES[kind]() for _ in range(num)], backend=backend,
                                max_episode_steps=EPISODE, autoreset_mode=mode, **kwargs)
    assert batch.sim.backend == backend
    sync = SyncVectorEnv([lambda: gym.make("Biped5Walk-v0", max_episode_steps=EPISODE,
                                           disturbance=DISTURBANCES[kind](), **kwargs) for _ in range(num)],
                         autoreset_mode=mode)
    ctrl = AFCCAController.from_env(batch)
    obs_b, info_b = batch.reset(seed=7)
    obs_s, info_s = sync.reset(seed=7)
    ctrl.reset()
    assert_info_equal(info_b, info_s, "reset")
    partial = touchdowns = 0
    for step in range(steps):
        actions = _actions(ctrl, obs_s, step)
        if mode == AutoresetMode.DISABLED:
            ended = sync._autoreset_envs
            if ended.any():
                partial += not ended.all()
                obs_b, info_b = batch.reset(options={"reset_mask": ended.copy()})
                obs_s, info_s = sync.reset(options={"reset_mask": ended.copy()})
                assert_info_equal(info_b, info_s, f"reset_mask at {step}")
        out_b, out_s = batch.step(actions), sync.step(actions)
        obs_b, obs_s = out_b[0], out_s[0]
        where = f"{kind}/{terrain}/{backend}/{mode} step {step}"
        assert set(obs_b) == set(obs_s)
        for key in obs_s:
            np.testing.assert_array_equal(obs_b[key], obs_s[key], err_msg=f"{where}: {key}")
        for k, name in ((1, "reward"), (2, "terminated"), (3, "truncated")):
            np.testing.assert_array_equal(out_b[k], out_s[k], err_msg=f"{where}: {name}")
        assert_info_equal(out_b[4], out_s[4], where)
        done = out_s[2] | out_s[3]
        partial += bool(done.any() and not done.all())
        touchdowns += int(np.sum(out_s[4].get("touchdown", 0)))
    batch.close()
    sync.close()
    return partial, touchdowns


def _cases(names, fast):
    """(name, backend) pairs, all but ``fast`` marked slow (each run takes ≈ 3–7 s: the reference is
    N single envs stepped from Python)."""
    return [pytest.param(name, backend, marks=() if (name, backend) in fast else pytest.mark.slow)
            for name in names for backend in BACKENDS]


@pytest.mark.parametrize("kind, backend", _cases(DISTURBANCES, {("push_and_torque", "loop"),
                                                                ("push_and_torque", "rollout")}))
def test_walking_batch_matches_sync_vector_env_across_pushes_and_partial_autoresets(kind, backend):
    partial, touchdowns = _run(backend, kind)
    assert partial >= 3
    assert touchdowns >= 1  # the walking copy stepped (touchdown, swap) before it truncated


@pytest.mark.parametrize("terrain, backend", _cases(TERRAINS, {("rough", "loop"), ("rough", "rollout")}))
def test_walking_batch_matches_sync_vector_env_on_terrain_with_sensor_noise(terrain, backend):
    assert _run(backend, "impulse", terrain, steps=300, sensor_noise=REALISTIC_NOISE)[0] >= 2


@pytest.mark.parametrize("mode, backend", _cases([AutoresetMode.SAME_STEP, AutoresetMode.DISABLED],
                                                 {(AutoresetMode.SAME_STEP, "rollout")}))
def test_walking_batch_matches_sync_vector_env_in_every_autoreset_mode(mode, backend):
    assert _run(backend, "impulse_phase", mode=mode, steps=300, sensor_noise=REALISTIC_NOISE)[0] >= 2


@pytest.mark.slow
def test_the_rollout_backend_matches_on_the_rigid_contact_a_slower_control_period_and_a_speed_command():
    """The old stiff contact (its switch reads the contact count), two physics steps per control
    step (frame_skip = 2: the clock check over substeps) and a speed command (each copy switches
    its gait's constants at its touchdowns: the per-copy path)."""
    _run("rollout", "impulse", foot_pad="rigid")
    _run("rollout", "push_and_torque", control_period=0.002, steps=STEPS // 2)
    _run("rollout", "none", speed_command=[(0.0, 0.6), (0.3, 0.8)])


@pytest.mark.parametrize("backend, threads", [("auto", None), ("rollout", 0), ("rollout", 2)])
def test_auto_takes_the_rollout_from_eight_copies_and_the_states_agree(backend, threads):
    """"auto" steps 8 copies on the rollout backend; 8 copies on either backend (the rollout's on
    the calling thread or on two) end in the same state, bit for bit, and the MjData of a rollout
    copy, brought up to date (``sync``), holds it."""
    envs = {backend: gym.make_vec("Biped5Walk-v0", num_envs=8, backend=backend, threads=threads),
            "loop": gym.make_vec("Biped5Walk-v0", num_envs=8, backend="loop")}
    assert envs[backend].unwrapped.sim.backend == "rollout"
    assert gym.make_vec("Biped5Walk-v0", num_envs=7).unwrapped.sim.backend == "loop"
    last = {}
    for b, env in envs.items():
        ctrl = AFCCAController.from_env(env)
        obs, _ = env.reset(seed=3)
        ctrl.reset()
        for _ in range(120):
            obs, *_ = env.step(ctrl(obs))
        sim = env.unwrapped.sim
        last[b] = (np.array([sim.sync(i).qpos for i in range(8)]), sim.times(), obs)
    np.testing.assert_array_equal(last[backend][0], last["loop"][0])
    np.testing.assert_array_equal(last[backend][1], last["loop"][1])
    for key in last["loop"][2]:
        np.testing.assert_array_equal(last[backend][2][key], last["loop"][2][key])


@pytest.mark.parametrize("copier", [copy.deepcopy, lambda env: pickle.loads(pickle.dumps(env))])
def test_a_rollout_batch_copied_mid_walk_continues_as_the_original(copier):
    envs = Biped5WalkVectorEnv(3, backend="rollout", disturbance=TorsoImpulse(5.0, start=0.1),
                               sensor_noise=REALISTIC_NOISE)
    ctrl = AFCCAController.from_env(envs)
    obs, _ = envs.reset(seed=1)
    ctrl.reset()
    for _ in range(60):
        obs, *_ = envs.step(ctrl(obs))
    clone, ctrl2 = copier(envs), copy.deepcopy(ctrl)
    obs2 = copy.deepcopy(obs)
    for _ in range(100):
        obs, *_ = envs.step(ctrl(obs))
        obs2, *_ = clone.step(ctrl2(obs2))
        for key in obs:
            np.testing.assert_array_equal(obs[key], obs2[key])


def test_a_blow_up_on_the_rollout_backend_ends_that_copy_only_as_on_the_loop():
    """A copy whose state blows up (a huge velocity written into its row) ends with a MuJoCo
    warning at the step's time; the others walk on, as on the loop backend. Bad settings name
    the parameter."""
    with pytest.raises(ValueError, match="backend"):
        Biped5WalkVectorEnv(2, backend="batch")
    with pytest.raises(ValueError, match="threads"):
        Biped5WalkVectorEnv(2, backend="rollout", threads=-1)
    out = {}
    for backend in BACKENDS:
        envs = Biped5WalkVectorEnv(3, backend=backend)
        ctrl = AFCCAController.from_env(envs)
        obs, _ = envs.reset(seed=0)
        ctrl.reset()
        for _ in range(30):
            obs, *_ = envs.step(ctrl(obs))
        sim = envs.sim
        if backend == "rollout":
            sim._physics.qvel[1, 2] = 1e12
        else:
            sim.datas[1].qvel[2] = 1e12
        obs, _, terminated, _, info = envs.step(ctrl(obs))
        assert terminated.tolist() == [False, True, False]
        assert info["termination_reason"][1] == "mujoco_warning"
        out[backend] = (info["time"], obs["theta"])
    np.testing.assert_array_equal(out["loop"][0], out["rollout"][0])
    np.testing.assert_array_equal(out["loop"][1], out["rollout"][1])


@pytest.mark.parametrize("n", [1, 3])
def test_the_written_out_walking_observation_is_the_layouts(n):
    """The walking env's literal observation equals the generic one cut by the layout's plan: keys
    in WALK_OBS_LAYOUT's order, shapes (n, *shape), values the core's observation rows; fresh
    contiguous arrays that share no memory with each other or with the core."""
    from biped_env.walking.row import WALK_OBS_LAYOUT, WALK_OBS_SLICES

    env = Biped5WalkVectorEnv(n)
    obs, _ = env.reset(seed=2)
    obs, *_ = env.step(np.zeros((n, 4)))
    generic = env._layout_observation()
    assert list(obs) == list(generic) == list(WALK_OBS_LAYOUT)
    arrays = list(obs.values())
    for key, value in obs.items():
        assert value.shape == (n, *WALK_OBS_LAYOUT[key][0]) and value.flags.c_contiguous, key
        np.testing.assert_array_equal(value, generic[key])
        np.testing.assert_array_equal(value.reshape(n, -1), env.sim.obs[:, WALK_OBS_SLICES[key]])
        assert not np.shares_memory(value, env.sim.obs)
        assert sum(np.shares_memory(value, other) for other in arrays) == 1, key
