"""What the Gymnasium faces of both bases share (pinned ``Biped5AFC-v0``, floor ``Biped5Walk-v0``).

- :func:`check_render_mode`: the render mode is one the env offers, and ``"human"`` fails with a
  Python error (not GLFW's abort of the interpreter) where there is no display.
- :class:`SimEnvMixin`: lazy offscreen rendering (no GL context until the first frame), the passive
  viewer, and pickling/deepcopy without the live ``MjData`` views (they are rebound from the core).
- :func:`check_vector_args` and :func:`vector_disturbances`: the batched vector envs' checks of
  ``num_envs``, ``render_mode``, ``autoreset_mode``, ``max_episode_steps`` and of the per-copy
  disturbances;
- :func:`step_task` and :func:`step_task_batch`: after the core's step, the env's task turns the
  core's measurements into the reward, its terms and the termination, and the copies it ends
  are ended in the core (not stepped again until reset).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

from biped_env.rendering import OffscreenRenderer, require_display
from biped_env.sim.config import as_disturbance, copies
from biped_env.world.disturbances import Disturbance

__all__ = ["SimEnvMixin", "check_render_mode", "check_vector_args", "step_task", "step_task_batch",
           "vector_disturbances"]


def check_render_mode(render_mode: str | None, modes: Sequence[str]) -> None:
    """Raise ValueError naming ``render_mode`` unless it is None or one of ``modes``.

    ``"human"`` also needs a display: without one this raises RuntimeError now, in Python.
    """
    if render_mode is not None and render_mode not in modes:
        raise ValueError(f"render_mode must be one of {list(modes)} or None, got {render_mode!r}")
    if render_mode == "human":
        require_display()


class SimEnvMixin:
    """Rendering, closing and pickling for an env that owns ``self.sim`` (one copy, index 0).

    The env sets ``model``, ``data``, ``render_mode``, ``_render_settings``, ``_renderer = None`` and
    ``_viewer = None`` in its constructor.
    """

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_viewer"] = None
        state.pop("data", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.model, self.data = self.sim.model, self.sim.datas[0]

    @property
    def renderer(self) -> OffscreenRenderer:
        """The lazily created offscreen renderer (no GL context until the first render)."""
        if self._renderer is None:
            self._renderer = OffscreenRenderer(self.model, self._render_settings)
        return self._renderer

    def render(self):
        """An RGB (H, W, 3) uint8 image, a depth (H, W) float32 map (m), or a window."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode= to the env")
            return None
        if self.render_mode == "human":
            if self._viewer is None:
                require_display()
                from mujoco import viewer

                self._viewer = viewer.launch_passive(self.model, self.data)
            self._viewer.sync()
            return None
        return self.renderer.render(self.data, depth=self.render_mode == "depth_array")

    def close(self) -> None:
        """Release the GL context and any viewer window."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


def _positive_int(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")


def check_vector_args(num_envs: Any, render_mode: str | None, modes: Sequence[str],
                      autoreset_mode: AutoresetMode | str, max_episode_steps: Any) -> AutoresetMode:
    """Check a batched vector env's own arguments; return the autoreset mode as an enum."""
    _positive_int("num_envs", num_envs)
    if render_mode is not None and render_mode not in modes:
        raise ValueError(f"render_mode must be one of {list(modes)} or None, "
                         f"got {render_mode!r} (render_mode='human': use a single env)")
    try:
        mode = AutoresetMode(autoreset_mode)
    except ValueError as err:
        raise ValueError(f"autoreset_mode must be one of {[m.value for m in AutoresetMode]}, "
                         f"got {autoreset_mode!r}") from err
    if max_episode_steps is not None:
        try:
            _positive_int("max_episode_steps", max_episode_steps)
        except ValueError as err:
            raise ValueError(
                f"max_episode_steps must be a positive integer or None, got {max_episode_steps!r}") from err
    return mode


