"""The rollout backend's batched disturbances against the per-copy path and the single env.

Sinusoids and band-limited noise (:class:`~biped_env.world.disturbances.SinusoidBatch`,
:class:`~biped_env.world.disturbances.NoiseBatch`) are evaluated for all their copies at once, and a
batch of pulse trains skips evaluating between edges. These tests step the batched vector env
next to the same vector env on the loop backend (every disturbance evaluated copy by copy) and
Gymnasium's SyncVectorEnv of single envs, and ask for exactly equal observations, rewards, flags
and info, across autoresets and ``reset(options={"reset_mask": ...})``, in homogeneous and
mixed batches; they check that the batched paths are taken (the objects' own ``axis_torque`` is
not called) and count the pulse evaluations with staggered clocks.

Two values are exempt against the single env only, compared to rounding there: the observation
``theta_ddot_meas`` and the info ``cop`` come from matrix products (the accelerometer rows times
a 30 × 5 matrix, the axis torques times a column of A, in ``biped_env.sim.measure``) that BLAS
sums in another order for a batch of rows than for one row, so a vector env and a single env
differ there in the last bits whatever the disturbance (they did before these batches too). Both
are compared exactly against the loop backend.
"""

from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import SyncVectorEnv

import biped_env  # noqa: F401  (registers the env)
import biped_env.world.disturbances as disturbances
from biped_env.experiments import Scenario
from biped_env.pinned.vector import Biped5AFCVectorEnv
from biped_env.sim.sensors import REALISTIC_NOISE
from biped_env.world.disturbances import (
    BandLimitedNoise,
    Combined,
    NoiseBatch,
    PulseTrain,
    Sinusoid,
    SinusoidBatch,
    StepDisturbance,
    TorsoPush,
)
from tests.helpers import inline_pd

EPISODE = 90  # steps: truncation too
SEED = 11
# Steps at which some copies are reset through reset(options={"reset_mask": ...}).
MASK_RESETS = (40, 133)


class EnvGeneratorNoise(BandLimitedNoise):
    """Noise that draws from the env's own generator (shared with the sensor noise): it cannot be
    drawn ahead, so the batch leaves it to the per-copy path."""

    def reset(self, rng, dt):
        super().reset(rng, dt)
        self._rng = rng


SINUSOIDS = [
    lambda: Sinusoid(40.0, frequency=20.0),
    lambda: Sinusoid(25.0, frequency=7.3, axes=(0, 2)),
    lambda: Sinusoid(-30.0, frequency=13.0, start=0.021),
    lambda: Sinusoid(60.0, frequency=2.0, axes=(4,)),
]
NOISES = [
    lambda: BandLimitedNoise(30.0, 20.0),
    lambda: BandLimitedNoise(15.0, 3.0, axes=(1, 3)),
    lambda: BandLimitedNoise(45.0, 40.0, start=0.017),
    lambda: BandLimitedNoise(20.0, 5.0),
]
NOISE_SCENARIO = Scenario(disturbance="noise", amplitude=30.0, bandwidth=20.0)
PULSES = [
    lambda: PulseTrain(50.0),
    lambda: PulseTrain(30.0, period=0.037, duty=0.3),
    lambda: PulseTrain(-40.0, period=0.023, duty=0.5, start=0.011),
    lambda: PulseTrain(20.0, period=0.05, duty=0.1, axes=(1, 2)),
]
MIXED = [
    SINUSOIDS[0], lambda: None, PULSES[1], lambda: TorsoPush(300.0, start=0.005, duration=0.01),
    NOISES[0], lambda: NOISE_SCENARIO.make_disturbance(3), SINUSOIDS[2],
    lambda: Combined(PulseTrain(20.0, period=0.03), BandLimitedNoise(10.0, 8.0)),
    NOISES[2], lambda: StepDisturbance(30.0, start=0.01),
]


def _cycle(factories, n):
    return [factories[i % len(factories)] for i in range(n)]


def _seeded(n):
    return [lambda s=s: NOISE_SCENARIO.make_disturbance(s) for s in range(n)]


def _actions(plant, obs, step):
    """PD for every copy; copies 1 and 5 slammed to the torque limit now and then, so that they
    fall and autoreset at their own times (staggered clocks)."""
    a = np.asarray(inline_pd(plant, obs), dtype=np.float32)
    if step % 37 >= 12:
        a[1] = 1e4
    if len(a) > 5 and step % 53 >= 30:
        a[5] = -1e4
    return a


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


