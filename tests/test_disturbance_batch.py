"""The batched vector env's pulse trains against the per-copy path and the single env.

A batch of pulse trains skips evaluating between edges, also when the copies' clocks differ
(copies reset at other times). These tests step the batched vector env next to the same vector
env on the loop backend and Gymnasium's SyncVectorEnv of single envs, ask for exactly equal
observations, rewards, flags and info, and count the pulse evaluations.

Two values are exempt against the single env only, compared to rounding there: the observation
``theta_ddot_meas`` and the info ``cop`` come from matrix products (the accelerometer rows times
a 30 × 5 matrix, the axis torques times a column of A, in ``biped_env.sim.measure``) that BLAS
sums in another order for a batch of rows than for one row, so a vector env and a single env
differ there in the last bits whatever the disturbance. Both are compared exactly against the
loop backend.
"""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
from gymnasium.vector import SyncVectorEnv

import biped_env  # noqa: F401  (registers the env)
from biped_env.disturbances import PulseTrain
from biped_env.sensors import REALISTIC_NOISE
from biped_env.vector import Biped5AFCVectorEnv
from tests.helpers import inline_pd

EPISODE = 90  # steps: truncation too
SEED = 11

PULSES = [
    lambda: PulseTrain(50.0),
    lambda: PulseTrain(30.0, period=0.037, duty=0.3),
    lambda: PulseTrain(-40.0, period=0.023, duty=0.5, start=0.011),
    lambda: PulseTrain(20.0, period=0.05, duty=0.1, axes=(1, 2)),
]
def _cycle(factories, n):
    return [factories[i % len(factories)] for i in range(n)]


# Keys a vector env and a single env may differ in, in the last bits (module doc).
BLAS_SUMS = ("theta_ddot_meas", "cop")


def _same(got, expected, where, close=()):
    """Exact equality of two observations or infos (dicts of arrays; object arrays by element);
    the keys in ``close`` to rounding only."""
    if isinstance(expected, dict):
        assert set(got) == set(expected), f"{where}: keys {sorted(set(got) ^ set(expected))}"
        for key in expected:
            if key in close:
                np.testing.assert_allclose(got[key], expected[key], rtol=1e-12, atol=1e-12,
                                           err_msg=f"{where}[{key}]")
            else:
                _same(got[key], expected[key], f"{where}[{key}]", close)
        return
    expected = np.asarray(expected)
    got = np.asarray(got)
    assert got.shape == expected.shape and got.dtype.kind == expected.dtype.kind, where
    if expected.dtype == object:
        for g, e in zip(got, expected, strict=True):
            if isinstance(e, dict):
                _same(g, e, where, close)
            else:
                assert g == e, f"{where}: {g!r} != {e!r}"
    else:
        assert np.array_equal(got, expected), f"{where}: {got} != {expected}"


def _without_warnings(info):
    """The single env's info less its MuJoCo-warning keys (the vector env has none)."""
    info = {k: v for k, v in info.items() if k not in ("mujoco_warnings", "_mujoco_warnings")}
    if "final_info" in info:
        info["final_info"] = _without_warnings(info["final_info"])
    return info


