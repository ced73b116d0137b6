"""The minimum-jerk reference: exact derivatives and boundary conditions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from biped_env.pinned.env import Biped5AFCEnv
from biped_env.world.references import PAPER_TARGET, MinimumJerk


def _sample(ref, times):
    out = [ref(t) for t in times]
    return tuple(np.array([o[k] for o in out]) for k in range(3))


def test_derivatives_match_central_differences() -> None:
    ref = MinimumJerk(PAPER_TARGET, duration=0.4, start=(0.1, -0.2, 0.0, 0.3, -0.1))
    h = 1e-6
    times = np.linspace(0.01, 0.39, 77)
    theta, theta_dot, theta_ddot = _sample(ref, times)
    plus, minus = _sample(ref, times + h), _sample(ref, times - h)
    np.testing.assert_allclose(theta_dot, (plus[0] - minus[0]) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(theta_ddot, (plus[1] - minus[1]) / (2 * h), atol=1e-4)
    # and the acceleration integrates back to the rate (trapezoid on a fine grid)
    fine = np.linspace(0.0, 0.4, 40001)
    _, rate, acc = _sample(ref, fine)
    steps = 0.5 * (acc[1:] + acc[:-1]) * np.diff(fine)[:, None]
    integral = np.concatenate([np.zeros((1, 5)), np.cumsum(steps, axis=0)])
    np.testing.assert_allclose(integral, rate, atol=1e-7)


def test_boundary_conditions_and_extrema_are_analytic() -> None:
    T, target, start = 0.5, np.array(PAPER_TARGET), np.zeros(5)
    ref = MinimumJerk(target, duration=T)
    for t in (0.0, -1.0, 1e-12):  # starts at rest at the start pose
        theta, rate, acc = ref(t)
        np.testing.assert_allclose(theta, start, atol=1e-30)
        np.testing.assert_allclose(rate, 0.0, atol=1e-20)
        np.testing.assert_allclose(acc, 0.0, atol=1e-9)
    for t in (T, T - 1e-12, 3.0):  # arrives at rest at the target
        theta, rate, acc = ref(t)
        np.testing.assert_allclose(theta, target, atol=1e-12)
        np.testing.assert_allclose(rate, 0.0, atol=1e-9)
        np.testing.assert_allclose(acc, 0.0, atol=1e-8)
    theta, rate, _ = ref(T / 2)  # midpoint: half way, peak rate 15/8·Δ/T
    np.testing.assert_allclose(theta, target / 2, rtol=1e-14)
    np.testing.assert_allclose(rate, 1.875 * target / T, rtol=1e-14)
    t_peak = T * (0.5 - math.sqrt(3) / 6)  # peak acceleration (10/√3)·Δ/T²
    np.testing.assert_allclose(ref(t_peak)[2], 10 / math.sqrt(3) * target / T**2, rtol=1e-12)
    times = np.linspace(0, T, 2001)
    _, _, acc = _sample(ref, times)
    assert np.abs(acc).max(axis=0) == pytest.approx(10 / math.sqrt(3) * target / T**2, rel=1e-5)


def test_env_publishes_it_and_pd_starts_without_a_kick() -> None:
    from controllers import PDController

    ref = MinimumJerk(PAPER_TARGET, duration=0.5)
    env = Biped5AFCEnv(reference=ref, disturbance=None)
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(obs["theta_ref"], 0.0)
    for _ in range(250):
        obs, *_ = env.step(np.zeros(5))
    for key, value in zip(("theta_ref", "theta_dot_ref", "theta_ddot_ref"), ref(env.time), strict=True):
        np.testing.assert_allclose(obs[key], value, atol=1e-12)
    # The step asks the PD for thousands of N·m at t = 0; the smooth move for almost nothing.
    kicks = []
    for reference in (None, ref):
        env = Biped5AFCEnv(reference=reference, disturbance=None)
        obs, _ = env.reset(seed=0)
        kicks.append(np.abs(PDController.from_env(env)(obs)).max())
    assert kicks[0] > 1000.0 and kicks[1] < 1e-9


@pytest.mark.parametrize("bad", [0.0, -1.0, math.inf, "fast", True])
def test_bad_duration_raises(bad) -> None:
    with pytest.raises(ValueError, match="duration"):
        MinimumJerk(PAPER_TARGET, duration=bad)


def test_bad_target_raises() -> None:
    with pytest.raises(ValueError, match="target"):
        MinimumJerk((1.0, 2.0), duration=1.0)


def test_at_times_gives_the_calls_bits() -> None:
    """MinimumJerk.at_times (a batch whose clocks differ) equals one __call__ per time, to the bit,
    before, during and after the move."""
    ref = MinimumJerk(duration=0.7, start=(0.1, -0.2, 0.0, 0.3, 0.05))
    times = np.concatenate([[-0.1, 0.0, 0.7, 0.9], np.random.default_rng(0).uniform(0.0, 0.7, 300),
                            np.arange(0, 1001) * 1e-3])
    table = ref.at_times(times)
    want = np.array([np.concatenate(ref(float(t))) for t in times])
    assert table.shape == (len(times), 15)
    assert table.tobytes() == want.tobytes()


def test_a_batch_with_staggered_clocks_reads_the_single_envs_reference() -> None:
    """Vector copies reset at different times see θ̄ at their own clocks (the at_times path)."""
    from biped_env.pinned.vector import Biped5AFCVectorEnv

    ref = MinimumJerk(duration=0.2)
    env = Biped5AFCVectorEnv(3, reference=ref, autoreset_mode="Disabled")
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.zeros((3, env.single_action_space.shape[0])))
    obs, _ = env.reset(options={"reset_mask": np.array([False, True, False])})
    for _ in range(7):
        obs, *_ = env.step(np.zeros((3, env.single_action_space.shape[0])))
    times = env.sim.times()
    assert times[1] < times[0] == times[2]
    for i, t in enumerate(times.tolist()):
        want = np.concatenate(ref(t))
        got = np.concatenate([obs["theta_ref"][i], obs["theta_dot_ref"][i], obs["theta_ddot_ref"][i]])
        assert got.tobytes() == want.tobytes()


def test_a_subclass_that_overrides_call_is_evaluated_clock_by_clock() -> None:
    from biped_env.world.references import times_evaluator

    class Shifted(MinimumJerk):
        def __call__(self, t):
            return super().__call__(t - 0.1)

    assert times_evaluator(MinimumJerk()) is not None
    assert times_evaluator(Shifted()) is None
