"""Reproduce the paper's experiment (sections 3.2.1, 4, 5) and go past it.

    python -m benchmarks.paper --out results

writes into ``--out``: ``results.json`` (every number, the paper's beside ours, seed, versions,
machine, wall time), ``fig3a.png``/``fig3b.png`` (PD: joint angles, tracking errors),
``fig4a.png``/``fig4b.png`` (AFC-CA), ``fig_overlay.png`` (all controllers), ``kin_sweep.png`` +
``kin_sweep.json`` (ATE against K_in, section 3.2.1) and ``REPORT.md`` (generated, never edited).

ATE everywhere = mean over time (t = 0, Δt, …, 2 s) and over the five axes of |θ̄ᵢ − θᵢ|, rad
(:mod:`biped_env.metrics`).

This module is the *definition* of the experiment: which jobs (a controller kind + parameters +
a :class:`~biped_env.experiments.Scenario` + a seed) run, on the sweep library
:mod:`biped_env.experiments` (batching, process pool). The analysis of the K_in curve is in
:mod:`benchmarks.paper.analysis`, the figures in :mod:`benchmarks.paper.figures`, the report in
:mod:`benchmarks.paper.report`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from benchmarks.common import cli_parser, jsonable
from benchmarks.paper import comparison
from benchmarks.paper.analysis import (
    DURATION,
    FILTER_STUDY,
    KIN_RANGE,
    MARGIN_K_IN,
    PAPER,
    PD_MODES,
    filter_study,
    find_optimum,
    good_range,
    kin_grid,
    kin_sweep,
    merge_sweeps,
    refine_grid,
    stability_limit,
    tau_label,
)
from benchmarks.paper.comparison import COMPARATORS
from benchmarks.paper.figures import plot_angles, plot_errors, plot_overlay, plot_sweep
from benchmarks.paper.report import print_summary, write_report
from benchmarks.paper.robust import (
    critically_damped_settling,
    disturbance_metrics,
    disturbance_metrics_of_jobs,
    late_error_peaks,
    mismatch_sweep,
    robust_choice,
)
from benchmarks.tuning.experiment import dob_vs_afc
from biped_env.experiments import Job, Scenario, job, run_batch, run_episode, run_jobs
from biped_env.experiments.provenance import machine, versions
from biped_env.metrics import ATE_DEFINITION

# Per-step trajectories stay out of the JSON (figures are drawn from them).
_DROP = ("trajectory",)

__all__ = ["PAPER", "Scenario", "Job", "job", "run_batch", "run_episode", "run_jobs", "kin_sweep",
           "kin_grid", "refine_grid", "find_optimum", "good_range", "stability_limit", "filter_study",
           "DURATION", "FILTER_STUDY", "KIN_RANGE", "MARGIN_K_IN", "PD_MODES", "main", "build_parser"]


def _parse_tau(text: str) -> float | None:
    if text.lower() in ("none", "off", "0"):
        return None
    value = float(text)
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"--filter-tau must be positive seconds or 'none', got {text!r}")
    return value


def _positive(text: str) -> float:
    value = float(text)
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    from controllers import DEFAULT_FILTER_TAU

    ap = cli_parser("python -m benchmarks.paper",
                "Reproduce the paper's experiment (sections 3.2.1, 4 and 5: PD, AFC-CA and its K_in sweep,\n"
                "computed torque) and go past it (robustness, disturbance variety, every controller side\n"
                "by side). Writes results.json, the figures, REPORT.md and pd_vs_afc.mp4 into --out.")
    ap.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    ap.add_argument("--amplitude", type=float, default=50.0,
                    help="disturbance pulse amplitude, N·m (the paper's is 50)")
    ap.add_argument("--noise", action=argparse.BooleanOptionalAction, default=False,
                    help="realistic sensor noise in the paper scenario (off: ideal sensors)")
    ap.add_argument("--kin", type=_positive, default=None,
                    help="AFC-CA K_in for the main runs (default: the optimum the sweep finds)")
    ap.add_argument("--filter-tau", type=_parse_tau, default=DEFAULT_FILTER_TAU,
                    help="AFC-CA's low-pass time constant on the estimate Q', s, or 'none'")
    ap.add_argument("--quick", action="store_true", help="fewer sweep points, no filter study (for CI)")
    ap.add_argument("--seed", type=int, default=0, help="seed of every run")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                    help="processes for the runs (min(2, CPU count) here)")
    ap.add_argument("--no-video", action="store_true", help="do not write pd_vs_afc.mp4")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    ap.add_argument("--hardware", action="store_true",
                    help="run the hardware scenario instead (the same as python -m benchmarks.hardware)")
    return ap


def write_video(out: Path, enabled: bool, scenario: Scenario, afc_kwargs: dict[str, Any]) -> str | None:
    """``out/pd_vs_afc.mp4``: PD and AFC-CA side by side in ``scenario`` (issue 4)."""
    if not enabled:
        return None
    from biped_env.video import write_paper_comparison

    env_kwargs = {"disturbance": scenario.make_disturbance(), **scenario.env_kwargs(nominal=True)}
    return str(write_paper_comparison(out, env_kwargs=env_kwargs, afc_kwargs=afc_kwargs).path)




def _dist_fields(d: dict[str, Any] | None) -> dict[str, Any]:
    """The §5 columns of a table row (None where a run diverged)."""
    d = d or {}
    return {"disturbance_induced_error": d.get("disturbance_induced_error"),
            "ate_after_t0": d.get("ate_after_t0"), "pulse_peak_error_max": d.get("pulse_peak_error_max"),
            "pulse_recovery_time_max": d.get("pulse_recovery_time_max")}


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    args = build_parser().parse_args(argv)
    if args.hardware:
        from benchmarks.hardware import experiment as hardware

        return hardware.main(["--out", str(args.out), "--seed", str(args.seed)]
                             + ["--quick"] * args.quick + ["--no-progress"] * args.no_progress)
    t_start = time.perf_counter()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    from biped_env.sim.sensors import REALISTIC_NOISE
    from biped_env.world.references import PAPER_TARGET

    seed, tau = args.seed, args.filter_tau
    runner_kw = {"workers": max(1, args.workers), "progress": not args.no_progress}
    paper = Scenario("paper", "paper", amplitude=args.amplitude, noise=args.noise)

    # 1. K_in sweep (section 3.2.1): coarse log grid + refinement near the best point.
    n_coarse, n_fine = (9, 4) if args.quick else (19, 10)
    coarse = kin_grid(n_coarse)
    first = kin_sweep(coarse, paper, tau, seed, run_jobs, desc="K_in sweep (coarse)", **runner_kw)
    fine = refine_grid(coarse, first["ate"], n_fine)
    second = kin_sweep(fine, paper, tau, seed, run_jobs, desc="K_in sweep (refine)", **runner_kw)
    sweep = merge_sweeps(first, second)
    # The bare loop (no filter), and the filter study (other constants) on the coarse grid.
    others = [t for t in FILTER_STUDY if t != tau] if not args.quick else [None] if tau is not None else []
    other_sweeps = [kin_sweep(coarse, paper, t, seed, run_jobs, desc=f"K_in sweep, τ={tau_label(t)}",
                              **runner_kw) for t in others]
    unfiltered = next((s for s in [sweep, *other_sweeps] if s["filter_tau"] is None), None)
    k_in = args.kin if args.kin is not None else sweep["optimum"]["k_in"]
    if k_in is None:
        raise SystemExit("no stable K_in in the sweep: pass --kin")
    # The same K_in grid on robots with every link mass and inertia ×0.8 / ×1.2 (controller
    # nominal), with the disturbance metrics (issue 9 §5–6), on the sweep library.
    mismatch_kins = sweep["k_in"] if not args.quick else sorted(  # CI: every other point
        set(sweep["k_in"][::2]) | {k for k in (sweep["optimum"]["k_in"],) if k is not None})
    mismatch = mismatch_sweep(mismatch_kins, paper, tau, seed, workers=runner_kw["workers"],
                              progress=runner_kw["progress"])
    robust_k = robust_choice(mismatch, stability_limit(sweep), sweep["optimum"]["k_in"])

    # 2. The paper scenario, every controller, with and without the disturbance.
    nodist = dataclasses.replace(paper, name="none", disturbance="none")
    specs = [
        job("pd", paper, seed, True, "pd_inertia", mode="inertia"),
        job("pd", paper, seed, True, "pd_direct", mode="direct"),
        job("afc", paper, seed, True, "afc", k_in=k_in, filter_tau=tau),
        job("afc", paper, seed, False, "afc_k_in_1", k_in=1.0, filter_tau=tau),
        job("ct", paper, seed, True, "ct"),
        job("pd", nodist, seed, False, "pd_inertia_nodist", mode="inertia"),
        job("pd", nodist, seed, False, "pd_direct_nodist", mode="direct"),
        job("afc", nodist, seed, False, "afc_nodist", k_in=k_in, filter_tau=tau),
        job("ct", nodist, seed, True, "ct_nodist"),
    ] + [job(kind, scen, seed, scen is paper, kind if scen is paper else f"{kind}_nodist")
         for scen in (paper, nodist) for kind in COMPARATORS.values()]
    # AFC-CA at the robust K_in (§6), with its twin: run on their own (batched with the other
    # AFC-CA runs they would change those runs' last bits).
    robust_specs = [] if robust_k["k_in"] is None else [
        job("afc", scen, seed, True, name, k_in=robust_k["k_in"], filter_tau=tau)
        for scen, name in ((paper, "afc_robust"), (nodist, "afc_robust_nodist"))]
    # Every disturbed run with its undisturbed twin recorded, for the metrics of §5.
    specs = [dataclasses.replace(s, record=True) if s.label.endswith("_nodist") else s for s in specs]
    # 3. Past the paper: sensor noise, model mismatch, disturbance variety.
    noisy = dataclasses.replace(paper, name="noise", noise=True)
    robust = [
        job("pd", noisy, seed, False, "noise|PD (inertia)", mode="inertia"),
        job("pd", noisy, seed, False, "noise|PD (direct)", mode="direct"),
        job("afc", noisy, seed, False, "noise|AFC-CA", k_in=k_in, filter_tau=tau),
        job("ct", noisy, seed, False, "noise|computed torque"),
    ] + [job(kind, noisy, seed, False, f"noise|{name}") for name, kind in COMPARATORS.items()] + [
        job("ct", paper, seed, False, f"model mass ×{s:g}|computed torque", mass_scale=s)
        for s in (0.5, 0.8, 1.2, 1.5)]
    for scale in (0.8, 1.2):
        heavy = dataclasses.replace(paper, name=f"robot ×{scale:g}", plant_mass_scale=scale)
        case = f"robot mass ×{scale:g}, controllers nominal"
        robust += [job("pd", heavy, seed, False, f"{case}|PD (inertia)", mode="inertia"),
                   job("afc", heavy, seed, False, f"{case}|AFC-CA", k_in=k_in, filter_tau=tau),
                   job("afc", heavy, seed, False, f"{case}|AFC-CA K_in=1", k_in=1.0, filter_tau=tau),
                   job("ct", heavy, seed, False, f"{case}|computed torque")]
        robust += [job(kind, heavy, seed, False, f"{case}|{name}") for name, kind in COMPARATORS.items()]
    variety_scen = {
        f"pulses {3 * args.amplitude:g} N·m (3×)": dataclasses.replace(paper, amplitude=3 * args.amplitude),
        f"sinusoid {args.amplitude:g} N·m, 2 Hz": dataclasses.replace(paper, disturbance="sinusoid"),
        "torso push 400 N, 0.1 s at 0.5 s": dataclasses.replace(paper, disturbance="push"),
    }
    variety_ctrl = {"PD (inertia)": ("pd", {"mode": "inertia"}), "PD (direct)": ("pd", {"mode": "direct"}),
                    "AFC-CA": ("afc", {"k_in": k_in, "filter_tau": tau}), "computed torque": ("ct", {}),
                    **{name: (kind, {}) for name, kind in COMPARATORS.items()}}
    variety = [job(kind, scen, seed, False, f"{sname}|{cname}", **params)
               for sname, scen in variety_scen.items() for cname, (kind, params) in variety_ctrl.items()]
    afc_params = {"k_in": k_in, "filter_tau": tau}
    side_by_side = comparison.jobs(paper, seed, afc_params)  # every controller, one table
    results = run_jobs(specs + robust + variety + side_by_side, desc="controllers", **runner_kw)
    runs = {r["label"]: r for r in results[: len(specs)]}
    rob = results[len(specs): len(specs) + len(robust)]
    var = results[len(specs) + len(robust): len(specs) + len(robust) + len(variety)]
    compared_runs = results[len(specs) + len(robust) + len(variety):]
    robust_afc = None if robust_k["k_in"] is None else {"k_in": robust_k["k_in"], "filter_tau": tau}
    if robust_specs:
        runs.update({r["label"]: r for r in run_jobs(robust_specs, desc="robust K_in", **runner_kw)})
        compared_runs = compared_runs + run_jobs(comparison.jobs(paper, seed, afc_params, robust_afc),
                                                 desc="robust K_in, side by side", **runner_kw)
    compared = comparison.table(compared_runs, afc_params, robust_afc)
    windows = paper.disturbance_windows()
    for key in [k for k in runs if f"{k}_nodist" in runs]:
        run, twin = runs[key], runs[f"{key}_nodist"]
        if run["status"] != "unstable" and twin["status"] != "unstable":
            run["disturbance"] = disturbance_metrics(run, twin, windows)
            twin["disturbance"] = disturbance_metrics(twin, twin, [])
    if runs["afc"]["status"] != "unstable":
        runs["afc"]["late_error_peaks"] = late_error_peaks(runs["afc"]["trajectory"], windows)

    # 4. Figures.
    plot_angles(runs["pd_inertia"]["trajectory"], "Figure 3a – Actual joint angle θi from PD",
                out / "fig3a.png")
    plot_errors(runs["pd_inertia"]["trajectory"], "Figure 3b – Tracking error TEi from PD", out / "fig3b.png")
    plot_angles(runs["pd_direct"]["trajectory"], "Figure 3a (direct PD reading) – Actual joint angle θi",
                out / "fig3a_pd_direct.png")
    plot_errors(runs["pd_direct"]["trajectory"], "Figure 3b (direct PD reading) – Tracking error TEi",
                out / "fig3b_pd_direct.png")
    plot_angles(runs["afc"]["trajectory"], "Figure 4a – Actual joint angle θi from AFC-CA", out / "fig4a.png")
    plot_errors(runs["afc"]["trajectory"], "Figure 4b – Tracking error TEi from AFC-CA", out / "fig4b.png")
    labels = {"pd_inertia": "PD (inertia)", "pd_direct": "PD (direct)", "afc": f"AFC-CA K_in={k_in:.3g}",
              "ct": "computed torque", **{kind: name for name, kind in COMPARATORS.items()}}
    plot_overlay({labels[k]: runs[k] for k in labels if runs[k]["status"] == "stable"},
                 out / "fig_overlay.png")
    sweeps_for_plot = [sweep, *other_sweeps]
    plot_sweep(sweeps_for_plot, tau, out / "kin_sweep.png", pd_ate=runs["pd_inertia"].get("ate"),
               mismatch=mismatch, robust=robust_k)

    # 5. Numbers.
    floor = runs["ct_nodist"]["ate"]  # exact model, no disturbance: the outer loop's own transient
    ours = {
        "ate_pd_inertia": runs["pd_inertia"].get("ate"), "ate_pd_direct": runs["pd_direct"].get("ate"),
        "ate_afc": runs["afc"].get("ate"), "ate_ct": runs["ct"].get("ate"),
        "k_in": k_in, "k_in_optimum": sweep["optimum"]["k_in"], "filter_tau": tau,
        "ate_step_floor": floor,
        "k_in_robust": robust_k["k_in"],
        # settling into 0.16 % that follows from λ alone (e = (1 + λt)·e^(−λt)), and computed torque's
        "settling_critically_damped_0p16pct": critically_damped_settling(30.0, PAPER["afc_settling_band"]),
        "settling_ct_axis1_0p16pct": runs["ct"].get("settling_time_paper_0p16pct_until_0.5s", [None])[0],
    }
    ok = all(ours[k] is not None for k in ("ate_pd_inertia", "ate_pd_direct", "ate_afc"))
    ours["afc_over_pd_inertia"] = ours["ate_afc"] / ours["ate_pd_inertia"] if ok else None
    ours["afc_over_pd_direct"] = ours["ate_afc"] / ours["ate_pd_direct"] if ok else None
    sweep_json = {"scenario": paper.describe(), "ate_definition": ATE_DEFINITION,
                  "main": sweep, "others": other_sweeps, "mismatch": mismatch, "robust": robust_k}
    (out / "kin_sweep.json").write_text(json.dumps(jsonable(sweep_json, drop=_DROP), indent=1))
    # §5 for the robustness and variety tables: each job rerun beside its undisturbed twin.
    extra = disturbance_metrics_of_jobs(robust + variety, run_jobs, desc="disturbance twins", **runner_kw)
    rob_dist, var_dist = extra[: len(robust)], extra[len(robust):]
    var_table: dict[str, dict[str, Any]] = {}
    for r, d in zip(var, var_dist, strict=True):
        sname, cname = r["label"].split("|")
        var_table.setdefault(sname, {})[cname] = {"ate": r.get("ate"), "status": r["status"],
                                                  "max_error_after_t0": r.get("max_error_after_t0"),
                                                  **_dist_fields(d)}
    res: dict[str, Any] = {
        "ate_definition": ATE_DEFINITION,
        "paper": PAPER,
        "ours": ours,
        "runs": {k: jsonable(v, drop=_DROP) for k, v in runs.items()},
        "sweep": sweep,
        "sweep_other_filters": other_sweeps,
        "unfiltered_stability_limit": None if unfiltered is None else stability_limit(unfiltered),
        "unfiltered_divergence_limit": (None if unfiltered is None
                                        else stability_limit(unfiltered, statuses=("unstable",))),
        "stability_limit": stability_limit(sweep),
        "kin_mismatch": mismatch,
        "kin_robust": robust_k,
        "filter_study": (filter_study([first, *other_sweeps], tau, stability_limit(sweep))
                         if len(other_sweeps) > 1 else None),
        "robustness": [{"case": r["label"].split("|")[0], "controller": r["label"].split("|")[1],
                        "ate": r.get("ate"), "status": r["status"],
                        "max_error_after_t0": r.get("max_error_after_t0"), **_dist_fields(d)}
                       for r, d in zip(rob, rob_dist, strict=True)],
        "noise_levels": dataclasses.asdict(REALISTIC_NOISE),
        "comparison": compared,
        "dob_vs_afc": dob_vs_afc(seed),
        "variety": var_table,
        "variety_controllers": list(variety_ctrl),
        "variety_note": "AFC-CA keeps its tuned K_in and filter; computed torque has the exact model; "
                        "sliding mode, DOB, ADRC and TDC keep their defaults (python -m benchmarks.tuning).",
        "config": {"target": list(PAPER_TARGET), "scenario": paper.describe(), "amplitude": args.amplitude,
                   "noise": args.noise, "filter_tau": tau, "filter_tau_label": tau_label(tau),
                   "k_in_source": "--kin" if args.kin is not None else "sweep optimum", "quick": args.quick,
                   "duration_s": DURATION, "dt_s": 0.001, "bandwidth_per_s": 30.0},
        "seed": seed,
        "versions": versions(),
        "machine": {**machine(), "workers": runner_kw["workers"]},
    }
    res["video"] = write_video(out, not args.no_video, paper, {"k_in": k_in, "filter_tau": tau})
    res["wall_time_s"] = time.perf_counter() - t_start
    (out / "results.json").write_text(json.dumps(jsonable(res, drop=_DROP), indent=1))
    write_report(res, out / "REPORT.md")
    print_summary(res)
    return res


if __name__ == "__main__":
    main()
