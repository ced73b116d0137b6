"""Offscreen video: MP4 round trip, real-time subsampling, comparison videos, overlay, CLI."""

from __future__ import annotations

import gymnasium as gym
import imageio.v2 as iio
import numpy as np
import pytest

import biped_env  # noqa: F401  (registers the env, selects EGL)
from biped_env import video
from biped_env.model.plant import plant_constants
from biped_env.pinned.env import Biped5AFCEnv

W, H = 160, 120


class LocalPD:
    """τ = Aᵀ·diag(H)·(Kp(θ̄ − θ) − Kd·θ̇): a small PD law, so these tests need no `controllers`."""

    def __init__(self, env, kp: float = 900.0, kd: float = 60.0) -> None:
        self.plant = plant_constants(env)
        self.kp, self.kd = kp, kd
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1

    def __call__(self, obs):
        error = obs["theta_ref"] - obs["theta"]
        torque = self.plant.inertia_diag * (self.kp * error - self.kd * obs["theta_dot"])
        return self.plant.action_from_axis_torque(torque)


def _read(path):
    reader = iio.get_reader(path)
    meta = reader.get_meta_data()
    frames = [np.asarray(f) for f in reader]
    reader.close()
    return meta, frames


def _diff(a, b) -> float:
    return float(np.abs(a.astype(np.int16) - b.astype(np.int16)).mean())


