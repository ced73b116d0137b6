"""The default reward: holding the pose beats falling; the ATE is still −mean(reward_tracking)."""

import gymnasium as gym
import numpy as np
import pytest

import biped_env  # noqa: F401  (registers the env)
from biped_env.pinned.core import PinnedMeasurements
from biped_env.pinned.task import PinnedTask
from biped_env.pinned.vector import Biped5AFCVectorEnv
from biped_env.sim.task import BATCH, ONE
from biped_env.walking.task import WalkTask
from biped_env.world.disturbances import PulseTrain
from controllers import AFCCAController, PDController


def _episode(policy, seed=0, **kwargs):
    """(return, steps, ATE from reward_tracking, ATE from tracking_error, infos) of one episode."""
    env = gym.make("Biped5AFC-v0", **kwargs)
    obs, _ = env.reset(seed=seed)
    total, track, errors, infos = 0.0, [], [], []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(env, obs))
        total += reward
        track.append(info["reward_tracking"])
        errors.append(np.abs(info["tracking_error"]).mean())
        infos.append(info)
        assert reward == pytest.approx(info["reward_survive"] + info["reward_tracking"]
                                       + info["reward_ctrl"], abs=1e-14)
        if terminated or truncated:
            return total, len(track), -np.mean(track), np.mean(errors), infos


def _slam(env, obs):
    return np.full(5, 1e4, np.float32)  # full torque on every motor: falls at once


def _controller(cls, **kw):
    made = {}

    def policy(env, obs):
        if "c" not in made:
            made["c"] = cls.from_env(env, **kw)
            made["c"].reset()
        return made["c"](obs)
    return policy


def test_falling_at_once_scores_below_pd_and_afc():
    fall, fall_steps, *_ = _episode(_slam)
    pd, pd_steps, pd_ate, pd_err, _ = _episode(_controller(PDController))
    afc, afc_steps, afc_ate, afc_err, _ = _episode(_controller(AFCCAController, k_in=1.0))
    zero, zero_steps, *_ = _episode(lambda env, obs: np.zeros(5, np.float32))
    assert fall_steps < 20 and zero_steps < 2000 and pd_steps == afc_steps == 2000
    assert fall < zero < pd < afc  # holding pays, longer pays more, better tracking pays more
    # The ATE is −mean(reward_tracking), unchanged by the survival term.
    assert pd_ate == pytest.approx(pd_err, rel=1e-12) and afc_ate == pytest.approx(afc_err, rel=1e-12)
    assert pd == pytest.approx(2000 * 1.0 - 2000 * pd_ate, rel=1e-9)
    # The numbers the env's docstring and the README quote (Rewards section).
    assert pd == pytest.approx(1966, abs=1) and afc == pytest.approx(1981, abs=1)
    assert zero == pytest.approx(243, abs=1) and fall == pytest.approx(5, abs=0.5)


def test_fall_penalty_and_healthy_reward_kwargs():
    _, _, _, _, infos = _episode(_slam, healthy_reward=0.2, fall_penalty=7.0)
    assert [i["reward_survive"] for i in infos[:-1]] == [0.2] * (len(infos) - 1)
    assert infos[-1]["reward_survive"] == -7.0 and infos[-1]["termination_reason"] == "theta_limit"
    total, *_ = _episode(_slam, healthy_reward=0.0)
    assert total < 0  # the tracking-only reward of the first version: always negative
    for bad in (-1.0, np.nan):
        for name in ("healthy_reward", "fall_penalty"):
            with pytest.raises(ValueError, match=name):
                gym.make("Biped5AFC-v0", **{name: bad})
    with pytest.raises(TypeError, match="fall_penalty"):
        gym.make("Biped5AFC-v0", fall_penalty="big")


@pytest.mark.parametrize("backend", ["loop", "rollout"])
def test_batch_survival_term_matches_single_env(backend):
    """The fall step (theta_limit) and a MuJoCo-warning blow-up both get −fall_penalty, in the
    batch as in the single env; copies already ended get nothing."""
    envs = Biped5AFCVectorEnv(3, disturbance=[PulseTrain(50.0), PulseTrain(1e14), PulseTrain(50.0)],
                              fall_penalty=5.0, backend=backend, max_episode_steps=None)
    envs.reset(seed=0)
    actions = np.zeros((3, 5))
    actions[2] = 1e4
    seen = np.zeros(3, dtype=bool)
    for _ in range(30):
        _, reward, terminated, _, info = envs.step(actions)
        np.testing.assert_allclose(reward, info["reward_survive"] + info["reward_tracking"]
                                   + info["reward_ctrl"], atol=1e-14)
        fresh = terminated & ~seen
        np.testing.assert_array_equal(info["reward_survive"][fresh], -5.0)
        np.testing.assert_array_equal(info["reward_survive"][~terminated & ~seen], 1.0)
        seen |= terminated
        if seen[1] and seen[2]:
            break
    assert seen[1] and seen[2] and not seen[0]


