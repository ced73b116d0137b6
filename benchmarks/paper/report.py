"""REPORT.md of the paper run, generated from results.json's content (never hand-edited), and the
console summary. Every sentence with a number or a comparison is computed from the runs."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from benchmarks.paper import comparison
from benchmarks.paper.analysis import DURATION, MARGIN_K_IN, PAPER, interval

__all__ = ["write_report", "print_summary", "kept_blocks"]

def _fmt(x: Any, digits: int = 4) -> str:
    if x is None:
        return "—"
    if isinstance(x, float):
        return f"{x:.{digits}g}" if abs(x) < 1e-3 or abs(x) >= 1e4 else f"{x:.{digits}f}"
    return str(x)


def _compare_settle(ours: float) -> str:
    paper = PAPER["afc_axis1_settling_time"]
    if abs(ours - paper) <= 0.1 * paper:
        diff = 100 * abs(ours - paper) / paper
        return f"ours ({ours:.3f} s) is within {diff:.0f} % of the paper's {paper} s."
    return f"ours settles {'faster' if ours < paper else 'slower'} than the paper's {paper} s."


def _row_ate(results: dict[str, Any], key: str) -> str:
    run = results[key]
    return _fmt(run.get("ate")) if run["status"] == "stable" else run["status"]


def _robustness_note(rows: Sequence[dict[str, Any]], runs: dict[str, Any]) -> str:
    """Sentences on the robustness rows (generated from the numbers)."""
    def get(case: str, ctrl: str) -> dict[str, Any] | None:
        return next((r for r in rows if r["case"].startswith(case) and r["controller"] == ctrl), None)

    nominal = {"PD (inertia)": "pd_inertia", "PD (direct)": "pd_direct", "AFC-CA": "afc",
               "computed torque": "ct", **{name: kind for name, kind in comparison.COMPARATORS.items()}}
    changes = []
    for ctrl, key in nominal.items():
        row = get("noise", ctrl)
        if row and row["ate"] is not None and key in runs and runs[key].get("ate"):
            changes.append(f"{ctrl} {100 * (row['ate'] / runs[key]['ate'] - 1):+.1f} %")
    text = "Sensor noise changes the ATE by " + ", ".join(changes) + ". "
    ct_rows = [r for r in rows if r["case"].startswith("model mass") and r["ate"] is not None]
    if ct_rows and runs["ct"].get("ate"):
        worst = max(ct_rows, key=lambda r: r["ate"])
        text += (f"Computed torque with a wrong mass model is worst at {worst['case']} "
                 f"({100 * (worst['ate'] / runs['ct']['ate'] - 1):+.0f} % ATE). ")
    tuned, unit = get("robot mass ×0.8", "AFC-CA"), get("robot mass ×0.8", "AFC-CA K_in=1")
    if tuned is None or unit is None:
        return text
    text += ("Plant mismatch (the robot lighter or heavier than the constants the controllers were "
             "built from): ")
    if tuned["status"] != "stable":
        text += ("AFC-CA at the tuned optimum K_in falls into a torque-limit cycle on a 20 % lighter robot, "
                 "because a lighter robot raises the effective K_in past the stability edge the optimum "
                 "sits on; ")
    else:
        text += "AFC-CA at the tuned optimum K_in stays stable on a 20 % lighter robot; "
    text += ("with K_in = 1 it " + ("stays stable" if unit["status"] == "stable" else "is unstable too")
             + f" (ATE {_fmt(unit['ate'])} rad). On a real robot, back off from the optimum.")
    return text


def _foot_note() -> str:
    from benchmarks.hardware.experiment import target_com_x
    from biped_env.model.foot import DEFAULT_FOOT as f

    return ("Foot tipping/slipping: time during which a real stance foot (the env's default `FootParams`: "
            f"heel {f.heel:g} m, toe {f.toe:g} m, μ = {f.friction:g}) would tip (CoP outside the sole) or "
            "slip (|Fx| > μ·Fz) under what the pin supplies; at θ̄ the CoM alone is "
            f"{target_com_x():.3f} m ahead of the ankle, so this foot tips for most of every run (the "
            "hardware scenario below uses a long foot).")


def _band(res: dict[str, Any]) -> float:
    from benchmarks.paper.robust import RECOVERY_BAND

    for run in res["runs"].values():
        if (run.get("disturbance") or {}).get("band") is not None:
            return run["disturbance"]["band"]
    return RECOVERY_BAND


def _lambda_note(ours: dict[str, Any]) -> str:
    ideal, ct = ours.get("settling_critically_damped_0p16pct"), ours.get("settling_ct_axis1_0p16pct")
    if ideal is None:
        return ""
    return (" This number follows from λ alone: the ideal critically damped loop e = (1 + λt)·e^(−λt) "
            f"(λ = 30/s) enters the band at {ideal:.3f} s, and computed torque settles at "
            + ("—" if ct is None else f"{ct:.3f} s") + ", so agreement here says little about AFC-CA itself.")


def _late_peaks_note(afc: dict[str, Any]) -> str:
    peaks = afc.get("late_error_peaks") or []
    if not peaks:
        return "no pulse after 0.54 s."
    at_end = all(abs(p["time"] - p["pulse_end"]) <= 0.002 for p in peaks)
    times = ", ".join(f"{p['time']:.3f}" for p in peaks)
    axes = sorted({p["axis"] for p in peaks})
    where = ("at the end of each pulse" if at_end else "after the pulses' starts")
    return (f"the largest errors after 0.54 s come {where} (t = {times} s, axis "
            f"{', '.join(map(str, axes))}): while a pulse is on, the one-sample-late, filtered estimate "
            "lags it, and the error it lets through peaks as the pulse switches off.")


def _dist(res: dict[str, Any], key: str, field: str) -> Any:
    run = res["runs"].get(key) or {}
    return (run.get("disturbance") or {}).get(field)


def _disturbance_rows(res: dict[str, Any]) -> list[tuple[str, str, str, str]]:
    """Headline rows for the metrics that isolate disturbance rejection (issue 9 §5)."""
    keys = {"PD (inertia)": "pd_inertia", "PD (direct)": "pd_direct", "AFC-CA": "afc",
            "computed torque": "ct"}
    die = {n: _dist(res, k, "disturbance_induced_error") for n, k in keys.items()}
    if any(v is None for v in die.values()):
        return []
    quiet = {n: _dist(res, k, "ate_undisturbed") for n, k in keys.items()}
    late = {n: _dist(res, k, "ate_after_t0") for n, k in keys.items()}
    peak = {n: _dist(res, k, "pulse_peak_error_max") for n, k in keys.items()}
    rec = {n: _dist(res, k, "pulse_recovery_time_max") for n, k in keys.items()}
    afc_ate = res["runs"]["afc"]["ate"]
    pd_ate = res["runs"]["pd_inertia"]["ate"]
    best = min(die, key=die.get)
    text_die = (f"The part of the error the pulses cause (the same run without them as reference). "
                f"AFC-CA's ATE {afc_ate:.4f} rad is {quiet['AFC-CA']:.4f} rad without pulses (the step "
                f"transient) plus {die['AFC-CA']:.4f} rad from them; PD (inertia)'s {pd_ate:.4f} rad is "
                f"{quiet['PD (inertia)']:.4f} rad without pulses (transient and gravity offset) plus "
                f"{die['PD (inertia)']:.4f} rad. Against the pulses AFC-CA is "
                f"{die['PD (inertia)'] / die['AFC-CA']:.1f}× better than PD (inertia), "
                f"{die['PD (direct)'] / die['AFC-CA']:.1f}× better than PD (direct), and "
                f"{die['computed torque'] / die['AFC-CA']:.1f}× better than computed torque; lowest: {best}. "
                "The paper reports no such number.")
    fmt = ", ".join(f"{n} {_fmt(v)}" for n, v in die.items())
    rows = [(r"disturbance-induced error (mean \|θ_pulses − θ_no pulses\|)", "—", fmt, text_die),
            ("ATE after 0.54 s (after the step transient)", "—",
             ", ".join(f"{n} {_fmt(v)}" for n, v in late.items()),
             f"The ATE over t ≥ 0.54 s leaves the step's transient out: {min(late, key=late.get)} lowest "
             f"({min(late.values()):.4f} rad).")]
    recs = ", ".join(f"{n} {'not recovered' if rec[n] is None else _fmt(rec[n], 3) + ' s'}" for n in keys)
    rows.append(("per pulse: largest peak deviation / slowest recovery into "
                 f"{1000 * _band(res):g} mrad", "—", ", ".join(f"{n} {_fmt(v)}" for n, v in peak.items())
                 + " rad / " + recs,
                 "Peak of \\|θ_pulses − θ_no pulses\\| over the five axes from each pulse's start to "
                 "the next, and the time from its start until the deviation stays within the band "
                 "(largest over the pulses)."))
    return rows


def _robust_rows(res: dict[str, Any]) -> list[tuple[str, str, str, str]]:
    rob = res.get("kin_robust") or {}
    if rob.get("k_in") is None:
        return []
    scales = " / ".join(f"×{s:g}" for s in res["kin_mismatch"]["scales"])
    statuses = rob.get("nominal_optimum_statuses") or {}
    failing = [f"×{s}" for s, st in statuses.items() if st != "stable"]
    nominal_text = (f"The nominal optimum K_in = {_fmt(rob['nominal_optimum'], 3)} sits at the stability "
                    f"edge (gain margin {_fmt(rob['nominal_gain_margin'], 3)})"
                    + (f" and is not stable on the robot {', '.join(failing)} (limit cycle or divergence)"
                       if failing else f"; its worst ATE is {_fmt(rob['nominal_optimum_worst_ate'])} rad"))
    return [("robust K_in (least worst ATE over robots " + scales + ", controller nominal)", "—",
             f"{_fmt(rob['k_in'], 3)}: worst ATE {_fmt(rob['worst_ate'])} rad, nominal ATE "
             f"{_fmt(rob['nominal_ate'])} rad, gain margin {_fmt(rob['gain_margin'], 3)} "
             f"({_fmt(rob['gain_margin_db'], 2)} dB) to the edge",
             nominal_text + f". Recommended: the robust K_in = {_fmt(rob['k_in'], 3)}, which gives up "
             f"{100 * (rob['nominal_ate'] / res['sweep']['optimum']['ate'] - 1):.0f} % of nominal ATE for a "
             "loop that survives a ±20 % wrong model.")]


def _recovery_cell(ate: float | None, recovery: float | None) -> str:
    if recovery is not None:
        return _fmt(recovery, 3)
    return "—" if ate is None else "not recovered"


def _robust_section(res: dict[str, Any]) -> list[str]:
    mm, rob = res.get("kin_mismatch"), res.get("kin_robust") or {}
    if not mm:
        return []
    scales = [f"{s:g}" for s in mm["scales"]]
    lines = ["", "### K_in with a margin (plant mismatch) and the disturbance metrics", "",
             "The K_in grid again (`biped_env.experiments.run`), on robots with every link mass and inertia "
             + " / ".join(f"×{s}" for s in scales) + " while the controller keeps the nominal model. "
             "Worst ATE = the largest over those robots (— where one of them is not stable). "
             "Disturbance metrics on the nominal robot against its undisturbed twin.", "",
             "| K_in | nominal ATE [rad] | disturbance-induced error [rad] | ATE after 0.54 s [rad] "
             "| max pulse peak [rad] | max recovery [s] | "
             + " | ".join(f"status ×{s}" for s in scales) + " | worst ATE [rad] |",
             "|---|---|---|---|---|---|" + "---|" * len(scales) + "---|"]
    nom = mm["per_scale"]["1"]
    for i, k in enumerate(mm["k_in"]):
        rec = nom["pulse_recovery_time_max"][i]
        lines.append(f"| {k:.3g} | {_fmt(nom['ate'][i])} | {_fmt(nom['disturbance_induced_error'][i])} | "
                     f"{_fmt(nom['ate_after_t0'][i])} | {_fmt(nom['pulse_peak_error_max'][i])} | "
                     f"{_recovery_cell(nom['ate'][i], rec)} | "
                     + " | ".join(mm["per_scale"][s]["status"][i] for s in scales)
                     + f" | {_fmt(mm['worst_ate'][i])} |")
    if rob.get("k_in") is not None:
        lines += ["", f"Nominal optimum K_in = {_fmt(rob['nominal_optimum'], 3)} (gain margin "
                  f"{_fmt(rob['nominal_gain_margin'], 3)} to the stability edge "
                  f"{interval(rob['stability_edge'])}); robust K_in = {_fmt(rob['k_in'], 3)} (worst ATE "
                  f"{_fmt(rob['worst_ate'])} rad, gain margin {_fmt(rob['gain_margin'], 3)}). Recommended: "
                  "the robust one (both are marked in `kin_sweep.png`)."]
    return lines


def write_report(res: dict[str, Any], path: Path) -> None:
    """REPORT.md from results.json's content (generated; never hand-edited)."""
    ours = res["ours"]
    pd, pdd, afc, ct = (res["runs"][k] for k in ("pd_inertia", "pd_direct", "afc", "ct"))
    p = PAPER
    ratio_i, ratio_d = ours["afc_over_pd_inertia"], ours["afc_over_pd_direct"]
    lines = [
        "# Paper reproduction: PD vs AFC-CA on the 5-link biped",
        "",
        "Generated by `python -m benchmarks.paper` — do not edit by hand. "
        f"Seed {res['seed']}, {res['machine']['platform']}, wall time {res['wall_time_s']:.1f} s.",
        "",
        f"Scenario: step to θ̄ = {list(res['config']['target'])} rad at t = 0, "
        f"{res['config']['scenario']}, {DURATION:g} s at 1 kHz. "
        "**ATE** = mean over time (t = 0 … 2 s) and over the five axes of |θ̄ᵢ − θᵢ| (rad). "
        f"AFC-CA: K_in = {_fmt(ours['k_in'], 3)} ({res['config']['k_in_source']}), filter on Q' "
        f"τ = {res['config']['filter_tau_label']}. PD: λ = 30/s (Kp = 900, Kd = 60), two readings: "
        "*inertia* (T = diag(H)·a, default) and *direct* (gains in N·m/rad, N·m·s/rad).",
        "",
        "## Paper vs ours (section 5)",
        "",
        "| quantity | paper | ours | comment |",
        "|---|---|---|---|",
    ]

    def sentence_ratio() -> str:
        def word(r: float) -> str:
            return "a larger reduction than" if r < 0.25 else "a smaller reduction than"

        return (f"Against PD's direct reading the ratio is {100 * ratio_d:.0f} %, {word(ratio_d)} the "
                f"paper's 25 %; against the inertia reading (a stiffer PD) {100 * ratio_i:.0f} %, "
                f"{word(ratio_i)} the paper's. AFC-CA cannot go below the ≈ {ours['ate_step_floor']:.4f} rad "
                "of the λ = 30/s step transient it shares with PD, so the ratio depends mostly on how "
                "badly the PD reading handles gravity, coupling and the pulses.")

    pd_ax1 = pdd["final_error"][0]
    pd_ax1_pct = pdd["final_error_percent_of_step"][0]
    afc_settle = afc["settling_time_paper_0p16pct_until_0.5s"][0]
    afc_settle_all = afc["settling_time_paper_0p16pct"][0]
    afc_late = afc["max_error_after_t0"]
    rows = [
        ("ATE, pure PD", f"{p['ate_pd']}", f"{_row_ate(res['runs'], 'pd_inertia')} (inertia), "
         f"{_row_ate(res['runs'], 'pd_direct')} (direct)",
         f"Ours is {p['ate_pd'] / pd['ate']:.0f}× (inertia) / {p['ate_pd'] / pdd['ate']:.1f}× (direct) "
         "smaller: "
         "the paper's robot parameters (Tzafestas/Lum) are unavailable and we use RABBIT's, and "
         "the paper does not define ATE precisely; the step transient alone gives ≈ "
         f"{ours['ate_step_floor']:.4f} rad with λ = 30/s."),
        ("ATE, AFC-CA", f"{p['ate_afc']}", _row_ate(res["runs"], "afc"),
         "Ours sits close to the step-transient floor of the λ = 30/s outer loop "
         f"({ours['ate_step_floor']:.4f} rad, computed torque with the exact model reaches "
         f"{_fmt(ct['ate'])}); the paper's is higher, consistent with its larger PD error."),
        ("ATE ratio AFC-CA / PD", "25 %", f"{100 * ratio_i:.1f} % (inertia), {100 * ratio_d:.1f} % (direct)",
         sentence_ratio()),
        ("PD axis-1 error at the end",
         f"{p['pd_axis1_final_error']} rad ({p['pd_axis1_final_error_percent']} %)",
         f"{abs(pd_ax1):.4f} rad ({pd_ax1_pct:.2f} %) direct; {abs(pd['final_error'][0]):.4f} rad "
         f"({pd['final_error_percent_of_step'][0]:.2f} %) inertia",
         "The direct reading (gains as N·m/rad) leaves a gravity-induced steady error of the same "
         "size as the paper's. The paper does not say which reading it used; the similar size only "
         "suggests the direct one (a guess). Through diag(H) the loop is stiffer and the error "
         "several times smaller."),
        ("AFC-CA axis-1 settling into 0.16 % of θ̄₁", f"{p['afc_axis1_settling_time']} s",
         f"{_fmt(afc_settle, 3)} s (before the 0.5 s pulse); whole run: {_fmt(afc_settle_all, 3)}",
         "Settling measured as the time after which \\|TE₁\\| stays within 0.16 % of 0.385 rad "
         "(0.62 mrad) up to the next pulse at 0.5 s; "
         + (_compare_settle(afc_settle) if afc_settle is not None else "ours does not settle into "
            "that band before 0.5 s.")
         + (" Every later pulse kicks the error out of the band again (one sample of delay plus the "
            "filter let part of each 50 N·m edge through), so it never stays there to the end."
            if afc_settle_all is None else "")
         + _lambda_note(ours)),
        ("AFC-CA max error after 0.54 s", f"< {p['afc_max_error_after_0p54']} rad",
         f"{afc_late:.4f} rad", (
             "Within the paper's bound: " if afc_late < p["afc_max_error_after_0p54"] else
             "Above the paper's bound: ")
         + _late_peaks_note(afc)),
        ("optimum K_in", f"{p['k_in_optimum']} (swept 0.2…4.0)",
         f"{_fmt(res['sweep']['optimum']['k_in'], 3)} (swept {res['sweep']['k_in'][0]:.3g}…"
         f"{res['sweep']['k_in'][-1]:.3g}, {len(res['sweep']['k_in'])} points)",
         "Our optimum depends on the sensor chain (docs/model.md): with exact sensors, one sample of delay "
         f"and no filter the loop is stable only up to K_in ≈ {interval(res['unfiltered_stability_limit'])} "
         f"(it diverges from {interval(res['unfiltered_divergence_limit'], upper=True)}); the "
         f"{res['config']['filter_tau_label']} filter on Q' moves the edge to "
         f"{interval(res['stability_limit'])}, and the ATE keeps falling with K_in up to that edge, so "
         "the optimum sits just below it. The paper's 4.2 (outside its own 0.2…4.0 sweep) reflects its "
         "own Simulink loop and sensor model, which the paper does not give."),
    ]
    rows[3:3] = _disturbance_rows(res)
    rows += _robust_rows(res)
    for q, a, b, c in rows:
        lines.append(f"| {q} | {a} | {b} | {c} |")
    lines += [
        "",
        f"AFC-CA under the paper's disturbance (ATE {afc['ate']:.4f} rad) "
        + ("tracks at least as well as" if afc["ate"] <= res["runs"]["pd_inertia_nodist"]["ate"] else
           "tracks worse than")
        + f" PD without any disturbance (ATE {res['runs']['pd_inertia_nodist']['ate']:.4f} rad inertia, "
        f"{res['runs']['pd_direct_nodist']['ate']:.4f} rad direct).",
        "",
        "## All metrics, paper scenario",
        "",
        "| controller | ATE [rad] | disturbance-induced error [rad] | ATE after 0.54 s [rad] "
        "| max pulse peak [rad] | max recovery [s] | RMSE [rad] | max error after 0.54 s [rad] "
        "| settling 2 % (max over axes) [s] | RMS torque [N·m] | peak torque [N·m] "
        "| foot tipping [s] | foot slipping [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, run in res["runs"].items():
        if run["status"] != "stable":
            lines.append(f"| {key} | {run['status']} |" + " |" * 12)
            continue
        st = run["settling_time_2pct"]
        st_max = None if any(s is None for s in st) else max(st)
        ce = run["control_effort"]
        d = run.get("disturbance") or {}
        rec = d.get("pulse_recovery_time_max")
        rec_text = ("—" if "pulse_recovery_time" not in d else
                    "not recovered" if rec is None else _fmt(rec, 3))
        lines.append(f"| {key} | {run['ate']:.4f} | {_fmt(d.get('disturbance_induced_error'))} | "
                     f"{_fmt(d.get('ate_after_t0'))} | {_fmt(d.get('pulse_peak_error_max'))} | {rec_text} | "
                     f"{run['rmse']:.4f} | {run['max_error_after_t0']:.4f} | "
                     f"{_fmt(st_max, 3) if st_max is not None else 'not settled'} | "
                     f"{ce['rms_torque']:.0f} | {ce['peak_torque']:.0f} | "
                     f"{_fmt(run.get('foot_tipping_time'), 3)} | {_fmt(run.get('foot_slipping_time'), 3)} |")
    lines += ["", "Disturbance-induced error: mean over t and the axes of |θ_pulses − θ_no pulses| against "
              "the `_nodist` twin (same controller, seed, settings); pulse peaks and recovery times are of "
              "that deviation, recovery = back within "
              f"{1000 * _band(res):g} mrad for good before the next pulse; ATE after 0.54 s = the ATE over "
              "t ≥ 0.54 s (after the step's transient). — for runs without pulses. " + _foot_note()]
    lines += ["", "Per-axis ATE [rad] (axes 1…5):", ""]
    for key, run in res["runs"].items():
        if run["status"] == "stable":
            lines.append(f"- {key}: " + ", ".join(f"{v:.4f}" for v in run["ate_per_axis"]))
    if res.get("comparison"):
        lines += ["", "## Every controller side by side", "",
                  "The paper's scenario at each controller's defaults (AFC-CA at the sweep's K_in); "
                  "the disturbance-induced error is the mean over t and the axes of "
                  "|θ_disturbed − θ_undisturbed| (the same run without the pulses), the worst ATE is "
                  "over robots with masses ×0.8 and ×1.2 and the controllers built for the nominal one.",
                  "", comparison.markdown(res["comparison"])]
    if res.get("dob_vs_afc"):
        lines += ["", "### Disturbance observer against AFC-CA", "",
                  comparison.dob_vs_afc_markdown(res["dob_vs_afc"])]
    # sweep and filter study
    sw = res["sweep"]
    n_bad = sum(s != "stable" for s in sw["status"])
    lines += [
        "",
        "## K_in tuning curve (section 3.2.1)",
        "",
        f"{len(sw['k_in'])} points over {sw['k_in'][0]:.3g}…{sw['k_in'][-1]:.3g} (log grid plus a "
        f"refinement around the best point), filter τ = {res['config']['filter_tau_label']}: optimum "
        f"K_in = {_fmt(sw['optimum']['k_in'], 3)}, ATE {_fmt(sw['optimum']['ate'])} rad, "
        f"{'interior' if sw['optimum']['interior'] else 'NOT interior'}; {n_bad} point(s) unstable or in a "
        "torque-limit cycle (× in `kin_sweep.png`). See `kin_sweep.json`.",
    ]
    lines += _robust_section(res)
    if res.get("filter_study"):
        lines += [
            "",
            "### Filter constant (decision)",
            "",
            "| filter τ | optimum K_in | ATE at optimum [rad] | max error after 0.54 s there [rad] "
            f"| K_in range within 10 % of that ATE | stable K_in range | stable on [1, {MARGIN_K_IN:g}] |",
            "|---|---|---|---|---|---|---|",
        ]
        for row in res["filter_study"]["rows"]:
            lines.append(f"| {row['label']} | {_fmt(row['k_in'], 3)} | {_fmt(row['ate'])} | "
                         f"{_fmt(row['max_error_after_t0'])} | {row['good_range']} | {row['stable_range']} | "
                         f"{'yes' if row['margin_ok'] else 'no'} |")
        lines += ["", res["filter_study"]["decision"]]
    # past the paper
    lines += ["", "## Going past the paper", "", "### Robustness", "",
              f"Sensor noise: `REALISTIC_NOISE` = {res['noise_levels']}.", "",
              "| case | controller | ATE [rad] | disturbance-induced error [rad] | ATE after 0.54 s [rad] "
              "| max pulse peak [rad] | max error after 0.54 s [rad] |", "|---|---|---|---|---|---|---|"]
    for row in res["robustness"]:
        lines.append(f"| {row['case']} | {row['controller']} | {_fmt(row['ate'])} "
                     f"{'' if row['status'] == 'stable' else '(' + row['status'] + ')'} | "
                     f"{_fmt(row.get('disturbance_induced_error'))} | {_fmt(row.get('ate_after_t0'))} | "
                     f"{_fmt(row.get('pulse_peak_error_max'))} | {_fmt(row['max_error_after_t0'])} |")
    lines += ["", _robustness_note(res["robustness"], res["runs"])]
    lines += ["", "### Disturbance variety", "",
              "| disturbance | " + " | ".join(res["variety_controllers"]) + " |",
              "|---|" + "---|" * len(res["variety_controllers"])]
    for name, row in res["variety"].items():
        cells = [(f"{_fmt(v['ate'])} / {_fmt(v.get('disturbance_induced_error'))}" if v["status"] == "stable"
                  else v["status"]) for v in row.values()]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", "ATE / disturbance-induced error (mean |θ_disturbed − θ_undisturbed| against the same run "
              "without the disturbance), rad. " + res["variety_note"], ""]
    path.write_text("\n".join(lines) + "\n" + kept_blocks(path))
    hardware = path.parent / "hardware.json"
    if hardware.exists():  # refresh the hardware scenario's section (benchmarks/hardware/experiment.py)
        import json

        from benchmarks.hardware.report import update_report

        update_report(json.loads(hardware.read_text()), path)
    walk = path.parent / "walk.json"
    if walk.exists():  # keep the walking benchmark's section (benchmarks/walk/experiment.py)
        import json

        from benchmarks.walk.report import update_report as update_walk_report

        update_walk_report(json.loads(walk.read_text()), path)


def kept_blocks(path: Path) -> str:
    """The sections other generators own in the report at ``path`` (``<!-- BEGIN name -->`` …
    ``<!-- END name -->``: the hardware scenario's, the robustness atlas's), to be written back
    after this one's."""
    import re

    if not path.exists():
        return ""
    found = re.finditer(r"<!-- BEGIN (\w+) -->.*?<!-- END \1 -->", path.read_text(), flags=re.S)
    return "".join(f"\n{match.group(0)}\n" for match in found)


def print_summary(res: dict[str, Any]) -> None:
    o = res["ours"]

    def f(x):
        return "unstable" if x is None else f"{x:.4f}"

    print("ATE (mean over t and 5 axes of |θ̄−θ|, rad):  paper PD 0.1604, AFC-CA 0.0408")
    print(f"  PD inertia {f(o['ate_pd_inertia'])}  PD direct {f(o['ate_pd_direct'])}  "
          f"AFC-CA {f(o['ate_afc'])} (K_in {o['k_in']:.3g}, filter {res['config']['filter_tau_label']})  "
          f"computed torque {f(o['ate_ct'])}")
    if o["afc_over_pd_inertia"] is not None:
        print(f"  AFC/PD = {100 * o['afc_over_pd_inertia']:.1f} % (inertia), "
              f"{100 * o['afc_over_pd_direct']:.1f} % (direct); paper 25 %")
    opt = res["sweep"]["optimum"]
    print(f"  K_in optimum {opt['k_in']} (interior: {opt['interior']}); paper 4.2")
    print(f"wall time {res['wall_time_s']:.1f} s")