def _compare(factories, steps=220, **kwargs):
    """Step the three envs side by side (:class:`Trio`), with masked resets at
    :data:`MASK_RESETS`; returns (the batched env, partial autoresets, masked resets)."""
    n = len(factories)
    trio = Trio(factories, **kwargs)
    obs, _ = trio.reset("reset", seed=SEED)
    partial = masked = 0
    for step in range(steps):
        if step in MASK_RESETS:
            mask = np.zeros(n, dtype=bool)
            mask[step % 3:: 3] = True
            obs, _ = trio.reset(f"reset_mask at {step}", options={"reset_mask": mask})
            masked += 1
        obs, _, terminated, truncated, _ = trio.step(_actions(trio.plant, obs, step), f"step {step}")
        done = terminated | truncated
        partial += bool(done.any() and not done.all())
    trio.close()
    return trio.batch, partial, masked


def _count_calls(envs):
    """Count the calls of every disturbance object's own axis_torque (instance attributes)."""
    counts = {}
    for i, d in enumerate(envs.sim.disturbances):
        if d is None:
            continue
        counts[i] = 0

        def counted(t, _own=d.axis_torque, _i=i):
            counts[_i] += 1
            return _own(t)

        d.axis_torque = counted
    return counts


def _batched_copies(envs):
    """{batch class: copies} of the env's disturbance batches."""
    return {type(batch): copies.tolist() for batch, copies in envs.sim._batches}


# ---------------------------------------------------------------------- the batches alone
def test_sinusoid_batch_is_axis_torque_at_many_times():
    """Every copy's row is its object's axis_torque, bit for bit, at random times (before the
    starts too), all copies and subsets."""
    objects = [f() for f in SINUSOIDS] + [Sinusoid(33.0, frequency=151.7, start=0.5)]
    batch, rng = SinusoidBatch(objects), np.random.default_rng(0)
    out = np.empty((len(objects), 5))
    for _ in range(2000):
        times = rng.uniform(0.0, 20.0, len(objects))
        batch.advance(times, out)
        for row, d, t in zip(out, objects, times.tolist(), strict=True):
            assert np.array_equal(row, d.axis_torque(t)), t
        rows = np.flatnonzero(rng.random(len(objects)) < 0.5)
        part = np.empty((len(rows), 5))
        batch.advance_rows(rows, times[rows], part)
        assert np.array_equal(part, out[rows])


def test_noise_batch_is_axis_torque_under_random_call_patterns():
    """A NoiseBatch of objects against twins stepped by their own axis_torque: all copies or
    some stepping, direct calls on the batch's objects, resets, pickling, refills (blocks of
    7 steps) in random order; the torques are the twins', bit for bit."""
    def make():
        return ([BandLimitedNoise(30.0, 20.0), BandLimitedNoise(15.0, 3.0, axes=(1, 3), start=0.01)]
                + [NOISE_SCENARIO.make_disturbance(s) for s in range(3)])

    mine, twins, k, dt = make(), make(), 5, 0.001
    for i, (d, twin) in enumerate(zip(mine, twins, strict=True)):
        d.reset(np.random.default_rng(i), dt)
        twin.reset(np.random.default_rng(i), dt)
    batch, rng = NoiseBatch(mine, steps=7), np.random.default_rng(1)
    clock = np.zeros(k)
    for _ in range(1500):
        op = rng.choice(["all", "all", "all", "some", "direct", "reset", "pickle"])
        if op == "all":
            out = np.empty((k, 5))
            batch.advance(clock, out)
            for i in range(k):
                assert np.array_equal(out[i], twins[i].axis_torque(clock[i])), (op, i)
            clock += dt
        elif op == "some":
            rows = np.flatnonzero(rng.random(k) < 0.6)
            out = np.empty((len(rows), 5))
            batch.advance_rows(rows, clock[rows], out)
            for j, i in enumerate(rows.tolist()):
                assert np.array_equal(out[j], twins[i].axis_torque(clock[i])), (op, i)
            clock[rows] += dt
        elif op == "direct":
            i = int(rng.integers(k))
            assert np.array_equal(mine[i].axis_torque(clock[i]), twins[i].axis_torque(clock[i]))
            clock[i] += dt
        elif op == "reset":
            i, seed = int(rng.integers(k)), int(rng.integers(100))
            batch.release(i)
            mine[i].reset(np.random.default_rng(seed), dt)
            twins[i].reset(np.random.default_rng(seed), dt)
            batch.refresh(i)
            clock[i] = 0.0
        else:
            batch, mine = pickle.loads(pickle.dumps((batch, mine)))
            assert all(d._lender is None for d in mine)


# ---------------------------------------------------------------------- homogeneous batches
@pytest.mark.parametrize("factories", [
    pytest.param(_cycle(SINUSOIDS, 8), id="sinusoid"),
    pytest.param(_cycle(NOISES, 8), id="noise"),
    pytest.param(_seeded(8), id="seeded_noise"),
])
def test_batched_disturbance_matches_single_envs(factories):
    batch, partial, masked = _compare(factories)
    assert partial >= 3 and masked == 2  # autoresets at staggered times, and masked resets
    kind = type(batch.sim._whole)
    assert kind in (SinusoidBatch, NoiseBatch)
    assert _batched_copies(batch) == {kind: list(range(8))} and batch.sim._loose == []


