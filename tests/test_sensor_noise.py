"""The sensor chain's pre-drawn noise is the stream of drawing per reading, number for number.

:class:`biped_env.sim.sensors.SensorChain` draws each copy's Gaussian noise in blocks. These tests hold
it against :class:`ReferenceChain`, the chain as it was before (one ``standard_normal`` per copy,
per sensor, per reading), bit for bit: directly under random call patterns (batch sizes, rows
measured alone, copies skipping steps, resets with reset draws between episodes, generators
swapped, pickling mid-block, refills with and without a carried-over rest), and end to end in the
vector, single, walking and sweep envs with the reference chain swapped in. Any change to a copy's
random stream fails them.
"""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest
from gymnasium.utils import seeding

import biped_env.pinned.core as core
import biped_env.sim.sensors as sensors
import biped_env.walking.core as walking
from biped_env.pinned.env import Biped5AFCEnv
from biped_env.pinned.vector import Biped5AFCVectorEnv
from biped_env.sim.sensors import REALISTIC_NOISE, SensorChain, SensorConfig
from biped_env.world.disturbances import BandLimitedNoise, Combined, PulseTrain
from tests._reliability import assert_same_step, pd_action

DT = 0.001  # s, control period
N_ACCEL = 30  # accelerometer readings per copy (10 sites × 3 axes)
# Every noise on (encoder angles too, which REALISTIC_NOISE leaves off), filter and quanta too.
ALL_NOISE = SensorConfig(accel_noise=0.1, accel_bandwidth=200.0, accel_resolution=0.01,
                         current_noise=0.02, current_resolution=0.05, encoder_noise=1e-3,
                         encoder_resolution=2 * math.pi / 4096, encoder_rate_noise=0.01)


def _reference_noise(x: np.ndarray, std: float, rngs) -> None:
    """The noise as drawn before the blocks: row r += std · rngs[r].standard_normal(row shape)."""
    if std > 0.0:
        for row, rng in zip(x, rngs, strict=True):
            row += std * rng.standard_normal(row.shape)


def _reference_quantize(x: np.ndarray, resolution: float | None) -> None:
    """x ← resolution · round(x / resolution) in place (halves to even), in numpy."""
    if resolution is not None:
        np.divide(x, resolution, out=x)
        np.rint(x, out=x)
        np.multiply(x, resolution, out=x)


class ReferenceChain(SensorChain):
    """The sensor chain drawing per reading (the implementation the blocks replace), its noise,
    low-pass and quanta in numpy: an independent derivation of the kernel's law
    (:func:`biped_env.sim.kernels.sensor_chain`)."""

    def reset(self, i: int) -> None:
        self._accel_state[i] = 0.0
        self._primed[i] = False

    def sync(self, i: int | None = None) -> None:
        pass  # nothing is drawn ahead

    def process(self, *args) -> bool:
        return False  # sensor by sensor, below

    def accelerometer(self, x, rngs, rows) -> None:
        _reference_noise(x, self.config.accel_noise, rngs)
        if self._beta is not None:
            state, primed = self._accel_state[rows], self._primed[rows]
            if not primed.all():
                state[~primed] = x[~primed]
                self._primed[rows] = True
            state += self._beta * (x - state)  # y ← y + β(x − y)
            x[:] = state
        _reference_quantize(x, self.config.accel_resolution)

    def current(self, x, rngs, rows=None) -> None:
        _reference_noise(x, self.config.current_noise, rngs)
        _reference_quantize(x, self.config.current_resolution)

    def encoder(self, theta, theta_dot, rngs, rows=None) -> None:
        cfg = self.config
        _reference_noise(theta, cfg.encoder_noise, rngs)
        _reference_quantize(theta, cfg.encoder_resolution)
        _reference_noise(theta_dot, cfg.encoder_rate_noise, rngs)


def _gens(n: int, seed: int) -> list[np.random.Generator]:
    """Copy i's generator as the vector env makes it for reset(seed=seed)."""
    return [seeding.np_random(seed + i)[0] for i in range(n)]


def _states(gens) -> list[dict]:
    return [g.bit_generator.state for g in gens]


