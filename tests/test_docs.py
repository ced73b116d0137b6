"""The documentation is true: every ```python block of README.md and docs/*.md runs on its own,
every file and module it names exists (and is not a deprecated path), it refers to nothing outside
the repository, and the README's test command is what CI runs.

A block runs in a fresh interpreter, in an empty temporary folder, with ``MUJOCO_GL=egl``. A block
whose first line is ``# slow`` is marked ``slow`` (deselect with ``-m "not slow"``); keep the
others short (a few hundred steps, small frames). A block that is not meant to run (a cluster
command, a file format) is ```bash, ```toml or ```text, never ```python.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
ALL_DOCS = [*DOCS, ROOT / "benchmarks" / "README.md", ROOT / "assets" / "README.md"]
FENCE = re.compile(r"^```python\n(.*?)^```", flags=re.S | re.M)
SLOW = "# slow"


def _blocks() -> list:
    params = []
    for path in DOCS:
        text = path.read_text()
        for match in FENCE.finditer(text):
            code = match.group(1)
            line = text.count("\n", 0, match.start()) + 1
            name = f"{path.relative_to(ROOT)}:{line}"
            marks = [pytest.mark.slow] if code.lstrip().startswith(SLOW) else []
            params.append(pytest.param(code, id=name, marks=marks))
    return params


BLOCKS = _blocks()


def test_there_are_blocks_to_run():
    ids = [p.id for p in BLOCKS]
    assert any(i.startswith("README.md") for i in ids) and len(ids) >= 10


@pytest.mark.parametrize("code", BLOCKS)
def test_python_block_runs_standalone(code, tmp_path):
    env = {**os.environ, "MUJOCO_GL": "egl",
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)}
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, f"the block failed:\n{code}\n--- stderr ---\n{proc.stderr[-4000:]}"


def test_readme_is_short_and_its_commands_are_what_ci_runs():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 250
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1]
    assert ci in readme and 'pip install ".[dev]"' in ci and "MUJOCO_GL=egl python -m pytest -q -n 2" in ci
    assert "pip install . && python -m benchmarks.paper" in readme


@pytest.mark.parametrize("path", ALL_DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_code_fence_is_closed(path):
    fences = [line for line in path.read_text().splitlines() if line.startswith("```")]
    assert len(fences) % 2 == 0 and all(f == "```" for f in fences[1::2]), f"{path}: an unclosed fence"


_OUTSIDE = re.compile(r"NOTES[.]md|shared[/]|seed[/]\d")  # [.], [/]: so this line is no match itself


@pytest.mark.parametrize("path", ALL_DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_nothing_refers_outside_the_repository(path):
    assert not _OUTSIDE.search(path.read_text())


_LINK = re.compile(r"\]\(([^)\s#]+)(#[^)\s]*)?\)")
_TOP = ("assets/", "biped_env/", "controllers/", "benchmarks/", "tests/", "docs/", ".ci/")
_PATH = re.compile(r"`([\w./-]+\.(?:py|md|json|xml|png|mp4|toml|zip|pkl))`")
_MODULE = re.compile(r"`((?:biped_env|controllers|benchmarks)(?:\.\w+)+)")


@pytest.mark.parametrize("path", ALL_DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_named_files_exist(path):
    text = path.read_text()
    for target, _anchor in _LINK.findall(text):
        if target.startswith(("http://", "https://")):
            continue
        assert (path.parent / target).exists(), f"{path.relative_to(ROOT)} links to a missing {target}"
    for name in _PATH.findall(text):
        if name.startswith(_TOP):
            assert (ROOT / name).exists(), f"{path.relative_to(ROOT)} names a missing {name}"


_MOVED = "## Moved module paths"


def _deprecated(origin: str | None) -> bool:
    return origin is not None and "Deprecated path" in Path(origin).read_text()[:300]


@pytest.mark.parametrize("path", ALL_DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_named_modules_exist_at_their_current_path(path):
    text = path.read_text().split(_MOVED)[0]  # the table of moved paths names the old ones on purpose
    for dotted in set(_MODULE.findall(text)):
        parts = dotted.split(".")
        spec = None
        for k in range(len(parts), 0, -1):  # the longest prefix that is a module
            try:
                spec = importlib.util.find_spec(".".join(parts[:k]))
            except (ImportError, ValueError):
                spec = None
            if spec is not None:
                break
        assert spec is not None, f"{path.relative_to(ROOT)}: no module in {dotted}"
        assert not _deprecated(spec.origin), f"{path.relative_to(ROOT)} names the deprecated path {dotted}"
        if k < len(parts):  # the rest are attributes (a class, a function, a constant)
            obj = importlib.import_module(".".join(parts[:k]))
            for attr in parts[k:]:
                if not hasattr(obj, attr) and importlib.util.find_spec(f"{obj.__name__}.{attr}") is None:
                    pytest.fail(f"{path.relative_to(ROOT)}: {dotted} does not exist")
                obj = getattr(obj, attr, None) or importlib.import_module(f"{obj.__name__}.{attr}")
