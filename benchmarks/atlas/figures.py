"""Heatmaps of the robustness atlas (PNG, matplotlib headless), drawn from ``atlas.json``'s data."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plot_atlas", "plot_wins"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _axes_labels(ax, summary: dict[str, Any]) -> None:
    kins, masses = summary["k_in"], summary["mass_scale"]
    step = max(1, len(kins) // 7)
    ax.set_xticks(range(0, len(kins), step), [f"{k:.2g}" for k in kins[::step]], fontsize=7)
    ax.set_yticks(range(len(masses)), [f"×{m:g}" for m in masses], fontsize=7)
    ax.set_xlabel("K_in")
    ax.set_ylabel("robot mass / model")


def plot_atlas(summary: dict[str, Any], label: str, path: Path) -> Path:
    """ATE and DIE over K_in × mismatch for one filter: worst case over sensor noise, disturbance
    (seed means), one column per motor set; × = a cell that fails (falls, or unstable without
    the disturbance)."""
    from matplotlib.colors import LogNorm

    plt = _plt()
    heat = summary["per_filter"][label]["heatmaps"]
    acts = summary["actuators"]
    fig, axes = plt.subplots(2, len(acts), figsize=(5.2 * len(acts), 7.0), squeeze=False)
    for col, act in enumerate(acts):
        for row, (key, name) in enumerate((("ate", "ATE"), ("die", "disturbance-induced error"))):
            ax = axes[row][col]
            data = np.array([[np.nan if v is None else v for v in line] for line in heat[act][key]],
                            dtype=float)
            fell = np.array(heat[act]["fell"]) > 0
            finite = data[np.isfinite(data)]
            norm = LogNorm(vmin=max(finite.min(), 1e-5), vmax=finite.max()) if finite.size else None
            image = ax.imshow(np.where(fell, np.nan, data), origin="lower", aspect="auto", cmap="viridis",
                              norm=norm)
            ys, xs = np.nonzero(fell)
            ax.plot(xs, ys, "x", color="tab:red", ms=4, mew=1.0)
            _axes_labels(ax, summary)
            ax.set_title(f"{name} [rad], {act} motors", fontsize=9)
            fig.colorbar(image, ax=ax, fraction=0.046)
    fig.suptitle(f"AFC-CA, filter {label}: worst case over sensor noise × disturbance (seed means); "
                 "× = fails", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_wins(summary: dict[str, Any], path: Path) -> Path:
    """Per motor set (rows) and filter (columns): the fraction of conditions (sensor noise ×
    disturbance) in which AFC-CA's DIE is at most half of PD's, over K_in × mismatch; the white
    line encloses the cells where it is so in every condition."""
    plt = _plt()
    labels, acts = summary["filters"], summary["actuators"]
    fig, axes = plt.subplots(len(acts), len(labels), figsize=(4.6 * len(labels), 3.4 * len(acts)),
                             squeeze=False)
    for r, act in enumerate(acts):
        for c, label in enumerate(labels):
            ax = axes[r][c]
            data = np.array(summary["per_filter"][label]["by_actuators"][act]["win_fraction"], dtype=float)
            image = ax.imshow(data, origin="lower", aspect="auto", cmap="RdYlGn", vmin=0.0, vmax=1.0)
            if (data == 1.0).any():
                every = np.pad(data >= 1.0, 1).astype(float)  # a False border closes the line
                ax.contour(every, levels=[0.5], colors="white", linewidths=1.5,
                           extent=(-1, data.shape[1], -1, data.shape[0]))
            _axes_labels(ax, summary)
            ax.set_title(f"{act} motors, filter {label}", fontsize=9)
    fig.subplots_adjust(hspace=0.35)
    fig.colorbar(image, ax=axes.ravel().tolist(), fraction=0.02,
                 label="fraction of conditions AFC-CA ≥ 2× better")
    fig.suptitle("Where AFC-CA beats PD by ≥ 2× in disturbance-induced error (white: in every condition)",
                 fontsize=10)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path