# ---------------------------------------------------------------------- the task objects
def _numpy_rewards(ref, theta, u, inv_sq, w, limit, healthy, fall, fault):
    """An independent numpy derivation of Biped5AFC-v0's reward (the batched step's reward code
    before the kernel, biped_env/sim/core.py at bd52117): terms, total and the θ-limit ends."""
    err = ref - theta
    track = np.add.reduce(np.abs(err), axis=1) * -0.2
    ctrl = np.add.reduce(u * u * inv_sq, axis=1) * (-w / u.shape[1]) if w else np.zeros(len(u))
    over = (np.abs(theta) > limit).any(axis=1)
    track[fault] = 0.0
    ctrl[fault] = 0.0
    shaped = bool(w or healthy or fall)
    survive = np.where(over | fault, -fall, healthy) if shaped else np.zeros(len(u))
    total = (track + ctrl + survive if w else track + survive) if shaped else track
    return err, track, ctrl, survive, total, over


def _pinned_measurements(ref, theta, u, inv_sq, fault):
    extent = np.abs(theta).max(axis=1)
    batch = PinnedMeasurements(BATCH, len(u), ref - theta, theta, extent, u, inv_sq, fault, bool(fault.any()))
    ones = [PinnedMeasurements(ONE, 1, (ref[i] - theta[i]).tolist(), theta[i].tolist(), float(extent[i]),
                               u[i].tolist(), inv_sq.tolist(), bool(fault[i]), bool(fault[i]))
            for i in range(len(u))]
    return batch, ones


@pytest.mark.parametrize("weights", [(1e-3, 1.0, 10.0), (0.0, 1.0, 10.0), (0.0, 0.0, 0.0), (0.5, 0.0, 0.0)])
def test_pinned_task_matches_numpy_on_a_batch_and_on_one_copy(weights):
    """PinnedTask on (N,) arrays and on one copy's Python floats: the numpy derivation's terms,
    total and terminations, bit for bit (faulted copies: no tracking or control term, −fall)."""
    w, healthy, fall = weights
    rng = np.random.default_rng(1)
    n = 64
    ref, theta = rng.normal(0.0, 1.0, (n, 5)), rng.normal(0.0, 1.5, (n, 5))
    theta[::7] = ref[::7]  # zero error rows
    u = rng.normal(0.0, 60.0, (n, 5))
    inv_sq = 1.0 / np.array([150.0, 120.0, 150.0, 90.0, 150.0]) ** 2
    fault = rng.random(n) < 0.1
    _, track, ctrl, survive, total, over = _numpy_rewards(ref, theta, u, inv_sq, w, 3.0, healthy, fall, fault)
    assert 0 < over.sum() < n
    task = PinnedTask(ctrl_cost_weight=w, healthy_reward=healthy, fall_penalty=fall, theta_limit=3.0)
    batch, ones = _pinned_measurements(ref, theta, u, inv_sq, fault)
    terminated = task.get_termination(batch)
    reward, terms = task.get_reward(batch, terminated)
    assert np.array_equal(terminated, over)
    for got, want in ((reward, total), (terms["reward_tracking"], track), (terms["reward_ctrl"], ctrl),
                      (terms["reward_survive"], survive)):
        assert got.tobytes() == want.tobytes()
    for i, m in enumerate(ones):
        end = task.get_termination(m)
        r, t = task.get_reward(m, end)
        assert end == over[i] and type(r) is float
        assert np.array([r, t["reward_tracking"], t["reward_ctrl"], t["reward_survive"]]).tobytes() == \
            np.array([total[i], track[i], ctrl[i], survive[i]]).tobytes()


def test_the_two_namespaces_are_bit_identical():
    """Each function of the batch namespace (NumPy) and the one-copy namespace (Python floats)
    gives the same bits, row by row, including sums (left to right, also past NumPy's pairwise 8)."""
    rng = np.random.default_rng(3)
    for k in range(1, 12):
        x = rng.normal(0.0, 1.0, (200, k)) * 10.0 ** rng.integers(-8, 8, (200, k))
        y = rng.normal(0.0, 1.0, (200, k))
        for name, args in (("sum", (x,)), ("max", (x,)), ("abs", (x,)), ("square", (x,)),
                           ("multiply", (x, y)), ("vecdot", (x, y))):
            batch = getattr(BATCH, name)(*args)
            one = np.array([getattr(ONE, name)(*(a[i].tolist() for a in args)) for i in range(200)])
            assert batch.tobytes() == one.reshape(batch.shape).tobytes(), name
        loop = np.array([sum(row[1:], row[0]) for row in x.tolist()])  # ((x0 + x1) + x2) + …
        assert BATCH.sum(x).tobytes() == loop.tobytes()
    c = rng.random(50) < 0.5
    a, b = rng.normal(size=50), rng.normal(size=50)
    one = np.array([ONE.where(*v) for v in zip(c, a, b, strict=True)])
    assert BATCH.where(c, a, b).tobytes() == one.tobytes()


