"""The project's one ATE: the mean over an episode's control steps of (1/5)·Σ|θ̄ − θ| from
``info["tracking_error"]``. The README's loop, results.json's path (``run_jobs`` →
``metrics.summarize``), a sweep's record (``experiments.run``) and the video CLI's figure are
the same number for the same run."""

import gymnasium as gym
import numpy as np
import pytest

import biped_env  # noqa: F401
from biped_env import metrics
from biped_env.experiments import Scenario, job, run, run_jobs
from biped_env.video import record
from controllers import AFCCAController, PDController

KINDS = {"pd": PDController, "afc": AFCCAController}


def readme_loop_ate(kind: str) -> tuple[float, int]:
    """The README's quick-start loop, as a user types it."""
    env = gym.make("biped_env:Biped5AFC-v0")
    ctrl = KINDS[kind].from_env(env)
    obs, info = env.reset(seed=0)
    ctrl.reset()
    errors = []
    while True:
        obs, reward, terminated, truncated, info = env.step(ctrl(obs))
        errors.append(abs(info["tracking_error"]).mean())
        if terminated or truncated:
            break
    env.close()
    return sum(errors) / len(errors), len(errors)


@pytest.mark.parametrize("kind", ["pd", "afc"])
def test_every_path_reports_the_same_ate(kind, tmp_path):
    want, steps = readme_loop_ate(kind)
    assert steps == 2000  # the 2 s episode's control steps; the reset's t = 0 sample is not one
    the_job = job(kind, Scenario(), seed=0)
    summary = run_jobs([the_job], progress=False)[0]
    table = run([the_job], "serial", progress=False)
    env = gym.make("Biped5AFC-v0")
    video = record(env, KINDS[kind].from_env(env), tmp_path / "v.mp4", fps=10, width=96, height=64)
    env.close()
    got = {"results.json (summarize)": summary["ate"], "sweep record": float(table["ate"].iloc[0]),
           "video": next(iter(video.mean_tracking_error.values()))}
    for name, value in got.items():
        assert value == pytest.approx(want, rel=0, abs=1e-12), name


def test_ate_counts_control_steps_not_the_reset_sample():
    """summarize gets the whole series (t = 0 first); its ATE is metrics.ate of the steps."""
    rng = np.random.default_rng(0)
    e = rng.normal(size=(11, 5))
    t = np.arange(11) * 0.001
    assert metrics.summarize(t, e, np.ones(5))["ate"] == pytest.approx(np.abs(e[1:]).mean(), abs=1e-15)
    assert metrics.ate(e[1:]) != pytest.approx(np.abs(e).mean(), abs=1e-6)
