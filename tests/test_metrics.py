"""ATE and the other tracking metrics (biped_env.metrics) on signals with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from biped_env import metrics


def test_ate_is_mean_over_time_and_axes_of_abs_error() -> None:
    error = np.zeros((4, 5))
    error[:, 0] = [1.0, -1.0, 1.0, -1.0]  # |e| = 1 on axis 1 only
    error[:, 4] = -0.5
    assert metrics.ate(error) == pytest.approx((1.0 + 0.5) / 5)
    np.testing.assert_allclose(metrics.ate_per_axis(error), [1.0, 0.0, 0.0, 0.0, 0.5])
    assert metrics.rmse(error) == pytest.approx(math.sqrt((1.0 + 0.25) / 5))
    np.testing.assert_allclose(metrics.rmse_per_axis(error), [1.0, 0, 0, 0, 0.5])


def test_batch_dimension_gives_per_run_values() -> None:
    rng = np.random.default_rng(0)
    runs = rng.normal(size=(3, 50, 5))  # 3 runs
    stacked = np.moveaxis(runs, 0, 1)  # (T, N, 5)
    np.testing.assert_allclose(metrics.ate(stacked), [metrics.ate(r) for r in runs], rtol=1e-14)
    np.testing.assert_allclose(metrics.rmse(stacked), [metrics.rmse(r) for r in runs], rtol=1e-14)
    t = np.linspace(0, 1, 50)
    np.testing.assert_allclose(metrics.max_error_after(t, stacked, 0.5),
                               [metrics.max_error_after(t, r, 0.5) for r in runs])
    step = np.ones(5)
    np.testing.assert_allclose(metrics.settling_time(t, stacked, step, band=2.0),
                               [metrics.settling_time(t, r, step, band=2.0) for r in runs])


def test_max_error_after_excludes_earlier_samples() -> None:
    t = np.linspace(0.0, 2.0, 2001)
    error = np.zeros((2001, 5))
    error[t <= 0.54, 2] = 5.0  # large, but not after 0.54 s
    error[t > 1.0, 3] = -0.01
    assert metrics.max_error_after(t, error, 0.54) == pytest.approx(0.01)
    np.testing.assert_allclose(metrics.max_error_after(t, error, 0.54, per_axis=True), [0, 0, 0, 0.01, 0])
    with pytest.raises(ValueError, match="t0"):
        metrics.max_error_after(t, error, 3.0)


def test_settling_time_of_exponential_matches_analytic() -> None:
    """e = s·exp(−t/τ) enters the band b·s at t = τ·ln(1/b)."""
    dt, tau = 1e-4, 0.05
    t = np.arange(0, 1.0 + dt / 2, dt)
    step = np.array([0.385, 0.37, 0.1, 0.26, 0.05])
    error = step * np.exp(-t / tau)[:, None]
    for band in (metrics.STANDARD_BAND, metrics.PAPER_BAND):
        expected = tau * math.log(1 / band)
        np.testing.assert_allclose(metrics.settling_time(t, error, step, band), expected, atol=dt)


def test_settling_time_nan_when_not_settled_and_until_window() -> None:
    t = np.linspace(0.0, 2.0, 201)
    error = np.zeros((201, 5))
    error[t < 0.3] = 1.0
    error[(t >= 1.0) & (t < 1.1), 0] = 1.0  # a later kick on axis 1
    error[-1, 4] = 1.0  # axis 5 outside the band at the end
    st = metrics.settling_time(t, error, np.ones(5), band=0.02)
    assert st[0] == pytest.approx(1.1) and st[1] == pytest.approx(0.3) and math.isnan(st[4])
    st_early = metrics.settling_time(t, error, np.ones(5), band=0.02, until=0.5)
    np.testing.assert_allclose(st_early, 0.3)
    with pytest.raises(ValueError, match="band"):
        metrics.settling_time(t, error, np.ones(5), band=0.0)


def test_control_effort_of_constant_torque() -> None:
    t = np.arange(1001) * 1e-3
    torque = np.tile([3.0, -4.0, 0.0, 0.0, 0.0], (1001, 1))
    effort = metrics.control_effort(t, torque)
    assert effort["peak_torque"] == pytest.approx(4.0)
    assert effort["rms_torque"] == pytest.approx(math.sqrt(25.0 / 5))
    assert effort["integral_torque_sq"] == pytest.approx(25.0 * 1001 * 1e-3)
    np.testing.assert_allclose(effort["rms_torque_per_joint"], [3, 4, 0, 0, 0])


def test_summarize_is_json_ready() -> None:
    import json

    t = np.arange(2001) * 1e-3
    step = np.array([0.385, 0.37, 0.1, 0.26, 0.05])
    error = step * np.exp(-30 * t)[:, None]
    out = metrics.summarize(t, error, step, np.ones((2000, 5)))
    json.dumps(out)  # no NaN objects, no arrays
    assert out["ate"] == metrics.ate(error[1:])  # the control steps: the t = 0 sample is not one
    assert out["settling_time_2pct"][0] == pytest.approx(math.log(50) / 30, abs=1e-3)
    assert out["final_error_percent_of_step"][0] == pytest.approx(100 * math.exp(-60), abs=1e-12)


@pytest.mark.parametrize("bad", [np.zeros(5), np.zeros((0, 5))])
def test_bad_error_shapes_raise(bad) -> None:
    with pytest.raises(ValueError, match="error"):
        metrics.ate(bad)


def test_time_shape_must_match() -> None:
    with pytest.raises(ValueError, match="time"):
        metrics.max_error_after(np.zeros(3), np.zeros((4, 5)))


# ---------------------------------------------------------------- disturbance-rejection metrics
def test_disturbance_induced_error_is_zero_without_a_disturbance() -> None:
    """Two runs of the same controller, seed and settings, neither disturbed: exactly 0."""
    from biped_env.pinned.env import Biped5AFCEnv
    from controllers import AFCCAController

    thetas = []
    for _ in range(2):
        env = Biped5AFCEnv(disturbance=None, sensor_noise={"encoder_noise": 1e-4})
        ctrl = AFCCAController.from_env(env)
        obs, _ = env.reset(seed=3)
        run = []
        for _ in range(300):
            obs, *_ = env.step(ctrl(obs))
            run.append(env.true_state()[0])
        thetas.append(np.array(run))
    assert metrics.disturbance_induced_error(thetas[0], thetas[1]) == 0.0
    # ... and positive once one of them is disturbed
    shifted = thetas[1] + np.array([0.0, 0.0, 0.01, 0.0, 0.0])
    assert metrics.disturbance_induced_error(thetas[0], shifted) == pytest.approx(0.01 / 5)


def test_disturbance_induced_error_batched_and_shape_checked() -> None:
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(50, 3, 5)), rng.normal(size=(50, 3, 5))
    np.testing.assert_allclose(metrics.disturbance_induced_error(a, b),
                               [metrics.ate(a[:, i] - b[:, i]) for i in range(3)])
    with pytest.raises(ValueError, match="theta_undisturbed"):
        metrics.disturbance_induced_error(a, b[:-1])


def test_ate_after_uses_only_late_samples() -> None:
    t = np.arange(11) * 0.1
    error = np.zeros((11, 5))
    error[:5] = 1.0  # t < 0.5
    error[5:, 1] = 0.5
    assert metrics.ate_after(t, error, 0.5) == pytest.approx(0.1)
    assert metrics.ate_after(t, error, 0.0) == pytest.approx(metrics.ate(error))
    with pytest.raises(ValueError, match="t0"):
        metrics.ate_after(t, error, 2.0)


def test_pulse_windows_of_the_paper_pulses() -> None:
    windows = metrics.pulse_windows(0.0, 0.5, 0.1, 2.0)
    np.testing.assert_allclose(windows, [(0, 0.05), (0.5, 0.55), (1.0, 1.05), (1.5, 1.55)])


def test_pulse_metrics_of_decaying_kicks() -> None:
    """Each kick rises linearly during its window, then decays as exp(−(t − end)/τ): the peak is
    at the window's end and the recovery into band b is at end + τ·ln(peak/b)."""
    dt, tau = 1e-4, 0.02
    t = np.arange(0.0, 2.0, dt)
    windows = metrics.pulse_windows(0.0, 0.5, 0.1, 2.0)
    amplitude = [0.01, 0.02, 0.005, 0.01]
    e = np.zeros((t.size, 5))
    for (start, end), amp in zip(windows, amplitude, strict=True):
        rise = (t >= start) & (t < end)
        e[rise, 2] = amp * (t[rise] - start) / (end - start)
        fall = (t >= end) & (t < start + 0.5)
        e[fall, 2] = amp * np.exp(-(t[fall] - end) / tau)
    band = 0.001
    out = metrics.pulse_metrics(t, e, windows, band)
    np.testing.assert_allclose(out["peak_error"], amplitude, rtol=1e-3)
    np.testing.assert_allclose(out["peak_time"], [w[1] for w in windows], atol=2 * dt)
    assert (out["peak_axis"] == 2).all()
    expected = [w[1] - w[0] + tau * math.log(a / band) for w, a in zip(windows, amplitude, strict=True)]
    np.testing.assert_allclose(out["recovery_time"], expected, atol=2 * dt)
    # A band above every peak: recovered at once; a kick still outside at the span's end: NaN.
    assert (metrics.pulse_metrics(t, e, windows, 1.0)["recovery_time"] == 0.0).all()
    e[-1, 0] = 1.0
    assert math.isnan(metrics.pulse_metrics(t, e, windows, band)["recovery_time"][-1])
    # batched over runs: (T, N, 5)
    stacked = np.stack([e, 2 * e], axis=1)
    both = metrics.pulse_metrics(t, stacked, windows, band)
    np.testing.assert_allclose(both["peak_error"][:, 1], 2 * both["peak_error"][:, 0])
    with pytest.raises(ValueError, match="band"):
        metrics.pulse_metrics(t, e, windows, 0.0)
    with pytest.raises(ValueError, match="windows"):
        metrics.pulse_metrics(t, e, windows[::-1], band)