class _Twin:
    """The chain under test and the reference chain, each with its own copies of the generators,
    fed the same readings; every processed reading is compared bit for bit."""

    def __init__(self, n: int, config: SensorConfig, seed: int) -> None:
        self.n = n
        self.chain = SensorChain(config, DT, (n, N_ACCEL))
        self.ref = ReferenceChain(config, DT, (n, N_ACCEL))
        self.gens, self.ref_gens = _gens(n, seed), _gens(n, seed)
        self.raw = np.random.default_rng(seed + 1000)  # the "physics": readings to process
        self.step_count = 0

    def _readings(self, m: int) -> list[np.ndarray]:
        return [self.raw.normal(size=(m, 5)), self.raw.normal(size=(m, 5)),
                self.raw.normal(size=(m, N_ACCEL)), self.raw.normal(size=(m, 5))]

    def _measure(self, chain, gens, rows: slice, readings, row_index: bool, walk_style: bool) -> list:
        theta, rate, accel, cur = (r.copy() for r in readings)
        r = rows.indices(self.n)
        rngs = gens[r[0]: r[1]]
        if walk_style:  # as WalkSim: one row, a one-element list, rows only for the accelerometer
            chain.encoder(theta, rate, [rngs[0]])
            chain.accelerometer(accel, [rngs[0]], rows)
            chain.current(cur, [rngs[0]])
        elif row_index:
            chain.encoder(theta, rate, rngs, rows=rows)
            chain.accelerometer(accel, rngs, rows)
            chain.current(cur, rngs, rows=rows)
        else:  # as Measurement._measure: rows known to the accelerometer only
            chain.encoder(theta, rate, rngs)
            chain.accelerometer(accel, rngs, rows)
            chain.current(cur, rngs)
        return [theta, rate, accel, cur]

    def measure(self, rows: slice, row_index: bool = False, walk_style: bool = False) -> None:
        """Process one reading of copies ``rows`` in both chains and compare."""
        m = len(range(*rows.indices(self.n)))
        readings = self._readings(m)
        got = self._measure(self.chain, self.gens, rows, readings, row_index, walk_style)
        want = self._measure(self.ref, self.ref_gens, rows, readings, row_index, walk_style)
        for name, g, w in zip(("theta", "theta_dot", "accel", "current"), got, want, strict=True):
            assert g.tobytes() == w.tobytes(), f"{name} of rows {rows} differs at step {self.step_count}"

    def step(self, plan: np.random.Generator, skip_rate: float, alone_rate: float) -> None:
        """One control period: every copy in one call, or (some skipped) the rest one by one."""
        self.step_count += 1
        skipped = plan.random(self.n) < skip_rate
        if not skipped.any() and plan.random() >= alone_rate:
            self.measure(slice(None), row_index=bool(plan.integers(2)))
            return
        for i in np.flatnonzero(~skipped).tolist():
            self.measure(slice(i, i + 1), row_index=bool(plan.integers(2)),
                         walk_style=bool(plan.integers(2)))

    def reset(self, i: int, new_seed: int | None = None) -> None:
        """Reset copy i as BipedSim.reset does (chain first, then reset draws from its generator),
        optionally with a freshly seeded generator; the reset draws must agree."""
        if new_seed is not None:
            self.gens[i] = seeding.np_random(new_seed)[0]
            self.ref_gens[i] = seeding.np_random(new_seed)[0]
        self.chain.reset(i)
        self.ref.reset(i)
        got, want = self.gens[i].uniform(-0.01, 0.01, 5), self.ref_gens[i].uniform(-0.01, 0.01, 5)
        assert got.tobytes() == want.tobytes(), f"reset draws of copy {i} differ"
        self.measure(slice(i, i + 1), walk_style=True)  # the reset's own measurement

    def assert_generators_in_step(self) -> None:
        self.chain.sync()
        assert _states(self.gens) == _states(self.ref_gens)


def _run(twin: _Twin, plan: np.random.Generator, steps: int, skip_rate: float, alone_rate: float,
         reset_rate: float) -> None:
    for _ in range(steps):
        twin.step(plan, skip_rate, alone_rate)
        if plan.random() < reset_rate:
            i = int(plan.integers(twin.n))
            twin.reset(i, new_seed=int(plan.integers(1000)) if plan.random() < 0.3 else None)


@pytest.fixture(params=[4096, 97, 45], ids=lambda b: f"block{b}")
def block(request, monkeypatch):
    """The production block, and small ones: 97 normals leaves a rest carried over at most
    refills; 45 is just over one reading's widest sensor (30) plus a little, so calls straddle it."""
    monkeypatch.setattr(sensors, "_BLOCK", request.param)
    return request.param


@pytest.mark.parametrize("n", [1, 2, 7, 33])
@pytest.mark.parametrize("config", [REALISTIC_NOISE, ALL_NOISE], ids=["realistic", "all"])
def test_stream_matches_per_reading_drawing_in_lockstep(block, n, config):
    """Every copy measured every step, across many refills; generators end where they would."""
    twin = _Twin(n, config, seed=11)
    _run(twin, np.random.default_rng(n), steps=250, skip_rate=0.0, alone_rate=0.0, reset_rate=0.0)
    twin.assert_generators_in_step()


