"""The default tasks' fast path (one copy: the laws on Python numbers; a batch: the compiled kernel)
against the generic path (the task's methods in the array namespaces), bit for bit."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import biped_env  # noqa: F401  (registers the envs)
from biped_env.pinned import task as pinned_kernel
from biped_env.pinned.core import PinnedMeasurements
from biped_env.pinned.task import PinnedTask
from biped_env.sim.task import BATCH, ONE
from biped_env.walking import task as walk_kernel
from biped_env.walking.core import WalkMeasurements
from biped_env.walking.task import WalkTask
from biped_env.world.disturbances import StepDisturbance
from controllers import AFCCAController


class GenericPinned(PinnedTask):
    """PinnedTask itself, through the generic path (a subclass: no fast path)."""


class GenericWalk(WalkTask):
    """WalkTask itself, through the generic path."""


def _generic(task):
    return (GenericPinned if isinstance(task, PinnedTask) else GenericWalk)(**dataclasses.asdict(task))


def _bits(*values):
    return np.array(values, dtype=float).tobytes()


def _check(task, batch, ones, num_terms=3):
    """fast_batch (compiled and interpreted) and fast_one against the methods on ``batch`` and on
    each of ``ones``: rewards, terms, terminations and their reasons."""
    generic = _generic(task)
    assert task.fast_params is not None and generic.fast_params is None
    ended = generic.get_termination(batch)
    reward, terms = generic.get_reward(batch, ended)
    reasons = generic.termination_reasons(batch, range(batch.num))
    n = batch.num
    kernel = pinned_kernel.task_rows if isinstance(task, PinnedTask) else walk_kernel.task_rows
    for run in (lambda out, codes: task.fast_batch(batch, out, codes),
                lambda out, codes: _interpreted(kernel, task, batch, out, codes)):
        out, codes = np.empty((1 + num_terms, n)), np.empty(n, dtype=np.int64)
        count = run(out, codes)
        assert count == ended.sum() and np.array_equal(codes != 0, ended)
        assert out[0].tobytes() == reward.tobytes()
        for row, name in zip(out[1:], task.reward_terms, strict=True):
            assert row.tobytes() == terms[name].tobytes(), name
        fast_reasons = [task.terminations[c - 1][0] for c in codes[ended]]
        assert fast_reasons == [r for r, e in zip(reasons, ended, strict=True) if e]
    for i, m in enumerate(ones):
        end = generic.get_termination(m)
        r, t = generic.get_reward(m, end)
        r_fast, t_fast, code = task.fast_one(m)
        assert type(r_fast) is float and list(t_fast) == list(task.reward_terms)
        assert (code != 0) == bool(end) == ended[i]
        if code:
            assert task.terminations[code - 1][0] == generic.termination_reasons(m, [0])[0] == reasons[i]
        assert _bits(r_fast, *t_fast.values()) == _bits(r, *t.values()) == _bits(
            reward[i], *(terms[name][i] for name in task.reward_terms))


def _interpreted(kernel, task, m, out, codes):
    """The kernel's Python source on the same arrays (what ``BIPED5AFC_JIT=0`` runs)."""
    py = getattr(kernel, "py_func", kernel)
    if isinstance(task, PinnedTask):
        return py(task.fast_array, m.tracking_error, m.theta_extent, m.torque, m.inv_torque_limit_sq,
                  m.fault, out, codes)
    target = m.target_speed if task.target_speed is None else task.target_speed
    return py(task.fast_array, target, m.forward_velocity, m.hip_height, m.pitch, m.contacts,
              m.foot_contacts, m.torque, m.inv_torque_limit_sq, m.fault, out, codes)


@pytest.mark.parametrize("weights", [(1e-3, 1.0, 10.0), (0.0, 1.0, 10.0), (0.0, 0.0, 0.0), (0.5, 0.0, 0.0),
                                     (0.0, 1.0, 0.0)])
@pytest.mark.parametrize("faults", [False, True])
@pytest.mark.parametrize("nu", [5, 4])  # 4: actuated_ankle=False (the single env's laws interpreted)
def test_pinned_fast_path_equals_the_methods(weights, faults, nu):
    w, healthy, fall = weights
    rng = np.random.default_rng(5)
    n = 48
    ref, theta = rng.normal(0.0, 1.0, (n, 5)), rng.normal(0.0, 1.5, (n, 5))
    theta[::5] = ref[::5]  # rows of zero error
    u = rng.normal(0.0, 60.0, (n, 5))[:, :nu].copy()
    u[::9] = 0.0
    inv_sq = 1.0 / np.array([150.0, 120.0, 150.0, 90.0, 150.0])[:nu] ** 2
    fault = (rng.random(n) < 0.15) if faults else np.zeros(n, dtype=bool)
    extent = np.abs(theta).max(axis=1)
    batch = PinnedMeasurements(BATCH, n, ref - theta, theta, extent, u, inv_sq, fault, bool(fault.any()))
    ones = [PinnedMeasurements(ONE, 1, (ref[i] - theta[i]).tolist(), theta[i].tolist(), float(extent[i]),
                               u[i].tolist(), inv_sq.tolist(), bool(fault[i]), bool(fault[i]))
            for i in range(n)]
    task = PinnedTask(ctrl_cost_weight=w, healthy_reward=healthy, fall_penalty=fall, theta_limit=2.5)
    assert 0 < (extent > 2.5).sum() < n
    _check(task, batch, ones)


@pytest.mark.parametrize("kwargs", [{}, {"target_speed": 0.3, "ctrl_cost_weight": 0.0},
                                    {"forward_reward_weight": 2.0, "healthy_reward": 0.0, "fall_pitch": 0.5}])
