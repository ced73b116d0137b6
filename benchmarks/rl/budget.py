"""A training budget for Stable-Baselines3 runs: a wall-clock limit and the learning curve."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["budget_callback"]


def budget_callback(wall_s: float, summarize: Callable[[list[int]], dict[str, Any]] | None = None,
                    log: Path | None = None):
    """A Stable-Baselines3 callback that stops training after ``wall_s`` s of wall time and records,
    at the end of each rollout, the finished training episodes' count, mean return and mean length
    (``.curve``; with ``summarize``, its fields of the episode lengths too; with ``log``, each point
    appended to that file as a JSON line). ``.stopped_by`` is "wall" or "steps"."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Budget(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.start = time.perf_counter()
            self.curve: list[dict[str, Any]] = []
            self.stopped_by = "steps"
            self._returns: list[float] = []
            self._lengths: list[int] = []

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                if "episode" in info:
                    self._returns.append(float(info["episode"]["r"]))
                    self._lengths.append(int(info["episode"]["l"]))
            if time.perf_counter() - self.start > wall_s:
                self.stopped_by = "wall"
                return False
            return True

        def _on_rollout_end(self) -> None:
            if not self._returns:
                return
            point = {"steps": int(self.num_timesteps), "wall_s": round(time.perf_counter() - self.start, 1),
                     "episodes": len(self._returns), "mean_return": float(np.mean(self._returns)),
                     "mean_length": float(np.mean(self._lengths))}
            if summarize is not None:
                point.update(summarize(self._lengths))
            self.curve.append(point)
            self._returns, self._lengths = [], []
            if log is not None:
                with log.open("a") as f:
                    f.write(json.dumps(point) + "\n")

    return Budget()
