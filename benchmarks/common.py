"""What every benchmark script shares: plain JSON from results, its own block of a report, and a
command line whose help shows every default."""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
from collections.abc import Collection
from pathlib import Path
from typing import Any

import numpy as np

from biped_env.experiments.provenance import machine, versions

__all__ = ["HelpFormatter", "cli_parser", "jsonable", "machine", "versions", "write_block"]


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Help that shows each flag's default: "(default: off)" for a switch, "(default: X)" otherwise,
    unless the help text states its default itself. The description keeps its line breaks."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text or action.default is argparse.SUPPRESS or not action.option_strings:
            return text
        if isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction)):
            return f"{text} (default: {'on' if action.default else 'off'})"
        return f"{text} (default: %(default)s)"


def cli_parser(prog: str, description: str) -> argparse.ArgumentParser:
    """An argument parser for ``python -m PROG`` with :class:`HelpFormatter`."""
    return argparse.ArgumentParser(prog=prog, description=description, formatter_class=HelpFormatter)


def jsonable(obj: Any, drop: Collection[str] = ()) -> Any:
    """``obj`` as plain JSON values: numpy arrays and scalars as lists and numbers, dataclasses as
    dicts, non-finite floats as None (JSON has no inf/NaN); dict keys in ``drop`` are left out."""
    if isinstance(obj, dict):
        return {k: jsonable(v, drop) for k, v in obj.items() if k not in drop}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v, drop) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist(), drop)
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return jsonable(obj.item(), drop)
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return jsonable(dataclasses.asdict(obj), drop)
    return obj


def write_block(path: Path, name: str, body: str) -> None:
    """Put ``body`` into the file at ``path`` between ``<!-- BEGIN name -->`` and
    ``<!-- END name -->``: replacing the block where it exists, appending it otherwise (the file is
    created if missing). Each report generator owns one such block."""
    begin, end = f"<!-- BEGIN {name} -->", f"<!-- END {name} -->"
    block = f"{begin}\n{body}\n{end}"
    text = path.read_text() if path.exists() else ""
    pattern = re.compile(rf"{re.escape(begin)}.*?{re.escape(end)}", flags=re.S)
    if pattern.search(text):
        text = pattern.sub(lambda _m: block, text)
    else:
        text = (text.rstrip() + "\n\n" if text else "") + block + "\n"
    path.write_text(text)