class _Upright(PinnedTask):
    """A user's task: a tighter termination (the torso only) and a squared tracking term."""

    def _terminated_theta_limit(self, m):
        xp = m.xp
        torso = m.theta[:, 2] if xp is BATCH else m.theta[2]
        return abs(torso) > self.theta_limit

    def _reward_tracking(self, m):
        xp = m.xp
        return xp.sum(xp.square(m.tracking_error)) * -1.0


@pytest.mark.parametrize("vector", [False, True])
def test_a_swapped_task_sets_the_reward_and_the_termination(vector):
    """task= replaces the reward and the termination without touching the core: the episode with
    a user's task (a torso-only limit, a squared tracking term) ends where that task says, with
    its reason, and its terms are in info and sum to the reward; kwargs and task= both: an error."""
    task = _Upright(theta_limit=0.05, fall_penalty=3.0)
    if vector:
        env = gym.make_vec("Biped5AFC-v0", num_envs=2, task=task, disturbance=None,
                           reset_noise_scale=0.01)
    else:
        env = gym.make("Biped5AFC-v0", task=task, disturbance=None, reset_noise_scale=0.01)
    assert env.unwrapped.task is task
    obs, _ = env.reset(seed=0)
    for _ in range(2000):
        obs, reward, terminated, _, info = env.step(np.zeros((2, 5)) if vector else np.zeros(5))
        total = info["reward_survive"] + info["reward_tracking"] + info["reward_ctrl"]
        np.testing.assert_array_equal(reward, total)
        if np.any(terminated):
            break
    ended = np.flatnonzero(np.atleast_1d(terminated))
    assert len(ended)
    pick = (lambda x: np.asarray(x)[ended]) if vector else (lambda x: np.asarray(x)[None])
    assert np.all(pick(info["termination_reason"]) == "theta_limit")
    assert np.all(pick(info["reward_survive"]) == -3.0)
    theta = pick(obs["theta"])
    assert np.all(np.abs(theta[..., 2]) > 0.05) and np.all(np.abs(theta).max(axis=-1) < np.pi / 2)
    maker = (lambda **kw: gym.make_vec("Biped5AFC-v0", num_envs=2, **kw)) if vector else \
        (lambda **kw: gym.make("Biped5AFC-v0", **kw))
    with pytest.raises(ValueError, match="fall_penalty"):
        maker(task=task, fall_penalty=1.0)
    with pytest.raises(TypeError, match="task"):
        maker(task="strict")


def test_task_parameters_are_validated_by_name():
    for cls, name in ((PinnedTask, "ctrl_cost_weight"), (PinnedTask, "theta_limit"), (WalkTask, "fall_pitch"),
                      (WalkTask, "forward_reward_weight"), (WalkTask, "target_speed")):
        for bad in (-1.0, np.nan, np.inf):
            with pytest.raises(ValueError, match=name):
                cls(**{name: bad})
        with pytest.raises(TypeError, match=name):
            cls(**{name: "big"})
    assert PinnedTask(theta_limit=1) == PinnedTask(theta_limit=1.0)  # frozen, normalised to float
    with pytest.raises(ValueError, match="theta_limit"):
        PinnedTask(theta_limit=0.0)


@pytest.mark.parametrize("env_id", ["Biped5AFC-v0", "Biped5Walk-v0"])
def test_single_and_vector_rewards_are_bit_identical_with_every_weight_on(env_id):
    """One law, one source: copy 0 of the vector env and the single env, every reward weight
    non-zero (a control cost too), give the same reward and terms bit for bit; they sum to it."""
    from controllers import PDController

    kwargs = ({"ctrl_cost_weight": 0.3, "fall_penalty": 2.0, "torque_limit": [100, 200, 300, 150, 120]}
              if env_id == "Biped5AFC-v0" else {"ctrl_cost_weight": 0.7, "forward_reward_weight": 1.3})
    env = gym.make(env_id, **kwargs)
    venv = gym.make_vec(env_id, num_envs=2, **kwargs)
    obs, _ = env.reset(seed=5)
    vobs, _ = venv.reset(seed=5)
    ctrl, vctrl = PDController.from_env(env), PDController.from_env(venv)
    ctrl.reset()
    vctrl.reset()
    terms = env.unwrapped.task.reward_terms
    for _ in range(600):
        obs, reward, terminated, _, info = env.step(ctrl(obs))
        vobs, vreward, vterminated, _, vinfo = venv.step(vctrl(vobs))
        assert reward == vreward[0] and terminated == vterminated[0]
        assert [info[k] for k in terms] == [vinfo[k][0] for k in terms]
        assert reward == pytest.approx(sum(info[k] for k in terms), abs=1e-14)
        if terminated:
            break