class Trio:
    """The batched vector env (rollout backend), the same on the loop backend (per-copy
    disturbances) and a SyncVectorEnv of single envs, stepped and reset together and compared."""

    def __init__(self, factories, info_level="full", **kwargs):
        kwargs = {"sensor_noise": REALISTIC_NOISE, "max_episode_steps": EPISODE, **kwargs}
        n = len(factories)
        self.batch, self.loop = (
            Biped5AFCVectorEnv(n, disturbance=[f() for f in factories], backend=backend,
                               info_level=info_level, **kwargs) for backend in ("rollout", "loop"))
        self.sync = SyncVectorEnv([lambda f=f: gym.make("Biped5AFC-v0", disturbance=f(), **kwargs)
                                   for f in factories])
        self.plant = self.batch.plant

    def reset(self, where, **kwargs):
        """Reset all three (same arguments); the batched env's (obs, info)."""
        envs = (self.batch, self.loop, self.sync)
        out_b, out_l, out_s = (env.reset(**copy.deepcopy(kwargs)) for env in envs)
        for k, name in enumerate(("obs", "info")):
            _same(out_b[k], out_l[k], f"{where}: {name} (loop)")
            _same(out_b[k], out_s[k], f"{where}: {name} (single)", BLAS_SUMS)
        return out_b

    def step(self, actions, where):
        """Step all three; the batched env's (obs, reward, terminated, truncated, info)."""
        out_b, out_l, out_s = self.batch.step(actions), self.loop.step(actions), self.sync.step(actions)
        for other, name, close in ((out_l, "loop", ()), (out_s, "single", BLAS_SUMS)):
            _same(out_b[0], other[0], f"{where}: obs ({name})", close)
            for k, what in ((1, "reward"), (2, "terminated"), (3, "truncated")):
                assert np.array_equal(out_b[k], other[k]), f"{where}: {what} ({name})"
            _same(out_b[4], _without_warnings(other[4]), f"{where}: info ({name})", close)
        return out_b

    def twins(self, i):
        """Copy i's disturbance objects: (batched env's, single env's)."""
        return self.batch.sim.disturbances[i], self.sync.envs[i].unwrapped.disturbance

    def close(self):
        for env in (self.batch, self.loop, self.sync):
            env.close()


def _pd(trio, obs):
    """PD actions for every copy."""
    return np.asarray(inline_pd(trio.plant, obs), np.float32)


# ---------------------------------------------------------------------- pulse trains
def _pulse_evaluations(envs):
    """Count the pulse batch's evaluations (calls of PulseBatch.on)."""
    pulses, count = envs.sim._pulses, [0]
    own = pulses.on

    def on(times):
        count[0] += 1
        return own(times)

    pulses.on = on
    return count


def test_pulse_skip_with_staggered_clocks_evaluates_only_at_switches():
    """Copies reset at different times (clocks apart by up to 0.2 s): the pulse batch is
    evaluated only at steps where some copy's pulse switches, and never misses one (both
    backends, against the single envs)."""
    trio = Trio(_cycle(PULSES, 8), max_episode_steps=None)
    obs, _ = trio.reset("reset", seed=SEED)
    resets = {60: 1, 110: 2, 170: 3, 200: 5}  # step: the copy reset there
    for step in range(240):
        if step in resets:
            mask = np.zeros(8, dtype=bool)
            mask[resets[step]] = True
            obs, _ = trio.reset(f"reset_mask at {step}", options={"reset_mask": mask})
        obs = trio.step(_pd(trio, obs), f"step {step}")[0]
    assert np.ptp(trio.batch.sim.times()) > 0.15  # staggered clocks
    counts = {name: _pulse_evaluations(env) for name, env in (("rollout", trio.batch), ("loop", trio.loop))}
    previous, switching = trio.batch.sim.dist.copy(), 0
    for step in range(240, 840):
        obs, _, _, _, info = trio.step(_pd(trio, obs), f"step {step}")
        switching += bool((info["disturbance"] != previous).any())
        previous = info["disturbance"]
    assert switching >= 40  # some copy's pulse switched at these many steps …
    for name, count in counts.items():  # … and the batch looked there only
        assert switching <= count[0] <= switching + 3, (name, count[0], switching)
    trio.close()


def test_pulse_skip_after_desynchronised_autoresets():
    """The issue's repro: a desynchronised controller makes some copies fall and autoreset, so
    their clocks restart while the others run on; the pulse batch must still skip between edges
    (it was evaluated at 980 of the 1000 steps)."""
    from benchmarks.speed import FIT_ENV, _batch_loop

    envs, ctrl, obs = _batch_loop(8, 0, 2.0, "metrics", **FIT_ENV)
    for _ in range(2200):
        obs, *_ = envs.step(ctrl(obs))
    for _ in range(2000):
        ctrl(obs)
    count = _pulse_evaluations(envs)
    ended = 0
    for _ in range(1000):
        obs, _, terminated, _, _ = envs.step(ctrl(obs))
        ended += int(terminated.sum())
    assert ended >= 1 and np.ptp(envs.sim.times()) > 1.0  # copies restarted: clocks apart
    assert count[0] <= 40, count[0]