def test_many_copies_get_shorter_blocks_and_the_same_stream():
    """Beyond 512 copies the blocks shrink (16 MiB in all); refills come sooner, numbers do not change."""
    twin = _Twin(1100, ALL_NOISE, seed=1)
    assert twin.chain._size < sensors._BLOCK
    plan = np.random.default_rng(2)
    _run(twin, plan, steps=60, skip_rate=0.0, alone_rate=0.0, reset_rate=0.0)  # 45 normals a step
    twin.step(plan, skip_rate=0.01, alone_rate=0.0)
    twin.assert_generators_in_step()


@pytest.mark.parametrize("n", [1, 3, 8])
def test_stream_with_skips_rows_alone_resets_and_new_generators(block, n):
    """Copies skipping steps (diverged, resetting), rows measured alone with and without their
    index, copies out of step in a batch call, resets (reset draws after the chain's reset) and
    generators replaced at reset."""
    twin = _Twin(n, ALL_NOISE, seed=5)
    _run(twin, np.random.default_rng(100 + n), steps=300, skip_rate=0.15, alone_rate=0.2,
         reset_rate=0.05)
    twin.assert_generators_in_step()


@pytest.mark.parametrize("copier", ["pickle", "deepcopy"])
def test_pickling_mid_block_continues_the_stream(block, copier):
    """The chain and its generators copied together mid-block (mid-rest too): the copy continues
    the stream and leaves the original's alone."""
    twin = _Twin(4, ALL_NOISE, seed=21)
    plan = np.random.default_rng(3)
    _run(twin, plan, steps=37, skip_rate=0.2, alone_rate=0.3, reset_rate=0.05)
    original = copy.deepcopy(twin.__dict__)  # a twin that is never copied
    if copier == "pickle":
        clone_chain, clone_gens = pickle.loads(pickle.dumps((twin.chain, twin.gens)))
    else:
        clone_chain, clone_gens = copy.deepcopy((twin.chain, twin.gens))
    assert clone_chain._block is not twin.chain._block
    clone = _Twin.__new__(_Twin)
    clone.__dict__.update(copy.deepcopy(original))
    clone.chain, clone.gens = clone_chain, clone_gens
    untouched = _Twin.__new__(_Twin)
    untouched.__dict__.update(original)
    for t in (clone, twin, untouched):
        _run(t, np.random.default_rng(4), steps=150, skip_rate=0.2, alone_rate=0.3, reset_rate=0.05)
        t.assert_generators_in_step()
    for a, b in zip(clone.gens, untouched.gens, strict=True):
        assert a.bit_generator.state == b.bit_generator.state


def test_a_generator_given_to_two_rows_is_drawn_in_row_order(block):
    """Not a use the envs make, but the stream stays the reference's: rows sharing a generator
    take its numbers in row order."""
    twin = _Twin(3, ALL_NOISE, seed=2)
    twin.gens[2], twin.ref_gens[2] = twin.gens[0], twin.ref_gens[0]
    _run(twin, np.random.default_rng(9), steps=60, skip_rate=0.1, alone_rate=0.3, reset_rate=0.0)
    twin.assert_generators_in_step()


def test_sequential_fill_is_what_the_blocks_rely_on():
    """numpy's Generator.standard_normal fills an array from the bit stream in order, so one block
    equals the concatenation of the draws it replaces, and leaves the generator in the same state."""
    plan = np.random.default_rng(0)
    for seed in range(5):
        a, b = seeding.np_random(seed)[0], seeding.np_random(seed)[0]
        sizes = plan.integers(1, 40, 400)
        block = np.empty(int(sizes.sum()))
        a.standard_normal(out=block)
        parts = np.concatenate([b.standard_normal(int(s)) for s in sizes])
        assert block.tobytes() == parts.tobytes()
        assert a.bit_generator.state == b.bit_generator.state


def test_ideal_sensors_draw_nothing():
    chain = SensorChain(SensorConfig(encoder_resolution=0.01), DT, (2, N_ACCEL))
    gens = _gens(2, 0)
    before = _states(gens)
    x = np.ones((2, 5))
    chain.encoder(x, x.copy(), gens)
    chain.current(x, gens)
    chain.accelerometer(np.ones((2, N_ACCEL)), gens, slice(None))
    assert _states(gens) == before and chain._block is None


# ------------------------------------------------------------------ end to end
@pytest.fixture
def reference_chain(monkeypatch):
    """Build the next sims with the per-reading chain."""
    def use():
        monkeypatch.setattr(core, "SensorChain", ReferenceChain)
        monkeypatch.setattr(walking, "SensorChain", ReferenceChain)
    return use


