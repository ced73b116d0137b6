"""The paper's figures (3a/3b, 4a/4b), the controller overlay and the K_in tuning curve, as PNG.

Each function takes result dicts of :func:`biped_env.experiments.run_batch` (trajectories kept
with ``record=True``) and writes one file; matplotlib runs headless (Agg).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.paper.analysis import PAPER

__all__ = ["plot_angles", "plot_errors", "plot_overlay", "plot_sweep"]

AXIS_LABELS = [f"θ{i}" for i in range(1, 6)]
COLORS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_angles(traj: dict[str, np.ndarray], title: str, path: Path) -> None:
    """Figure 3a/4a: actual joint angles θᵢ [rad] against time [s], references dashed."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i in range(5):
        ax.plot(traj["time"], traj["theta"][:, i], color=COLORS[i], label=f"θ{i + 1}")
        ax.plot(traj["time"], traj["theta_ref"][:, i], color=COLORS[i], ls="--", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint angle θi [rad]")
    ax.set_xlim(0, traj["time"][-1])
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(ncol=5, fontsize=8, title="dashed: reference θ̄i", title_fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_errors(traj: dict[str, np.ndarray], title: str, path: Path) -> None:
    """Figure 3b/4b: tracking errors TEᵢ = θ̄ᵢ − θᵢ [rad] against time [s]."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i in range(5):
        ax.plot(traj["time"], traj["error"][:, i], color=COLORS[i], label=f"TE{i + 1}")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tracking error TEi [rad]")
    ax.set_xlim(0, traj["time"][-1])
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(ncol=5, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_overlay(runs: dict[str, dict[str, Any]], path: Path) -> None:
    """All controllers: TEᵢ per axis (one panel per axis), plus the mean |TE| over the axes."""
    plt = _plt()
    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    for label, run in runs.items():
        traj = run["trajectory"]
        for i in range(5):
            axes.flat[i].plot(traj["time"], traj["error"][:, i], lw=1.0, label=label)
        axes.flat[5].plot(traj["time"], np.abs(traj["error"]).mean(axis=1), lw=1.0,
                          label=f"{label} (ATE {run['ate']:.4f} rad)")
    for i in range(5):
        axes.flat[i].set_ylabel(f"TE{i + 1} [rad]")
        axes.flat[i].grid(alpha=0.3)
    axes.flat[5].set_ylabel("mean over axes |TEi| [rad]")
    axes.flat[5].set_yscale("log")
    axes.flat[5].grid(alpha=0.3)
    axes.flat[5].legend(fontsize=7)
    axes.flat[0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("Tracking error of every controller, paper scenario")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_sweep(sweeps: Sequence[dict[str, Any]], main_tau: float | None, path: Path,
               pd_ate: float | None = None, mismatch: dict[str, Any] | None = None,
               robust: dict[str, Any] | None = None) -> None:
    """ATE against K_in (log x), one curve per filter constant; unstable points as ×, optimum ★;
    with ``mismatch``/``robust``: the worst ATE over the mismatched robots and the robust K_in ◆."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 5))
    finite = [a for s in sweeps for a in s["ate"] if a is not None]
    top = max(finite) * 1.6 if finite else 1.0
    for n, sweep in enumerate(sweeps):
        color = f"C{n}"
        tau = sweep["filter_tau"]
        label = "no filter" if tau is None else f"filter τ = {tau * 1e3:g} ms"
        main = tau == main_tau
        kins = np.array(sweep["k_in"])
        ates = np.array([np.nan if a is None else a for a in sweep["ate"]])
        ax.plot(kins, ates, "o-" if main else ".-", color=color, lw=2.0 if main else 0.8,
                ms=4 if main else 3, label=label + (" (chosen)" if main else ""))
        bad = np.array([s != "stable" for s in sweep["status"]])
        if bad.any():
            ax.plot(kins[bad], np.full(bad.sum(), top * (1.0 + 0.05 * n)), "x", color=color, ms=6)
        opt = sweep["optimum"]
        if opt["k_in"] is not None and main:
            ax.plot([opt["k_in"]], [opt["ate"]], "*", color="k", ms=14, zorder=5,
                    label=f"optimum K_in = {opt['k_in']:.3g} (ATE {opt['ate']:.4f} rad)")
    if mismatch is not None:
        kins = np.array(mismatch["k_in"])
        worst = np.array([np.nan if w is None else w for w in mismatch["worst_ate"]])
        scales = " / ".join(f"×{s:g}" for s in mismatch["scales"])
        ax.plot(kins, worst, "s--", color="k", lw=1.2, ms=3,
                label=f"worst ATE over robots {scales} (controller nominal)")
        failed = np.isnan(worst)
        if failed.any():
            ax.plot(kins[failed], np.full(failed.sum(), top * 1.35), "x", color="k", ms=6)
    if robust is not None and robust.get("k_in") is not None:
        margin = robust.get("gain_margin")
        ax.plot([robust["k_in"]], [robust["worst_ate"]], "D", color="C3", ms=10, zorder=6,
                label=f"robust K_in = {robust['k_in']:.3g} (worst ATE {robust['worst_ate']:.4f} rad"
                      + ("" if margin is None else f", gain margin {margin:.2f}") + ")")
    if pd_ate is not None:
        ax.axhline(pd_ate, color="gray", ls=":", label=f"pure PD (ATE {pd_ate:.4f} rad)")
    ax.axvline(PAPER["k_in_optimum"], color="gray", ls="--", lw=0.8, label="paper's optimum K_in = 4.2")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("K_in (coefficient of the estimated inertia matrix, eq. 10)")
    ax.set_ylabel("ATE [rad] (mean over time and 5 axes of |θ̄i − θi|)")
    ax.set_title("AFC-CA tuning curve (section 3.2.1); × at the top = unstable / limit cycle")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="center right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