@pytest.mark.parametrize("faults", [False, True])
def test_walk_fast_path_equals_the_methods(kwargs, faults):
    rng = np.random.default_rng(7)
    n = 60
    velocity = rng.normal(0.5, 0.4, n)
    velocity[::11] = 0.5  # at the gait's speed exactly
    hip = rng.normal(0.7, 0.1, n)
    pitch = rng.normal(0.0, 0.7, n)
    feet = rng.integers(0, 3, n).astype(float)
    contacts = feet + (rng.random(n) < 0.2)
    torque = rng.normal(0.0, 40.0, (n, 4))
    inv_sq = 1.0 / np.full(4, 150.0) ** 2
    fault = (rng.random(n) < 0.15) if faults else np.zeros(n, dtype=bool)
    batch = WalkMeasurements(BATCH, n, velocity, 0.5, hip, pitch, contacts, feet, torque, inv_sq, fault,
                             bool(fault.any()))
    ones = [WalkMeasurements(ONE, 1, float(velocity[i]), 0.5, float(hip[i]), float(pitch[i]),
                             float(contacts[i]), float(feet[i]), torque[i].tolist(), inv_sq.tolist(),
                             bool(fault[i]), bool(fault[i])) for i in range(n)]
    task = WalkTask(**kwargs)
    codes = set()
    for i in range(n):  # every fall reason occurs, and no fall
        codes.add(task.fast_one(ones[i])[2])
    assert codes == {0, 1, 2, 3}
    _check(task, batch, ones)


def test_the_fast_path_is_the_unmodified_default_task_alone():
    assert PinnedTask().fast_params == (0.0, 1.0, 0.0, PinnedTask().theta_limit)
    assert WalkTask(target_speed=0.4).fast_params == (1.0, 1.0, 0.1, 0.55, 1.0)
    assert GenericPinned().fast_params is None and GenericWalk().fast_params is None
    patched = WalkTask()
    object.__setattr__(patched, "_reward_forward", lambda m: 0.0)  # a term overridden on the instance
    assert patched.fast_params is None and patched.fast_array is None
    assert PinnedTask(fall_penalty=2.0).fast_array.tolist() == [0.0, 1.0, 2.0, PinnedTask().theta_limit]


def _episode_single(env_id, task, steps, policy, seed, **kwargs):
    env = gym.make(env_id, task=task, **kwargs).unwrapped
    obs, _ = env.reset(seed=seed)
    ctrl = policy(env)
    rows = []
    for _ in range(steps):
        obs, reward, terminated, _, info = env.step(ctrl(obs))
        rows.append((reward, *(info[k] for k in task.reward_terms), terminated, info["termination_reason"]))
        if terminated:
            break
    return rows


def _afc(env):
    ctrl = AFCCAController.from_env(env)
    ctrl.reset()
    return ctrl


def _slam(env):
    return lambda obs: np.full(env.action_space.shape, 1e4)


@pytest.mark.parametrize(("env_id", "task", "kwargs", "policy", "reason"), [
    ("Biped5AFC-v0", PinnedTask(fall_penalty=5.0, ctrl_cost_weight=1e-3), {}, _slam, "theta_limit"),
    ("Biped5AFC-v0", PinnedTask(), {"disturbance": StepDisturbance(1e14)}, _afc, "mujoco_warning"),
    ("Biped5Walk-v0", WalkTask(), {}, _slam, None),
    ("Biped5Walk-v0", WalkTask(fall_pitch=0.2), {}, _afc, "torso_pitch"),
])
def test_single_env_fast_and_generic_episodes_are_bit_identical(env_id, task, kwargs, policy, reason, capfd):
    fast = _episode_single(env_id, task, 400, policy, 3, **kwargs)
    generic = _episode_single(env_id, _generic(task), 400, policy, 3, **kwargs)
    assert fast[-1][-2] and (reason is None or fast[-1][-1] == reason)  # it ended
    assert [r[-1] for r in fast] == [r[-1] for r in generic]
    assert _bits(*[v for r in fast for v in r[:-1]]) == _bits(*[v for r in generic for v in r[:-1]])
    capfd.readouterr()


@pytest.mark.parametrize(("env_id", "task"), [("Biped5AFC-v0", PinnedTask(fall_penalty=5.0, theta_limit=0.3)),
                                              ("Biped5Walk-v0", WalkTask(fall_pitch=0.5))])
def test_vector_env_fast_and_generic_are_bit_identical(env_id, task):
    runs = []
    for t in (task, _generic(task)):
        envs = gym.make_vec(env_id, num_envs=6, task=t)
        ctrl = AFCCAController.from_env(envs.unwrapped if hasattr(envs, "unwrapped") else envs,
                                        k_in=np.linspace(0.2, 1.0, 6))
        obs, _ = envs.reset(seed=4)
        ctrl.reset()
        rows = []
        weak = np.linspace(0.0, 1.0, 6)[:, None]  # the copies with weaker torques fall
        push = np.linspace(-150.0, 150.0, 6)[:, None] * (np.arange(4) % 2 * 2 - 1)  # N·m, constant
        for _ in range(400):
            action = ctrl(obs) * weak if env_id == "Biped5AFC-v0" else ctrl(obs) * 0.0 + push
            obs, reward, terminated, truncated, info = envs.step(action)
            terms = (np.asarray(info[k]).copy() for k in t.reward_terms)
            rows.append((reward.copy(), terminated.copy(), *terms, list(info.get("termination_reason", []))))
        runs.append(rows)
        envs.close()
    ended = sum(int(r[1].sum()) for r in runs[0])
    assert ended > 0
    for a, b in zip(*runs, strict=True):
        for x, y in zip(a[:-1], b[:-1], strict=True):
            assert np.asarray(x).tobytes() == np.asarray(y).tobytes()
        assert a[-1] == b[-1]