def test_write_video_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    frames = []
    for i in range(12):
        frame = np.zeros((H, W, 3), dtype=np.uint8)
        frame[:, : (i + 1) * 10] = (200, 40, 40)  # a red bar that grows
        frame[H // 2:, :, 2] = rng.integers(0, 30, size=(H - H // 2, W))
        frames.append(frame)
    path = tmp_path / "sub" / "bars.mp4"
    n = video.write_video(path, iter(frames), fps=24)
    assert n == 12
    meta, back = _read(path)
    assert len(back) == 12 and meta["fps"] == pytest.approx(24.0)
    assert back[0].shape == (H, W, 3)
    for original, decoded in zip(frames, back, strict=True):
        assert _diff(original, decoded) < 6.0  # lossy, but the same picture
    assert not list(tmp_path.glob("sub/.*partial*"))


def test_write_video_pads_odd_sizes_and_rejects_bad_input(tmp_path):
    frames = [np.full((121, 161, 3), 100 + i, dtype=np.uint8) for i in range(3)]
    video.write_video(tmp_path / "odd.mp4", frames, fps=10)
    _, back = _read(tmp_path / "odd.mp4")
    assert back[0].shape == (122, 162, 3)
    with pytest.raises(ValueError, match="at least one frame"):
        video.write_video(tmp_path / "empty.mp4", [], fps=10)
    with pytest.raises(ValueError, match="one size"):
        video.write_video(tmp_path / "mixed.mp4", [frames[0], np.zeros((10, 10, 3), np.uint8)], fps=10)
    with pytest.raises(ValueError, match="uint8"):
        video.write_video(tmp_path / "float.mp4", [np.zeros((10, 10, 3))], fps=10)
    with pytest.raises(ValueError, match="fps"):
        video.write_video(tmp_path / "zero.mp4", frames, fps=0)
    # No file, complete or partial, is left by a failed write.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["odd.mp4"]


def test_record_is_real_time_and_frames_change(tmp_path):
    env = gym.make("biped_env:Biped5AFC-v0")
    policy = LocalPD(env)
    result = video.record(env, policy, tmp_path / "pd.mp4", fps=25, width=W, height=H, duration=0.4, seed=0,
                          label="PD")
    # 0.4 s at 25 fps = 10 frames, the last at t = 0.36 s = 360 control steps of 1 ms; the
    # episode then runs on to 0.4 s, so the reported ATE is the whole 0.4 s run's.
    assert result.n_frames == 10 and result.duration == pytest.approx(0.4)
    assert env.unwrapped.data.time == pytest.approx(0.4)
    assert policy.resets == 1
    meta, frames = _read(result.path)
    assert len(frames) == 10 and meta["fps"] == pytest.approx(25.0)
    assert frames[0].shape == (H, W, 3)
    # The robot moves towards the leaning reference: consecutive frames differ, and the last
    # frame is far from the first.
    assert _diff(frames[0], frames[-1]) > 2.0
    assert all(_diff(a, b) > 0.05 for a, b in zip(frames[:4], frames[1:5], strict=True))
    assert result.labels == ("PD",) and not result.terminated["PD"]
    assert 0.0 < result.mean_tracking_error["PD"] < 0.3
    env.close()


def test_record_whole_episode_and_early_termination(tmp_path):
    env = gym.make("biped_env:Biped5AFC-v0", max_episode_steps=100)
    result = video.record(env, LocalPD(env), tmp_path / "episode.mp4", fps=50, width=W, height=H,
                          duration=None, overlay=False)
    assert result.n_frames == 5  # 100 steps of 1 ms at 50 fps
    # The uncontrolled robot under the paper's pulses leaves a narrow θ range within a few
    # hundred ms: the episode terminates and the video stops there.
    loose = Biped5AFCEnv(theta_limit=0.05)
    result = video.record(loose, video.ZeroTorque(), tmp_path / "falls.mp4", fps=50, width=W, height=H,
                          duration=2.0, ghost=False)
    assert result.terminated["zero torque"]
    assert 1 <= result.n_frames < 100
    assert len(_read(result.path)[1]) == result.n_frames
    loose.close()
    with pytest.raises(ValueError, match="time limit"):
        video.record(Biped5AFCEnv(), video.ZeroTorque(), tmp_path / "x.mp4", duration=None)


def test_record_rejects_bad_arguments(tmp_path):
    env = Biped5AFCEnv()
    with pytest.raises(ValueError, match="control rate"):
        video.record(env, video.ZeroTorque(), tmp_path / "x.mp4", fps=2000, width=W, height=H)
    with pytest.raises(TypeError, match="callable"):
        video.record(env, "pd", tmp_path / "x.mp4", width=W, height=H)
    with pytest.raises(TypeError, match="Biped5AFC"):
        video.record(gym.make("CartPole-v1"), video.ZeroTorque(), tmp_path / "x.mp4")
    with pytest.raises(ValueError, match="duration"):
        video.record(env, video.ZeroTorque(), tmp_path / "x.mp4", duration=-1.0)
    with pytest.raises(ValueError, match="camera"):
        video.record(env, video.ZeroTorque(), tmp_path / "x.mp4", camera="nope")
    assert not list(tmp_path.iterdir())
    env.close()


def _halves(frame):
    """The two panels, without the columns the separator line covers (one on each side)."""
    return frame[:, 1: W - 1], frame[:, W + 1: 2 * W - 1]


@pytest.mark.slow
def test_comparison_halves_differ_under_the_disturbance(tmp_path):
    probe = Biped5AFCEnv()
    stiff, soft = LocalPD(probe, 900.0, 60.0), LocalPD(probe, 100.0, 5.0)
    result = video.write_comparison_video(tmp_path / "cmp.mp4", {"stiff": stiff, "soft": soft}, fps=20,
                                          width=W, height=H, duration=0.5, overlay=False)
    assert result.labels == ("stiff", "soft") and result.n_frames == 10
    assert (result.width, result.height) == (2 * W, H)
    meta, frames = _read(result.path)
    assert len(frames) == 10 and meta["fps"] == pytest.approx(20.0) and frames[0].shape == (H, 2 * W, 3)
    # Same start: identical halves at t = 0; later the soft PD gives way to the pulses.
    assert _diff(*_halves(frames[0])) < 1.0
    assert _diff(*_halves(frames[-1])) > 2.0
    assert result.mean_tracking_error["soft"] > 2 * result.mean_tracking_error["stiff"]

    # Control: the same policy twice on identically configured envs gives identical halves,
    # also under a random disturbance (same seed, same draws).
    same = video.write_comparison_video(
        tmp_path / "same.mp4", {"a": LocalPD(probe), "b": LocalPD(probe)},
        env_kwargs={"disturbance": biped_env.world.disturbances.BandLimitedNoise(amplitude=40.0)}, seed=3,
        fps=20, width=W, height=H, duration=0.5, overlay=False)
    _, frames = _read(same.path)
    assert max(_diff(*_halves(f)) for f in frames) < 1.0
    assert same.mean_tracking_error["a"] == same.mean_tracking_error["b"]
    probe.close()


def test_overlay_lamp_lights_during_the_pulse(tmp_path):
    probe = Biped5AFCEnv()
    result = video.write_comparison_video(tmp_path / "lamp.mp4", {"PD": LocalPD(probe)}, fps=50, width=W,
                                          height=H, duration=0.1, ghost=False)
    _, frames = _read(result.path)
    cx, cy, _ = video.lamp_geometry(W, H)
    # The paper's pulses are on for 0 ≤ t < 0.05 s: lit at t = 0.02 s, dark at t = 0.08 s
    # (and at t = 0, before any step).
    lit, dark, start = frames[1][cy, cx].astype(int), frames[4][cy, cx].astype(int), frames[0][cy, cx]
    assert lit[0] > 180 and lit[0] - lit[1] > 100
    assert abs(dark[0] - dark[1]) < 30 and dark[0] < 120
    assert abs(int(start[0]) - int(start[1])) < 30
    # The overlay text is there: the top-left corner differs from a frame without overlay.
    plain = video.write_comparison_video(tmp_path / "plain.mp4", {"PD": LocalPD(probe)}, fps=50, width=W,
                                         height=H, duration=0.1, ghost=False, overlay=False)
    _, plain_frames = _read(plain.path)
    assert _diff(frames[1][:20, :60], plain_frames[1][:20, :60]) > 4.0  # antialiased TrueType label
    probe.close()


def test_comparison_rejects_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="policies"):
        video.write_comparison_video(tmp_path / "x.mp4", {})
    with pytest.raises(TypeError, match="env_kwargs"):
        video.write_comparison_video(tmp_path / "x.mp4", {"z": video.ZeroTorque()}, env_kwargs=[1])