@pytest.mark.parametrize("steps", [7, None])  # blocks of 7 steps: refills all the time
def test_noise_blocks_refill_and_rewind_exactly(monkeypatch, steps):
    if steps is not None:
        monkeypatch.setattr(disturbances, "_NOISE_STEPS", steps)
    batch, partial, _ = _compare(_cycle(NOISES, 6) + _seeded(2), steps=300)
    assert partial >= 3
    assert batch.sim._whole.steps == (steps or disturbances._NOISE_STEPS)


def test_batched_paths_do_not_call_the_objects():
    """The point of the batches: no per-copy axis_torque for batched copies; loose ones keep theirs."""
    trio = Trio(MIXED)
    batch = trio.batch
    counts = _count_calls(batch)
    obs, _ = trio.reset("reset", seed=SEED)
    for step in range(60):
        obs = trio.step(_actions(trio.plant, obs, step), f"step {step}")[0]
    assert _batched_copies(batch) == {SinusoidBatch: [0, 6], NoiseBatch: [4, 5, 8]}
    assert batch.sim._loose == [2, 3, 7, 9]
    assert all(counts[i] == 0 for i in (0, 4, 5, 6, 8)), counts
    assert counts[7] >= 55 and counts[2] >= 3, counts  # combined: every step; pulses: at edges
    trio.close()


# ---------------------------------------------------------------------- mixed batches
def test_mixed_batch_matches_single_envs():
    batch, partial, masked = _compare(MIXED)
    assert partial >= 3 and masked == 2
    assert batch.sim._whole is None


def test_noise_on_the_env_generator_falls_back_per_copy():
    """A noise that shares the env's generator (with the sensor noise) is taken out of its batch
    at its reset, and still matches."""
    factories = [NOISES[0], EnvGeneratorNoise, NOISES[1], Sinusoid]
    batch, _, _ = _compare(factories, steps=160)
    assert _batched_copies(batch) == {SinusoidBatch: [3], NoiseBatch: [0, 2]}
    assert batch.sim._loose == [1]


# ---------------------------------------------------------------------- the objects themselves
def test_objects_continue_their_own_sequence_after_batched_steps(monkeypatch):
    """After batched steps (mid-block), an object's own axis_torque gives what the single env's
    object gives; the env then takes the copy on again and still matches."""
    monkeypatch.setattr(disturbances, "_NOISE_STEPS", 16)
    trio = Trio(_cycle(NOISES, 3) + _seeded(2), max_episode_steps=None)
    obs, _ = trio.reset("reset", seed=SEED)
    for step in range(45):
        obs = trio.step(_pd(trio, obs), f"step {step}")[0]
    assert trio.batch.sim._whole._p % 16 != 0  # mid-block
    for i in range(5):
        mine, twin = trio.twins(i)
        assert mine._lender is not None and twin._lender is None
        for t in (0.5, 0.501, 0.502):
            assert np.array_equal(mine.axis_torque(t), twin.axis_torque(t)), (i, t)
            trio.loop.sim.disturbances[i].axis_torque(t)  # (the loop env's objects alike)
        assert mine._lender is None
    for step in range(45, 90):
        obs = trio.step(_pd(trio, obs), f"step {step}")[0]
    assert all(d._lender is not None for d in trio.batch.sim.disturbances)  # taken on again
    trio.close()


@pytest.mark.parametrize("clone", ["pickle", "deepcopy"])
def test_copies_of_a_batched_env_continue_identically(monkeypatch, clone):
    monkeypatch.setattr(disturbances, "_NOISE_STEPS", 16)
    trio = Trio(_cycle(NOISES, 4) + _cycle(SINUSOIDS, 2) + [PULSES[1], lambda: None])
    obs, _ = trio.reset("reset", seed=SEED)
    for step in range(50):
        obs = trio.step(_actions(trio.plant, obs, step), f"step {step}")[0]
    twin = pickle.loads(pickle.dumps(trio.batch)) if clone == "pickle" else copy.deepcopy(trio.batch)
    for step in range(50, 150):
        actions = _actions(trio.plant, obs, step)
        out_t = twin.step(actions)
        out_b = trio.step(actions, f"step {step}")
        obs = out_b[0]
        _same(out_t[0], out_b[0], f"{clone} step {step}: obs")
        _same(out_t[4], out_b[4], f"{clone} step {step}: info")
        assert np.array_equal(out_t[1], out_b[1]) and np.array_equal(out_t[2], out_b[2])
    trio.close()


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
