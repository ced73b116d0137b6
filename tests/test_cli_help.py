"""Every benchmark's command line documents itself: each flag has a help text that shows its
default, in plain text (no reST marks), naming no issue numbers; each study runs as
``python -m benchmarks.<study>``."""

from __future__ import annotations

import argparse
import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

# module → the command it documents
CLIS = {
    "benchmarks.paper.experiment": "python -m benchmarks.paper",
    "benchmarks.hardware.experiment": "python -m benchmarks.hardware",
    "benchmarks.walk.experiment": "python -m benchmarks.walk",
    "benchmarks.gaits.experiment": "python -m benchmarks.gaits",
    "benchmarks.atlas.experiment": "python -m benchmarks.atlas",
    "benchmarks.tuning.experiment": "python -m benchmarks.tuning",
    "benchmarks.rl.baseline": "python -m benchmarks.rl",
    "benchmarks.rl.recording": "python -m benchmarks.rl.recording",
    "benchmarks.rl.obs_scales": "python -m benchmarks.rl.obs_scales",
    "benchmarks.rl.walk_rl": "python -m benchmarks.rl.walk_rl",
    "benchmarks.rl.walk_baselines": "python -m benchmarks.rl",
    "benchmarks.scaling": "python -m benchmarks.scaling",
    "benchmarks.soak": "python -m benchmarks.soak",
    "benchmarks.render_speed": "python -m benchmarks.render_speed",
    "benchmarks.readme": "python -m benchmarks.readme",
    "benchmarks.readme_frame": "python -m benchmarks.readme_frame",
    "benchmarks.speed": "python -m benchmarks.speed",
    "benchmarks.sweep_scaling": "python -m benchmarks.sweep_scaling",
    "benchmarks.sweep_audit": "python -m benchmarks.sweep_audit",
}
STUDIES = {"paper": "experiment", "hardware": "experiment", "walk": "experiment", "gaits": "experiment",
           "atlas": "experiment",
           "tuning": "experiment", "rl": "baseline"}
MARKS = ("``", ":class:", ":func:", ":mod:", ":data:", ":meth:")


class _Caught(Exception):
    pass


def _parser(module_name: str) -> argparse.ArgumentParser:
    """The module's parser: its ``build_parser()``, or (speed.py, which has none) the parser its
    ``main`` builds, caught at ``parse_args`` before anything runs."""
    module = importlib.import_module(module_name)
    if hasattr(module, "build_parser"):
        return module.build_parser()
    caught: list[argparse.ArgumentParser] = []

    def catch(self, *args, **kwargs):
        caught.append(self)
        raise _Caught

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(argparse.ArgumentParser, "parse_args", catch)
        with pytest.raises(_Caught):
            module.main([])
    return caught[0]


@pytest.mark.parametrize("module_name", sorted(CLIS))
def test_every_flag_has_a_plain_help_that_shows_its_default(module_name):
    ap = _parser(module_name)
    formatter = ap._get_formatter()
    for action in ap._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        name = "/".join(action.option_strings) or action.dest
        assert action.help and action.help.strip(), f"{name} has no help text"
        text = formatter._expand_help(action) if hasattr(formatter, "_expand_help") else action.help
        assert "default" in text.lower(), f"{name}'s help does not show its default: {text!r}"
    text = ap.format_help()
    assert "issue" not in text.lower(), text
    for mark in MARKS:
        assert mark not in text, f"{mark!r} in the help of {module_name}"
    assert ap.description and ap.description.strip()
    if module_name != "benchmarks.speed":
        assert ap.prog == CLIS[module_name]


@pytest.mark.parametrize("study", sorted(STUDIES))
def test_each_study_runs_as_a_package(study):
    main_module = importlib.import_module(f"benchmarks.{study}.__main__")  # guarded: runs nothing
    home = importlib.import_module(f"benchmarks.{study}.{STUDIES[study]}")
    assert main_module.main is home.main


def test_walk_help_from_the_command_line():
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    out = subprocess.run([sys.executable, "-m", "benchmarks.walk", "--help"], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=300, check=True).stdout
    for flag in ("--out", "--no-video", "--seed", "--quick"):
        assert flag in out
    assert "walk.mp4" in out and "(default: results)" in out
