"""Offscreen video: any run as an MP4, and controllers side by side.

Written with imageio's FFMPEG plugin (the ffmpeg binary of imageio-ffmpeg; no moviepy, which
Gymnasium's ``RecordVideo`` needs). Rendering is offscreen (EGL, docs/video.md) through
:class:`biped_env.rendering.OffscreenRenderer`; it reads the env's ``MjData`` only to draw it.

* :func:`write_video`: frames → MP4.
* :func:`record`: one env + one policy → MP4, in real time (the 1 kHz control rate is subsampled
  to the video's frame rate).
* :func:`write_comparison_video`: two or more labelled policies on identically configured envs
  (same disturbance, same seed), side by side in one frame.
* :func:`write_paper_comparison`: PD vs AFC-CA in the paper's experiment → ``results/pd_vs_afc.mp4``.

Every panel shows a translucent ghost of the reference pose θ̄ (so the tracking error is visible),
and an overlay with the controller's name, the time (s), the current tracking error
mean |θ̄ − θ| (rad) and a lamp that lights while a disturbance acts (``info["disturbance"]`` ≠ 0).

A policy is any callable ``obs -> action`` (joint torques, N·m); its ``reset()``, if it has one, is
called before the episode.

Command line (``python -m biped_env.video --help``)::

    python -m biped_env.video -c pd -o pd.mp4
    python -m biped_env.video -c pd afc --disturbance paper --width 480 --height 360 -o pd_vs_afc.mp4
    python -m biped_env.video -c smc dob adrc -o comparators.mp4
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from biped_env import metrics
from biped_env.overlay import draw_box, draw_lamp, draw_text, draw_trace, text_size
from biped_env.rendering import OffscreenRenderer, PoseGhost, RenderSettings

__all__ = [
    "DEFAULT_FPS",
    "DEFAULT_DURATION",
    "VideoResult",
    "write_video",
    "record",
    "write_comparison_video",
    "write_paper_comparison",
    "comparison_still",
    "paper_comparison_still",
    "make_policy",
    "lamp_geometry",
    "main",
]

# Frames per second of the videos; divides the 1 kHz control rate (one frame every 20 steps).
DEFAULT_FPS = 50
# Seconds of simulated time per video: the paper's simulation period (section 4).
DEFAULT_DURATION = 2.0
# Panel size (px) of comparison videos: two panels make a 960×360 frame.
COMPARISON_PANEL = (480, 360)
# ffmpeg quality on imageio's 0…10 scale (10 = best); 7 keeps the overlay text crisp.
DEFAULT_QUALITY = 7
# Range (rad) of the log-scale error trace at the bottom of each panel (shared, so comparable).
TRACE_RANGE = (1e-3, 0.3)
# Panels shorter than this (px) have no room for the trace.
_TRACE_MIN_HEIGHT = 200
# Width (px) of the line between the panels of a comparison video (half on each side).
_SEPARATOR_PX = 2
# Controllers the CLI and write_paper_comparison know by name: name → (label, class in `controllers`).
CONTROLLER_NAMES = {
    "pd": ("PD", "PDController"),
    "afc": ("AFC-CA", "AFCCAController"),
    "afc-ca": ("AFC-CA", "AFCCAController"),
    "ct": ("computed torque", "ComputedTorqueController"),
    "smc": ("sliding mode", "SlidingModeController"),
    "dob": ("DOB", "DOBController"),
    "adrc": ("ADRC", "ADRCController"),
    "tdc": ("TDC", "TimeDelayController"),
    "zero": ("zero torque", None),
}
Policy = Callable[[Any], Any]


@dataclasses.dataclass(frozen=True)
class VideoResult:
    """What a video function wrote.

    Attributes:
      path: the MP4 file.
      n_frames: frames written.
      fps: frames per second.
      width, height: frame size, px (after padding to even numbers for H.264).
      duration: video length, s (= n_frames / fps = simulated time shown).
      labels: the panels' labels, left to right.
      mean_tracking_error: per label, the ATE of the run (:func:`biped_env.metrics.ate`: the mean
        over the episode's control steps of mean|θ̄ − θ|, rad), up to ``duration`` or the end.
      terminated: per label, whether the episode ended early (diverged).
      wall_time: seconds it took.
    """

    path: Path
    n_frames: int
    fps: float
    width: int
    height: int
    duration: float
    labels: tuple[str, ...]
    mean_tracking_error: dict[str, float]
    terminated: dict[str, bool]
    wall_time: float


# ---------------------------------------------------------------------------- writing frames
def _check_fps(fps: object) -> float:
    if isinstance(fps, bool) or not isinstance(fps, (int, float, np.integer, np.floating)):
        raise TypeError(f"fps must be a number, got {type(fps).__name__}")
    if not math.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps must be positive and finite, got {fps!r}")
    return float(fps)


def _even(frame: np.ndarray) -> np.ndarray:
    """Pad (edge pixels) to even height and width: H.264 in yuv420p needs them."""
    h, w = frame.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return frame
    return np.pad(frame, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")


def write_video(path: str | os.PathLike, frames: Iterable[np.ndarray], fps: float = DEFAULT_FPS, *,
                quality: int = DEFAULT_QUALITY) -> int:
    """Write RGB frames to an H.264 MP4 (imageio + imageio-ffmpeg).

    Args:
      path: output file (its folder is created); written to a temporary name first, so an error
        never leaves a truncated video under ``path``.
      frames: (H, W, 3) uint8 arrays, all the same size; a generator is fine (frames are not kept).
        Odd sizes are padded by one edge pixel.
      fps: frames per second.
      quality: ffmpeg quality, 0…10 (10 = best).

    Returns:
      The number of frames written.
    """
    import imageio.v2 as iio

    fps = _check_fps(fps)
    if isinstance(quality, bool) or not isinstance(quality, (int, np.integer)) or not 0 <= quality <= 10:
        raise ValueError(f"quality must be an integer in 0..10, got {quality!r}")
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or PathLike, got {type(path).__name__}")
    path = Path(path)
    if not path.suffix:
        raise ValueError(f"path must have a file extension (e.g. .mp4), got {str(path)!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.stem}.partial{path.suffix}")
    count, shape = 0, None
    writer = iio.get_writer(partial, format="FFMPEG", mode="I", fps=fps, codec="libx264",
                            pixelformat="yuv420p", quality=int(quality), macro_block_size=1,
                            ffmpeg_log_level="error")
    try:
        for frame in frames:
            if not isinstance(frame, np.ndarray) or frame.ndim != 3 or frame.shape[2] != 3:
                raise ValueError(f"frames must be (H, W, 3) arrays, got {getattr(frame, 'shape', frame)!r}")
            if frame.dtype != np.uint8:
                raise ValueError(f"frames must be uint8, got {frame.dtype}")
            if shape is None:
                shape = frame.shape
            elif frame.shape != shape:
                raise ValueError(f"frames must all have one size: frame {count} is {frame.shape}, "
                                 f"not {shape}")
            writer.append_data(_even(frame))
            count += 1
    except BaseException:
        writer.close()
        partial.unlink(missing_ok=True)
        raise
    writer.close()
    if count == 0:
        partial.unlink(missing_ok=True)
        raise ValueError("frames must contain at least one frame")
    os.replace(partial, path)
    return count


# ---------------------------------------------------------------------------- one episode
def _base_env(env: Any) -> Any:
    from biped_env.pinned.env import Biped5AFCEnv

    base = getattr(env, "unwrapped", env)
    if not isinstance(base, Biped5AFCEnv):
        raise TypeError(f"env must be a Biped5AFC env (wrapped or not), got {type(env).__name__}")
    return base


def _label_of(policy: Policy) -> str:
    name = getattr(policy, "name", None)
    return name if isinstance(name, str) and name else type(policy).__name__


class _Episode:
    """One env driven by one policy, advanced step by step to the frames' times."""

    def __init__(self, env: Any, policy: Policy, label: str, seed: int | None) -> None:
        if not callable(policy):
            raise TypeError(f"policy {label!r} must be callable (obs -> action), got {type(policy).__name__}")
        self.env, self.base, self.policy, self.label = env, _base_env(env), policy, label
        self.seed = seed

    def reset(self, horizon: int) -> None:
        """Reset policy and env; keep the error history for ``horizon`` control steps."""
        reset = getattr(self.policy, "reset", None)
        if callable(reset):
            reset()
        self.obs, info = self.env.reset(seed=self.seed)
        self.error = np.asarray(info["tracking_error"], dtype=np.float64).copy()
        # mean|θ̄ − θ| (rad) after each control step (index 0: at reset); NaN = not reached yet.
        self.history = np.full(horizon + 1, np.nan)
        self.history[0] = float(np.abs(self.error).mean())
        self._time = float(info["time"])
        self.disturbance_on = False
        self.done = False
        self.terminated = False
        self.reason: str | None = None
        self.steps = 0
        self._errors: list[np.ndarray] = []  # info["tracking_error"] after each control step

    def advance(self, target_step: int) -> None:
        """Step until ``target_step`` control steps have run (or the episode ends)."""
        while self.steps < target_step and not self.done:
            action = self.policy(self.obs)
            self.obs, _, terminated, truncated, info = self.env.step(action)
            self.steps += 1
            self.error = np.asarray(info["tracking_error"], dtype=np.float64)
            self._errors.append(self.error)
            err = float(np.abs(self.error).mean())
            if self.steps < self.history.size:
                self.history[self.steps] = err
            self.disturbance_on = bool(np.any(np.asarray(info.get("disturbance", 0.0)) != 0.0))
            self.terminated = bool(terminated)
            self.reason = info.get("termination_reason")
            self._time = float(info["time"])
            self.done = bool(terminated or truncated)

    @property
    def time(self) -> float:
        """Simulated time of the state shown, s (``info["time"]``)."""
        return self._time

    @property
    def theta_ref(self) -> np.ndarray:
        """θ̄ (rad) at the current time: the true θ plus the env's tracking error θ̄ − θ."""
        return self.base.true_state()[0] + self.error

    @property
    def mean_error(self) -> float:
        """ATE of the steps run so far (:func:`biped_env.metrics.ate`, rad); before the first
        step, the current mean|θ̄ − θ|."""
        return metrics.ate(self._errors) if self.steps else float(np.abs(self.error).mean())


def _frame_steps(fps: float, dt: float, duration: float | None, max_steps: int | None) -> Iterable[int]:
    """Control-step index of each frame: frame i shows the state at t = i/fps (nearest step)."""
    if fps > 1.0 / dt * (1 + 1e-9):
        raise ValueError(f"fps ({fps}) must not exceed the control rate ({1.0 / dt:g} Hz)")
    i = 0
    while True:
        t = i / fps
        if duration is not None and t >= duration - 1e-9:
            return
        step = int(round(t / dt))
        if max_steps is not None and step >= max_steps:
            return
        yield step
        i += 1


def _check_duration(duration: object, env: Any) -> tuple[float | None, int | None]:
    max_steps = getattr(getattr(env, "spec", None), "max_episode_steps", None)
    if duration is None:
        if max_steps is None:
            raise ValueError("duration=None (run the whole episode) needs an env with a time limit "
                             "(gymnasium.make); give a duration in s instead")
        return None, int(max_steps)
    if isinstance(duration, bool) or not isinstance(duration, (int, float, np.integer, np.floating)):
        raise TypeError(f"duration must be a number of seconds or None, got {type(duration).__name__}")
    if not math.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be positive and finite, got {duration!r}")
    return float(duration), (int(max_steps) if max_steps is not None else None)


def _text_scale(height: int) -> int:
    """Font pixels per glyph pixel for a panel ``height`` px tall (1 at 240 px, 2 at 360-480 px)."""
    return max(1, int(round(height / 240)))


def _panel_overlay(image: np.ndarray, run: _Episode) -> None:
    """Label, time, tracking error (now and its trace so far) and the disturbance lamp."""
    h, w = image.shape[:2]
    scale = _text_scale(h)
    big = scale + 1 if h >= 200 else scale
    margin = 2 * scale
    _, label_h = draw_text(image, run.label, margin, margin, scale=big)
    err = float(np.abs(run.error).mean())
    _, info_h = draw_text(image, f"t = {run.time:5.3f} s\nerror {err:6.4f} rad", margin,
                          margin + label_h + scale, scale=scale)
    if run.terminated:
        reason = run.reason or "diverged"
        draw_text(image, f"episode ended: {reason}", margin, margin + label_h + info_h + 2 * scale,
                  scale=scale, colour=(255, 90, 70))
    word = _lamp_word(w, scale)
    word_w = text_size(word, scale)[0]
    cx, cy, radius = lamp_geometry(w, h)
    draw_text(image, word, cx - radius - 3 * scale - word_w - 4, margin, scale=scale)
    draw_lamp(image, cx, cy, radius, run.disturbance_on)
    if h >= _TRACE_MIN_HEIGHT:
        _error_trace(image, run.history, scale)


def _error_trace(image: np.ndarray, history: np.ndarray, scale: int) -> None:
    """The tracking error so far on a log scale shared by all panels (TRACE_RANGE), over the run."""
    h, w = image.shape[:2]
    box_h = max(14, h // 8)
    margin = 2 * scale
    legend_h = text_size("x", max(1, scale - 1))[1] + 6 * scale + 4
    top = h - legend_h - box_h - margin
    left, box_w = margin, w - 2 * margin
    draw_box(image, left, top, box_w, box_h, alpha=0.45)
    lo, hi = math.log10(TRACE_RANGE[0]), math.log10(TRACE_RANGE[1])
    inner_h = box_h - 2
    for decade in range(math.ceil(lo), math.floor(hi) + 1):  # faint grid line per decade
        row = top + 1 + int(round((hi - decade) / (hi - lo) * (inner_h - 1)))
        image[row, left + 1: left + box_w - 1] = (image[row, left + 1: left + box_w - 1] // 2 + 60)
    columns = np.linspace(0, history.size - 1, box_w - 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        values = np.log10(np.maximum(history[np.rint(columns).astype(int)], TRACE_RANGE[0] * 0.5))
    draw_trace(image, left + 1, top + 1, box_w - 2, inner_h, values, lo, hi, thickness=max(1, scale))
    small = max(1, scale - 1)
    label = f"error so far, log scale {TRACE_RANGE[0]:g}..{TRACE_RANGE[1]:g} rad"
    draw_text(image, label, left, top - text_size(label, small)[1] - 2 * small - 1, scale=small,
              colour=(220, 220, 220), background_alpha=0.45, padding=small)


def _lamp_word(width: int, scale: int) -> str:
    return "disturbance" if text_size("disturbance", scale)[0] < width // 2 else "dist"


def lamp_geometry(width: int, height: int) -> tuple[int, int, int]:
    """Centre (x, y) and radius (px) of the disturbance lamp in a ``width``×``height`` panel."""
    scale = _text_scale(height)
    margin, radius = 2 * scale, 4 * scale
    word_h = text_size(_lamp_word(width, scale), scale)[1]
    return width - margin - radius - 1, margin + max(radius + 1, word_h // 2 + 2), radius


def _legend(image: np.ndarray, ghost: bool) -> None:
    h = image.shape[0]
    scale = max(1, _text_scale(h) - 1)
    text = "error = mean |ref - theta|" + ("; ghost = reference pose" if ghost else "")
    _, th = text_size(text, scale)
    draw_text(image, text, 2 * scale, h - th - 6 * scale, scale=scale, background_alpha=0.4)


def _same_geometry(a: Any, b: Any) -> bool:
    """Whether two MjModels draw identically (same bodies and geoms where they are)."""
    if (a.nq, a.nbody, a.ngeom, a.ncam) != (b.nq, b.nbody, b.ngeom, b.ncam):
        return False
    return all(np.array_equal(getattr(a, f), getattr(b, f))
               for f in ("geom_size", "geom_pos", "geom_quat", "geom_rgba", "body_pos", "body_quat",
                         "cam_pos"))


def _frames(runs: Sequence[_Episode], settings: RenderSettings, steps: Iterable[int], horizon: int,
            ghost: bool, overlay: bool) -> Iterable[np.ndarray]:
    """Frames of the runs side by side at the given control steps (increasing, up to ``horizon``).

    Renderers are made here and closed when the generator ends. The yielded array is reused.
    """
    renderers: list[OffscreenRenderer] = []
    for run in runs:
        shared = next((r for r in renderers if _same_geometry(r.model, run.base.model)), None)
        renderers.append(shared or OffscreenRenderer(run.base.model, settings))
    ghosts = [PoseGhost(run.base.model, run.base.index) if ghost else None for run in runs]
    h, w = settings.height, settings.width
    frame = np.zeros((h, w * len(runs), 3), dtype=np.uint8)
    panel = np.zeros((h, w, 3), dtype=np.uint8)
    try:
        for run in runs:
            run.reset(horizon)
        for step in steps:
            for run in runs:
                run.advance(step)
            if all(run.done for run in runs) and any(run.steps < step for run in runs):
                return  # every episode ended before this frame's time
            for k, (run, renderer, g) in enumerate(zip(runs, renderers, ghosts, strict=True)):
                if g is not None:
                    g.set_theta(run.theta_ref)
                renderer.render(run.base.data, ghost=g, out=panel)
                if overlay:
                    _panel_overlay(panel, run)
                    _legend(panel, ghost)
                frame[:, k * w: (k + 1) * w] = panel
            for k in range(1, len(runs)):
                half = _SEPARATOR_PX // 2
                frame[:, k * w - half: k * w + half] = 255
            yield frame
        for run in runs:  # the rest of each episode after the last frame: the ATE is the whole run's
            run.advance(horizon)
    finally:
        for renderer in {id(r): r for r in renderers}.values():
            renderer.close()


def _write_runs(path: str | os.PathLike, runs: Sequence[_Episode], *, fps: float, width: int, height: int,
                camera: str | int, fast: bool, duration: float | None, ghost: bool, overlay: bool,
                quality: int) -> VideoResult:
    fps = _check_fps(fps)
    settings = RenderSettings(width, height, camera, fast)
    labels = tuple(run.label for run in runs)
    if len(set(labels)) != len(labels):
        raise ValueError(f"labels must be distinct, got {labels}")
    limits = [_check_duration(duration, run.env) for run in runs]
    steps_cap = [m for _, m in limits if m is not None]
    max_steps = min(steps_cap) if steps_cap else None
    start = time.perf_counter()
    dt = runs[0].base.dt
    steps = list(_frame_steps(fps, dt, limits[0][0], max_steps))
    horizon = int(round(limits[0][0] / dt)) if limits[0][0] is not None else max_steps
    n = write_video(path, _frames(runs, settings, steps, horizon, ghost, overlay), fps, quality=quality)
    width_out = settings.width * len(runs)
    return VideoResult(
        path=Path(path), n_frames=n, fps=fps,
        width=width_out + width_out % 2, height=settings.height + settings.height % 2,
        duration=n / fps, labels=labels,
        mean_tracking_error={run.label: run.mean_error for run in runs},
        terminated={run.label: run.terminated for run in runs},
        wall_time=time.perf_counter() - start,
    )


def record(env: Any, policy: Policy, path: str | os.PathLike, *, fps: float = DEFAULT_FPS,
           width: int = 640, height: int = 480, camera: str | int = "side", fast: bool = True,
           duration: float | None = DEFAULT_DURATION, seed: int | None = None, label: str | None = None,
           ghost: bool = True, overlay: bool = True, quality: int = DEFAULT_QUALITY) -> VideoResult:
    """Run one episode of ``policy`` on ``env`` and write it as an MP4, in real time.

    The env is reset (``seed``), then stepped with ``policy(obs)``; frame i shows the state at
    t = i/fps s (the control step nearest to it), so the video plays at the speed of the simulation.

    Args:
      env: a Biped5AFC env, wrapped (``gymnasium.make``) or not; its own render settings are not used.
      policy: callable obs → action (N·m), with an optional ``reset()``.
      path: the MP4 to write.
      fps: frames per second (at most the control rate).
      width, height: frame size, px.
      camera: a camera of the scene ("side": the sagittal plane; "track": follows the torso).
      fast: shadows, reflections and skybox off (about 4× faster under software rendering).
      duration: simulated seconds shown; None = the whole episode (needs a time limit). The video
        stops early if the episode ends (terminated or truncated).
      seed: for ``env.reset``.
      label: name in the overlay (default: the policy's ``name`` or class name).
      ghost: draw the reference pose θ̄ as a translucent ghost.
      overlay: draw label, time, tracking error and the disturbance lamp.
      quality: ffmpeg quality 0…10.
    """
    run = _Episode(env, policy, label if label is not None else _label_of(policy), seed)
    return _write_runs(path, [run], fps=fps, width=width, height=height, camera=camera, fast=fast,
                       duration=duration, ghost=ghost, overlay=overlay, quality=quality)


def _make_envs(n: int, env_kwargs: Mapping[str, Any] | None) -> list[Any]:
    from biped_env.pinned.env import Biped5AFCEnv

    if env_kwargs is not None and not isinstance(env_kwargs, Mapping):
        raise TypeError(f"env_kwargs must be a mapping of Biped5AFCEnv keyword arguments, got {env_kwargs!r}")
    kwargs = dict(env_kwargs or {})
    kwargs.pop("render_mode", None)
    # A deep copy per env: a disturbance or reference object keeps state, it must not be shared.
    return [Biped5AFCEnv(**copy.deepcopy(kwargs)) for _ in range(n)]


def _comparison(path: str | os.PathLike, envs: Sequence[Any], policies: Sequence[Policy],
                labels: Sequence[str], *, seed: int | None, fps: float, width: int, height: int,
                camera: str | int, fast: bool, duration: float | None, ghost: bool, overlay: bool,
                quality: int) -> VideoResult:
    runs = [_Episode(env, policy, label, seed)
            for env, policy, label in zip(envs, policies, labels, strict=True)]
    try:
        return _write_runs(path, runs, fps=fps, width=width, height=height, camera=camera, fast=fast,
                           duration=duration, ghost=ghost, overlay=overlay, quality=quality)
    finally:
        for env in envs:
            env.close()


def _check_policies(policies: object) -> None:
    if not isinstance(policies, Mapping) or not policies:
        raise ValueError("policies must be a non-empty mapping label -> policy")
    for label in policies:
        if not isinstance(label, str) or not label:
            raise TypeError(f"policy labels must be non-empty strings, got {label!r}")


def write_comparison_video(path: str | os.PathLike, policies: Mapping[str, Policy],
                           env_kwargs: Mapping[str, Any] | None = None, *, seed: int | None = 0,
                           fps: float = DEFAULT_FPS, width: int = COMPARISON_PANEL[0],
                           height: int = COMPARISON_PANEL[1], camera: str | int = "side", fast: bool = True,
                           duration: float = DEFAULT_DURATION, ghost: bool = True, overlay: bool = True,
                           quality: int = DEFAULT_QUALITY) -> VideoResult:
    """Several labelled policies side by side, each on its own identically configured env.

    Every policy gets a fresh ``Biped5AFCEnv(**env_kwargs)`` (deep-copied, so a disturbance object
    is not shared), reset with the same ``seed``: same reference, same disturbance, same noise
    draws. Panels are ``width``×``height`` px each, left to right in the mapping's order.

    Args:
      path: the MP4 to write.
      policies: label → policy (callable obs → action, optional ``reset()``); at least one.
      env_kwargs: keyword arguments of :class:`biped_env.pinned.env.Biped5AFCEnv` (``render_mode`` is
        ignored).
      Others: as :func:`record`.
    """
    _check_policies(policies)
    envs = _make_envs(len(policies), env_kwargs)
    return _comparison(path, envs, list(policies.values()), list(policies), seed=seed, fps=fps, width=width,
                       height=height, camera=camera, fast=fast, duration=duration, ghost=ghost,
                       overlay=overlay, quality=quality)


# ---------------------------------------------------------------------------- named controllers
class ZeroTorque:
    """The uncontrolled robot: zero joint torque (a baseline policy)."""

    name = "zero torque"

    def __init__(self, n_actions: int = 5) -> None:
        self._action = np.zeros(n_actions)

    def reset(self) -> None:
        """Nothing to reset."""

    def __call__(self, obs: Any) -> np.ndarray:
        return self._action.copy()


def make_policy(name: str, env: Any, **kwargs: Any) -> tuple[str, Policy]:
    """(label, policy) for a controller name (a key of :data:`CONTROLLER_NAMES`) built for ``env``.

    All but "zero" come from the ``controllers`` package (imported here, not at module import),
    e.g. ``PDController.from_env(env, **kwargs)``; "smc", "dob", "adrc", "tdc" are the sliding-mode,
    disturbance-observer, ADRC and time-delay controllers at their defaults.
    """
    if not isinstance(name, str) or name.lower() not in CONTROLLER_NAMES:
        raise ValueError(f"controller must be one of {sorted(CONTROLLER_NAMES)}, got {name!r}")
    label, class_name = CONTROLLER_NAMES[name.lower()]
    if class_name is None:
        return label, ZeroTorque(_base_env(env).action_space.shape[0])
    try:
        import controllers
    except ImportError as err:  # pragma: no cover - the package ships with biped_env
        raise ImportError(f"controller {name!r} needs the 'controllers' package, which is not "
                          "importable") from err
    cls = getattr(controllers, class_name, None)
    if cls is None:
        raise ImportError(f"controller {name!r}: the 'controllers' package has no {class_name} "
                          f"(from controllers import {class_name} failed)")
    return label, cls.from_env(env, **kwargs)


def write_paper_comparison(results_dir: str | os.PathLike = "results", *, filename: str = "pd_vs_afc.mp4",
                           env_kwargs: Mapping[str, Any] | None = None,
                           pd_kwargs: Mapping[str, Any] | None = None,
                           afc_kwargs: Mapping[str, Any] | None = None, seed: int | None = 0,
                           fps: float = DEFAULT_FPS, width: int = COMPARISON_PANEL[0],
                           height: int = COMPARISON_PANEL[1], fast: bool = True,
                           duration: float = DEFAULT_DURATION) -> VideoResult:
    """PD (left) vs AFC-CA (right) in the paper's experiment (section 4) → ``results_dir/filename``.

    The envs are the default ``Biped5AFCEnv`` (the paper's step reference and 50 N·m pulses) unless
    ``env_kwargs`` says otherwise; the controllers are built with ``from_env(env, **pd_kwargs)`` and
    ``from_env(env, **afc_kwargs)``. At the defaults (2 s, 50 fps, 2 × 480×360, fast) it takes a
    few seconds under software rendering.
    """
    envs, policies = _paper_setup(env_kwargs, pd_kwargs, afc_kwargs)
    return _comparison(Path(results_dir) / filename, envs, policies, PAPER_LABELS, seed=seed, fps=fps,
                       width=width, height=height, camera="side", fast=fast, duration=duration, ghost=True,
                       overlay=True, quality=DEFAULT_QUALITY)


PAPER_LABELS = ("PD", "AFC-CA")


def _paper_setup(env_kwargs: Mapping[str, Any] | None, pd_kwargs: Mapping[str, Any] | None,
                 afc_kwargs: Mapping[str, Any] | None) -> tuple[list[Any], list[Policy]]:
    envs = _make_envs(2, env_kwargs)
    try:
        _, pd = make_policy("pd", envs[0], **dict(pd_kwargs or {}))
        _, afc = make_policy("afc", envs[1], **dict(afc_kwargs or {}))
    except BaseException:
        for env in envs:
            env.close()
        raise
    return envs, [pd, afc]


def comparison_still(policies: Mapping[str, Policy], at: float, env_kwargs: Mapping[str, Any] | None = None,
                     *, seed: int | None = 0, width: int = COMPARISON_PANEL[0],
                     height: int = COMPARISON_PANEL[1], camera: str | int = "side", fast: bool = True,
                     ghost: bool = True, overlay: bool = True) -> np.ndarray:
    """One frame of :func:`write_comparison_video`: the panels at time ``at`` (s), as an RGB array."""
    _check_policies(policies)
    envs = _make_envs(len(policies), env_kwargs)
    return _still(envs, list(policies.values()), list(policies), at, seed=seed, width=width, height=height,
                  camera=camera, fast=fast, ghost=ghost, overlay=overlay)


def paper_comparison_still(at: float = 0.52, *, env_kwargs: Mapping[str, Any] | None = None,
                           pd_kwargs: Mapping[str, Any] | None = None,
                           afc_kwargs: Mapping[str, Any] | None = None, seed: int | None = 0,
                           width: int = COMPARISON_PANEL[0], height: int = COMPARISON_PANEL[1],
                           fast: bool = True) -> np.ndarray:
    """The frame of :func:`write_paper_comparison` at time ``at`` (s; default: in the second pulse)."""
    envs, policies = _paper_setup(env_kwargs, pd_kwargs, afc_kwargs)
    return _still(envs, policies, list(PAPER_LABELS), at, seed=seed, width=width, height=height,
                  camera="side", fast=fast, ghost=True, overlay=True)


def _still(envs: Sequence[Any], policies: Sequence[Policy], labels: Sequence[str], at: float, *,
           seed: int | None, width: int, height: int, camera: str | int, fast: bool, ghost: bool,
           overlay: bool) -> np.ndarray:
    try:
        if isinstance(at, bool) or not isinstance(at, (int, float)) or not math.isfinite(at) or at < 0:
            raise ValueError(f"at must be a time >= 0 s, got {at!r}")
        at_s = float(at)
        runs = [_Episode(env, policy, label, seed)
                for env, policy, label in zip(envs, policies, labels, strict=True)]
        step = int(round(at_s / runs[0].base.dt))
        settings = RenderSettings(width, height, camera, fast)
        horizon = max(step, int(round(DEFAULT_DURATION / runs[0].base.dt)))
        for frame in _frames(runs, settings, [step], horizon, ghost, overlay):
            return frame.copy()
        raise RuntimeError(f"the episodes ended before t = {at} s")
    finally:
        for env in envs:
            env.close()


# ---------------------------------------------------------------------------- command line
def _disturbance(name: str, amplitude: float | None) -> Any:
    from biped_env.world import disturbances as d

    kw = {} if amplitude is None else {"amplitude": amplitude}
    if name == "paper":
        return d.paper_disturbance(**kw)
    if name == "none":
        return None
    if name == "step":
        return d.StepDisturbance(**kw)
    if name == "sinusoid":
        return d.Sinusoid(**kw)
    if name == "noise":
        return d.BandLimitedNoise(**kw)
    if name == "push":
        return d.TorsoPush(**({} if amplitude is None else {"force": amplitude}))
    raise ValueError(f"disturbance must be one of {DISTURBANCE_NAMES}, got {name!r}")


DISTURBANCE_NAMES = ("paper", "none", "step", "sinusoid", "noise", "push")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m biped_env.video",
        description="Render a run of the 5-link biped (Biped5AFC-v0) offscreen to an MP4. One controller: "
                    "one panel; several: side by side on identically configured envs.",
    )
    p.add_argument("-c", "--controller", nargs="+", default=["pd"], metavar="NAME",
                   help=f"controller(s): {', '.join(CONTROLLER_NAMES)} (default: pd)")
    p.add_argument("-o", "--output", default=None,
                   help="output MP4 (default: <controller>[_vs_<controller>...].mp4)")
    p.add_argument("--disturbance", choices=DISTURBANCE_NAMES, default="paper",
                   help="external disturbance (default: the paper's 50 N·m pulses)")
    p.add_argument("--amplitude", type=float, default=None,
                   help="disturbance amplitude, N·m (push: force, N); default: the disturbance's own")
    p.add_argument("--width", type=int, default=None,
                   help="frame (panel) width, px (default 640; 480 when comparing)")
    p.add_argument("--height", type=int, default=None,
                   help="frame (panel) height, px (default 480; 360 when comparing)")
    p.add_argument("--fps", type=float, default=DEFAULT_FPS,
                   help=f"frames per second (default {DEFAULT_FPS})")
    p.add_argument("--duration", type=float, default=DEFAULT_DURATION,
                   help=f"simulated seconds (default {DEFAULT_DURATION})")
    p.add_argument("--camera", default="side", help="scene camera: side or track (default side)")
    p.add_argument("--full-quality", action="store_true",
                   help="shadows, reflections and skybox on (about 4x slower under software rendering)")
    p.add_argument("--seed", type=int, default=0, help="env seed (default 0)")
    p.add_argument("--no-ghost", action="store_true", help="do not draw the reference-pose ghost")
    p.add_argument("--no-overlay", action="store_true", help="no text overlay or disturbance lamp")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m biped_env.video``."""
    args = _parser().parse_args(argv)
    names = [n.lower() for n in args.controller]
    for n in names:
        if n not in CONTROLLER_NAMES:
            _parser().error(f"unknown controller {n!r}; choose from {', '.join(CONTROLLER_NAMES)}")
    comparing = len(names) > 1
    width = args.width if args.width is not None else (COMPARISON_PANEL[0] if comparing else 640)
    height = args.height if args.height is not None else (COMPARISON_PANEL[1] if comparing else 480)
    output = args.output or "_vs_".join(names) + ".mp4"
    env_kwargs = {"disturbance": _disturbance(args.disturbance, args.amplitude)}
    envs = _make_envs(len(names), env_kwargs)
    policies, labels = [], []
    try:
        for env, n in zip(envs, names, strict=True):
            label, policy = make_policy(n, env)
            policies.append(policy)
            labels.append(label if labels.count(label) == 0 else f"{label} #{labels.count(label) + 1}")
    except BaseException:
        for env in envs:
            env.close()
        raise
    result = _comparison(output, envs, policies, labels, seed=args.seed, fps=args.fps, width=width,
                         height=height, camera=args.camera, fast=not args.full_quality,
                         duration=args.duration, ghost=not args.no_ghost, overlay=not args.no_overlay,
                         quality=DEFAULT_QUALITY)
    print(f"wrote {result.path}: {result.n_frames} frames at {result.fps:g} fps, "
          f"{result.width}x{result.height} px, {result.duration:.2f} s, in {result.wall_time:.1f} s")
    for label in result.labels:
        ended = " (terminated early: diverged)" if result.terminated[label] else ""
        print(f"  {label}: ATE {result.mean_tracking_error[label]:.6f} rad{ended}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
