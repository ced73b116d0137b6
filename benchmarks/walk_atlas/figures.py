"""The walking atlas's figures (PNG, matplotlib headless), drawn from ``walk_atlas.json``'s data."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plot_walks", "plot_afc"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_walks(summary: dict[str, Any], path: Path) -> Path:
    """Where each controller walks: the share of its cells walked (over robot mass, sensor noise
    and seeds), controllers × conditions."""
    plt = _plt()
    data = np.array([[np.nan if v is None else v for v in row] for row in summary["walk_rate"]], dtype=float)
    names, labels = summary["conditions"], summary["controllers"]
    fig, ax = plt.subplots(figsize=(max(6.0, 0.28 * len(names) + 2.5), 0.38 * len(labels) + 2.6))
    image = ax.imshow(data, aspect="auto", cmap="RdYlGn", vmin=0.0, vmax=1.0)
    ax.set_xticks(range(len(names)), names, rotation=75, ha="right", fontsize=7)
    ax.set_yticks(range(len(labels)), labels, fontsize=8)
    fig.colorbar(image, ax=ax, fraction=0.03, label="share of cells walked")
    ax.set_title(f"Where each controller walks ({summary['episodes']:,} episodes of "
                 f"{summary['grid']['duration_s']:g} s; mass × sensor noise × seeds per square)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_afc(summary: dict[str, Any], path: Path) -> Path:
    """Per condition family: the cells where A walks and B does not (up) and the other way round
    (down), for AFC-CA against PD and for each controller with stepping against without."""
    plt = _plt()
    comps = list(summary["comparisons"].values())
    fig, axes = plt.subplots(1, max(1, len(comps)), figsize=(4.6 * max(1, len(comps)), 3.8), squeeze=False)
    for ax, c in zip(axes[0], comps, strict=False):
        fams = list(c["by_family"])
        helps = [c["by_family"][f]["helps"] for f in fams]
        hurts = [-c["by_family"][f]["hurts"] for f in fams]
        x = np.arange(len(fams))
        ax.bar(x, helps, color="tab:green", label=f"{c['a']} walks, {c['b']} not")
        ax.bar(x, hurts, color="tab:red", label=f"{c['b']} walks, {c['a']} not")
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xticks(x, fams, rotation=45, ha="right", fontsize=7)
        ax.set_ylabel("cells")
        ax.set_title(f"{c['a']} against {c['b']}", fontsize=9)
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