def _has_controllers() -> bool:
    try:
        import controllers
    except ImportError:
        return False
    return hasattr(controllers, "PDController") and hasattr(controllers, "AFCCAController")


def test_cli_single_and_comparison(tmp_path, capsys):
    out = tmp_path / "zero.mp4"
    assert video.main(["-c", "zero", "-o", str(out), "--width", str(W), "--height", str(H), "--fps", "10",
                       "--duration", "0.3", "--disturbance", "push", "--amplitude", "100"]) == 0
    assert "3 frames at 10 fps" in capsys.readouterr().out
    meta, frames = _read(out)
    assert len(frames) == 3 and meta["fps"] == pytest.approx(10.0)
    both = tmp_path / "both.mp4"
    video.main(["-c", "zero", "zero", "-o", str(both), "--width", str(W), "--height", str(H), "--fps", "10",
                "--duration", "0.2", "--disturbance", "none", "--no-ghost"])
    assert _read(both)[1][0].shape == (H, 2 * W, 3)
    with pytest.raises(SystemExit):
        video.main(["-c", "lqr"])
    if not _has_controllers():
        with pytest.raises(ImportError, match="PDController"):
            video.main(["-c", "pd", "-o", str(tmp_path / "pd.mp4")])


def test_cli_draws_the_comparators_side_by_side(tmp_path, capsys):
    out = tmp_path / "comparators.mp4"
    assert video.main(["-c", "smc", "dob", "adrc", "-o", str(out), "--width", str(W), "--height", str(H),
                       "--fps", "10", "--duration", "0.2"]) == 0
    meta, frames = _read(out)
    assert len(frames) == 2 and frames[0].shape == (H, 3 * W, 3)
    assert video.make_policy("tdc", video_env())[0] == "TDC"


def video_env():
    from biped_env import Biped5AFCEnv

    return Biped5AFCEnv()


@pytest.mark.skipif(not _has_controllers(), reason="the controllers package is not there yet")
def test_paper_comparison_with_the_real_controllers(tmp_path):
    result = video.write_paper_comparison(tmp_path / "results", width=W, height=H, duration=0.3, fps=20)
    assert result.path == tmp_path / "results" / "pd_vs_afc.mp4"
    assert result.labels == ("PD", "AFC-CA") and result.n_frames == 6
    _, frames = _read(result.path)
    assert len(frames) == 6 and frames[0].shape == (H, 2 * W, 3)
    assert not any(result.terminated.values())


def test_comparison_still_is_the_video_frame(tmp_path):
    probe = Biped5AFCEnv()
    policies = {"stiff": LocalPD(probe), "soft": LocalPD(probe, 100.0, 5.0)}
    result = video.write_comparison_video(tmp_path / "cmp.mp4", policies, fps=25, width=W, height=H,
                                          duration=0.2)
    _, frames = _read(result.path)
    still = video.comparison_still(policies, at=0.12, width=W, height=H)
    assert still.shape == (H, 2 * W, 3) and still.dtype == np.uint8
    # t = 0.12 s is frame 3 at 25 fps: the still is that frame (up to compression), not a neighbour.
    diffs = [_diff(still, f) for f in frames]
    assert int(np.argmin(diffs)) == 3 and diffs[3] < 3.0
    assert min(diffs[2], diffs[4]) > diffs[3] + 1.0
    with pytest.raises(ValueError, match="at"):
        video.comparison_still(policies, at=-1.0, width=W, height=H)
    probe.close()