def _vector_run(n: int, backend: str, steps: int = 260) -> tuple[list, list]:
    disturbances = [Combined(PulseTrain(20.0), BandLimitedNoise(10.0)) for _ in range(n)]
    env = Biped5AFCVectorEnv(n, backend=backend, sensor_noise=ALL_NOISE, reset_noise_scale=0.02,
                             disturbance=disturbances, max_episode_steps=90)
    obs, _ = env.reset(seed=8)
    out = []
    for k in range(steps):
        a = np.asarray(pd_action(env.plant, obs))
        if k % 41 >= 25:  # copy 1 falls now and then: the others are measured alone, it resets alone
            a[1 % n] = 3e3
        obs, reward, terminated, truncated, info = env.step(a)
        out.append((obs, reward, terminated, truncated))
    env.sim.sensors.sync()
    return out, _states(env._rngs)


@pytest.mark.parametrize("backend", ["loop", "rollout"])
@pytest.mark.parametrize("n", [1, 4])
def test_vector_env_matches_the_per_reading_chain(reference_chain, backend, n):
    """Partial autoresets (reset draws after an episode of pre-drawn noise), copies falling and
    being measured alone, a new episode every 90 steps: observations, rewards and the generators."""
    got, got_states = _vector_run(n, backend)
    reference_chain()
    want, want_states = _vector_run(n, backend)
    for k, (g, w) in enumerate(zip(got, want, strict=True)):
        for a, b in zip(g, w, strict=True):
            if isinstance(a, dict):
                assert a.keys() == b.keys() and all(a[key].tobytes() == b[key].tobytes() for key in a), k
            else:
                assert a.tobytes() == b.tobytes(), k
    assert got_states == want_states


def _single_run(copier=None) -> list:
    env = Biped5AFCEnv(sensor_noise=REALISTIC_NOISE, reset_noise_scale=0.02, control_period=0.002)
    obs, _ = env.reset(seed=4)
    out = []
    for k in range(700):
        if copier is not None and k == 150:  # mid-block
            env = copier(env)
        r = env.step(pd_action(env.plant, obs) if k % 300 < 200 else np.full(5, 2e3))
        out.append(r)
        obs = r[0]
        if r[2] or r[3]:
            r = env.reset()  # the same generator: its reset draws follow the episode's noise
            out.append(r)
            obs = r[0]
    return out


@pytest.mark.parametrize("copier", [None, copy.deepcopy, lambda e: pickle.loads(pickle.dumps(e))],
                         ids=["plain", "deepcopy", "pickle"])
def test_single_env_matches_the_per_reading_chain(reference_chain, copier):
    got = _single_run(copier)
    reference_chain()
    want = _single_run()
    assert len(got) == len(want)
    for k, (a, b) in enumerate(zip(got, want, strict=True)):
        assert_same_step(a, b, k)


def _walk_run(n: int) -> list:
    from biped_env.walking.env import Biped5WalkEnv
    from biped_env.walking.vector import Biped5WalkVectorEnv
    from controllers import AFCCAController

    if n == 1:
        env = Biped5WalkEnv(sensor_noise=REALISTIC_NOISE, reset_noise_scale=0.01)
    else:
        env = Biped5WalkVectorEnv(n, sensor_noise=REALISTIC_NOISE, reset_noise_scale=0.01,
                                  max_episode_steps=250)
    ctrl = AFCCAController.from_env(env)
    obs, _ = env.reset(seed=6)
    ctrl.reset()
    out = []
    for k in range(600):
        a = np.asarray(ctrl(obs))
        if n == 1 and k % 300 >= 260:  # fall, then reset with the same generator
            a = np.full_like(a, 150.0)
        obs, reward, terminated, truncated, _ = env.step(a)
        out.append([np.ascontiguousarray(v).tobytes() for v in obs.values()] + [np.asarray(reward).tobytes()])
        if n == 1 and (terminated or truncated):
            obs, _ = env.reset()
            ctrl.reset()
    return out


@pytest.mark.parametrize("n", [1, 3])
def test_walking_envs_match_the_per_reading_chain(reference_chain, n):
    got = _walk_run(n)
    reference_chain()
    assert got == _walk_run(n)


def test_sweep_batch_matches_the_per_reading_chain(reference_chain):
    """An atlas-like batch (3 × realistic noise, RABBIT-class motors: some copies fall, the rest
    are measured alone) gives the same records."""
    from biped_env.experiments import Scenario
    from biped_env.experiments.episode import simulate

    def batch():
        scen = Scenario(name="pulses", disturbance="paper", amplitude=50.0, noise=3.0, duration=0.8,
                        actuators="rabbit", reference="minimum_jerk", reference_duration=1.0,
                        plant_mass_scale=0.7, env=(("reset_noise_scale", 0.01),))
        params = [{"k_in": k, "filter_tau": 0.01} for k in (0.03, 0.3, 1.0, 4.0)]
        out = simulate("afc", params, scen, [scen.make_disturbance(s) for s in (0, 1, 2, 0)], [0, 1, 2, 3])
        return out.error.tobytes(), out.torque.tobytes(), out.ended.tolist()

    got = batch()
    reference_chain()
    assert got == batch()