def vector_disturbances(disturbance: Disturbance | str | None | Sequence[Disturbance | str | None],
                        num_envs: int) -> list[Disturbance | None]:
    """One disturbance object per copy: a sequence is taken as given (each copy its own object),
    a single one (or a preset name) is deep-copied ``num_envs`` times."""
    if isinstance(disturbance, (list, tuple)):
        if len(disturbance) != num_envs:
            raise ValueError(
                f"disturbance: a sequence must have num_envs={num_envs} entries, got {len(disturbance)}")
        disturbances = [as_disturbance(item) for item in disturbance]
        if len({id(item) for item in disturbances if item is not None}) < sum(
                item is not None for item in disturbances):
            raise ValueError("disturbance: each env needs its own Disturbance object")
        return disturbances
    return copies(disturbance, int(num_envs))


def _reasons(task: Any, m: Any, rows: Sequence[int]) -> list[str]:
    """Why the task ended copies ``rows`` (its ``termination_reasons``, else "terminated")."""
    name = getattr(task, "termination_reasons", None)
    return list(name(m, rows)) if name is not None else ["terminated"] * len(rows)


def step_task(task: Any, sim: Any, *state: Any) -> tuple[Any, dict[str, Any], bool]:
    """The single env's task after the core's step of copy 0 (it stepped): (reward, terms,
    terminated), Python numbers from the core's :meth:`measurement_one` (``state``: what the env
    read of the core already, passed on to it). A termination ends the copy in the core (its
    reason from the task); a fault of the core terminates too.

    An unmodified default task (its ``fast_params`` not None: the class exactly, see
    :attr:`biped_env.walking.task.WalkTask.fast_params`) runs its fast path (``task.fast_one``:
    the same laws, on Python numbers, no namespace); any other task its methods."""
    m = sim.measurement_one(*state)
    if getattr(task, "fast_params", None) is not None:
        reward, terms, code = task.fast_one(m)
        if code and not sim.n_diverged:
            sim.end((0,), (task.terminations[code - 1][0],))
        return reward, terms, code != 0 or sim.n_diverged != 0
    terminated = task.get_termination(m)
    reward, terms = task.get_reward(m, terminated)
    if terminated and not sim.n_diverged:
        sim.end((0,), _reasons(task, m, (0,)))
    return reward, terms, bool(terminated) or sim.n_diverged != 0


def step_task_batch(task: Any, sim: Any) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The vector env's task after the core's step: (reward, terms), fresh (N,) arrays (0 for the
    copies not stepped) from the core's :meth:`measurements`. Copies the task terminates that
    stepped and had not ended are ended in the core, with the task's reasons.

    An unmodified default task (its ``fast_array`` not None) runs its compiled kernel
    (``task.fast_batch``: the same laws per copy, into one fresh (1 + terms, N) array whose rows
    are the reward and the terms); any other task its methods on the batch."""
    m = sim.measurements()
    all_stepped = sim.all_stepped
    if getattr(task, "fast_array", None) is not None:
        names = task.reward_terms
        out = np.empty((1 + len(names), sim.num))
        codes = np.empty(sim.num, dtype=np.int64)
        if task.fast_batch(m, out, codes):
            newly = codes != 0
            newly &= ~sim.diverged if all_stepped else sim.stepped & ~sim.diverged
            rows = np.flatnonzero(newly)
            if len(rows):
                reasons = task.terminations
                sim.end(rows, [reasons[code - 1][0] for code in codes[rows].tolist()])
        reward, terms = out[0], dict(zip(names, out[1:], strict=True))
    else:
        terminated = task.get_termination(m)
        reward, terms = task.get_reward(m, terminated)
        if terminated.dtype != np.bool_:
            terminated = terminated.astype(bool)
        if terminated.tobytes() != bytes(terminated.size):  # any (bytes: cheaper than .any() for small N)
            newly = terminated & ~sim.diverged if all_stepped else terminated & sim.stepped & ~sim.diverged
            rows = np.flatnonzero(newly)
            if len(rows):
                sim.end(rows, _reasons(task, m, rows))
        if all_stepped and any(reward is value for value in terms.values()):
            reward = reward.copy()  # (a task whose reward is one of its terms)
    if not all_stepped:  # copies held, ended or being reset get nothing
        absent = ~sim.stepped
        reward = np.where(absent, 0.0, reward)
        terms = {key: np.where(absent, 0.0, value) for key, value in terms.items()}
    return reward, terms
