"""The walking study's slope-gait envelopes and the cost of the ground: the scan's logic and the
generated prose on made-up numbers, the merge into an existing walk.json, and (slow) a short real
terrain-cost measurement."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from benchmarks.walk import experiment as walk
from benchmarks.walk import report

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def _fake_outcomes(monkeypatch, table):
    """walk._outcome replaced by table[(gait or None, slope in degrees)] → outcome."""
    calls = []

    def outcome(kind, env_kwargs, seconds, seed=0):
        slope = env_kwargs["terrain"].degrees
        calls.append((env_kwargs.get("gait"), slope))
        o = table(env_kwargs.get("gait"), slope)
        return {"outcome": o, "fell_at_s": 1.5 if o == "fell" else None, "steps": 10,
                "longest_gap_s": 0.5, "resumed": False}

    monkeypatch.setattr(walk, "_outcome", outcome)
    return calls


def test_slope_scan_starts_at_the_gaits_own_slope_and_walks_the_gentler_ones_once(monkeypatch):
    # a −4° gait that falls on −1°, walks −2° … −6°, stalls on −7° and falls from −8°
    def table(gait, slope):
        d = abs(slope)
        return "fell" if d == 1 or d >= 8 else "stalled" if d == 7 else "walked"

    calls = _fake_outcomes(monkeypatch, table)
    scan = walk.slope_scan("pd", -1.0, 10.0, 1.0, gait="g.json", start_deg=4.0, max_deg=12.0)
    assert [s for _, s in calls] == [-4.0, -5.0, -6.0, -7.0, -8.0, -9.0, -1.0, -2.0, -3.0]
    assert all(g == "g.json" for g, _ in calls)
    assert scan["marks"] == "WWWSFF" and scan["start"] == 4.0
    assert (scan["value"], scan["walked"], scan["first_failure"]) == (7.0, 6.0, 8.0)
    assert scan["gentler"]["marks"] == "FWW"
    assert [x for x, _ in scan["gentler"]["cells"]] == [1.0, 2.0, 3.0]
    # without start_deg it is the flat gait's scan: from the grid's first value, no gentler cells
    calls.clear()
    flat = walk.slope_scan("pd", 1.0, 10.0, 1.0, max_deg=12.0)
    assert calls[0] == (None, 1.0) and "gentler" not in flat and flat["marks"] == "FW"
    cell = report.slope_gait_cell(scan)
    assert cell.startswith("7.0 (walks ≤ 6.0)") and "from 4°" in cell and "1–3°: `FWW`" in cell


def test_the_library_gives_its_steepest_slope_gaits_at_the_speed_asked():
    entries = walk.slope_gait_entries()
    assert (entries["uphill"].slope_deg, entries["uphill"].speed) == (4.0, 0.75)
    assert (entries["downhill"].slope_deg, entries["downhill"].speed) == (-4.0, 0.75)
    # a speed the library lacks at that slope: its fastest there
    assert walk.slope_gait_entries(0.6)["uphill"].speed == 0.75


def _scan(value, marks, at_upper=False, walked=None, start=None, gentler=""):
    first = None if at_upper else value + 1.0
    out = {"value": value, "walked": value if walked is None else walked, "first_failure": first,
           "at_upper": at_upper, "survived_above": [], "marks": marks}
    if start is not None:
        out["start"] = start
        words = {"W": "walked", "S": "stalled", "F": "fell"}
        cells = [[float(k + 1), words[m]] for k, m in enumerate(gentler)]
        out["gentler"] = {"cells": cells, "marks": gentler,
                          "details": [{"fell_at_s": 2.0 if m == "F" else None} for m in gentler]}
    return out


def _fake_result(up_pd, up_afc, down_at_upper=False):
    """A walk.json with the flat gait's envelopes and the slope gaits' (made-up numbers)."""
    flat = {"pd": (5.0, 10.0), "afc": (5.0, 9.0)}
    gaits = {"pd": up_pd, "afc": up_afc}
    controllers, sg = {}, {}
    for kind, name in (("pd", "PD"), ("afc", "AFC-CA")):
        controllers[kind] = {"name": name, "terrain": {
            "uphill_deg": _scan(flat[kind][0], "WWWWWF"),
            "downhill_deg": _scan(flat[kind][1], "W" * 10 + "F")}}
        sg[kind] = {"name": name,
                    "uphill_deg": _scan(gaits[kind], "WWWWF", start=4.0, gentler="WWW"),
                    "downhill_deg": _scan(30.0 if down_at_upper else 16.0, "W", at_upper=down_at_upper,
                                          start=4.0, gentler="FWW" if kind == "pd" else "WWW")}
    return {"terrain": {"slope_grid_deg": 1.0}, "controllers": controllers, "slope_gaits": {
        "seed": 0, "seconds": 10.0, "grid_deg": 1.0, "max_deg": 30.0, "lookahead": 1,
        "gaits": {"uphill": {"file": "gait_v0.75_s+4.0.json", "speed_mps": 0.75, "slope_deg": 4.0},
                  "downhill": {"file": "gait_v0.75_s-4.0.json", "speed_mps": 0.75, "slope_deg": -4.0}},
        "controllers": sg}}


def test_the_slope_gait_prose_follows_the_numbers():
    text = report.slope_gait_text(_fake_result(8.0, 9.0))
    assert "| PD | 5.0 `WWWWWF` | 8.0 `WWWWF` from 4°; 1–3°: `WWW` |" in text
    assert "PD 8° (flat gait 5°: +3°)" in text and "AFC-CA 9° (flat gait 5°: +4°)" in text
    assert "extends every controller's envelope, by +3 to +4°" in text
    assert "PD fell on 1° (at 2.0 s)" in text
    mixed = report.slope_gait_text(_fake_result(4.0, 9.0))
    assert "extends the envelope of AFC-CA only" in mixed and "PD 4° (flat gait 5°: −1°)" in mixed
    none = report.slope_gait_text(_fake_result(3.0, 5.0))
    assert "extends no controller's envelope." in none
    top = report.slope_gait_text(_fake_result(8.0, 9.0, down_at_upper=True))
    assert "PD ≥ 30° (flat gait 10°: ≥ +20°)" in top
    assert report.slope_gait_text({"controllers": {}}) == "" and report.slope_gait_table({}) == ""


def _fake_cost(flat_k, rough_k, afc_k):
    def rate(k):
        return {"steps_per_s": {"median": k * 1e3}}

    def contact(scale):
        row = {"flat": rate(flat_k * scale), "slope": rate(0.95 * flat_k * scale),
               "steps": rate(0.92 * flat_k * scale), "rough": rate(rough_k * scale),
               "afc_closed_loop_flat": rate(afc_k * scale)}
        for key in ("flat", "slope", "steps", "rough"):
            ratio = row[key]["steps_per_s"]["median"] / row["flat"]["steps_per_s"]["median"]
            row[key]["vs_flat_pct"] = 100 * (ratio - 1)
        return row

    return {"terrain_cost": {
        "seed": 0, "seconds": 2.0, "repeats": 7, "default_contact": "switch",
        "terrains": [["flat", "Flat()"], ["slope", "Slope(1.0)"], ["steps", "Steps(...)"],
                     ["rough", "Rough(0.01, 0.5)"]],
        "contacts": {"switch": contact(1.0), "rigid": contact(0.98)},
        "machine": {"load_average": [6.0, 5.0, 4.0], "cpu_count": 2}}}


def test_the_terrain_cost_sentence_is_generated_from_the_numbers():
    text = report.terrain_cost_text(_fake_cost(30.0, 24.0, 21.0))
    assert "flat (`Flat()`) 30.0 k (rigid 29.4 k)" in text
    assert "`Rough` (`Rough(0.01, 0.5)`) 24.0 k (−20 %; rigid 23.5 k)" in text
    assert "`Rough` costs most" in text
    assert "median of 7" in text and "load average 6.0 on 2 CPUs" in text
    assert "21.0 k steps/s (rigid 20.6 k): `switch` (the default) and `rigid` above the 20 k goal." in text
    assert "`switch` (the default) above the 20 k goal; `rigid` below it." in report.terrain_cost_text(
        _fake_cost(30.0, 24.0, 20.1))
    slow = report.terrain_cost_text(_fake_cost(30.0, 24.0, 19.0))
    assert ": `switch` (the default) and `rigid` below the 20 k goal." in slow
    assert report.terrain_cost_text({}) == ""


def test_only_runs_merge_into_the_existing_walk_json(tmp_path, monkeypatch):
    shutil.copy(RESULTS / "walk.json", tmp_path / "walk.json")
    before = json.loads((tmp_path / "walk.json").read_text())
    fake = _fake_cost(30.0, 24.0, 21.0)
    monkeypatch.setattr(walk, "terrain_cost", lambda seed, seconds, repeats: fake["terrain_cost"])
    res = walk.main(["--out", str(tmp_path), "--terrain-cost-only"])
    after = json.loads((tmp_path / "walk.json").read_text())
    assert after["terrain_cost"] == fake["terrain_cost"] == res["terrain_cost"]
    assert after["controllers"] == before["controllers"] and after["orbit"] == before["orbit"]
    assert "The cost of the ground" in (tmp_path / "REPORT.md").read_text()
    with pytest.raises(SystemExit):  # no walk.json to merge into: an error naming --out
        walk.main(["--out", str(tmp_path / "empty"), "--slope-gaits-only"])


@pytest.mark.slow
def test_terrain_cost_measures_every_terrain_and_contact():
    res = walk.terrain_cost(seconds=0.3, repeats=2)
    assert set(res["contacts"]) == set(walk.COST_CONTACTS) and res["default_contact"] == "switch"
    for row in res["contacts"].values():
        assert {"flat", "slope", "steps", "rough", "afc_closed_loop_flat"} == set(row)
        for value in row.values():
            assert value["steps_per_s"]["median"] > 0 and len(value["steps_per_s"]["samples"]) == 2
        assert row["flat"]["vs_flat_pct"] == 0.0
