"""Helpers shared by the reliability tests (test_reliability, test_determinism, test_copy, test_fuzz).

``pd_action`` is the paper's PD law through diag(H) (docs/model.md, eq. 2–4) from
``tests/helpers.py``, so that these tests do not depend on the ``controllers`` package.
``assert_same_step`` compares two step results bit for bit; ``digest`` hashes them.
"""

from __future__ import annotations

import hashlib

import numpy as np

from tests.helpers import inline_pd as pd_action

__all__ = ["pd_action", "assert_same_step", "digest", "run_pd"]


def _same(a, b) -> bool:
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    if isinstance(a, float) and isinstance(b, float):
        return np.float64(a).tobytes() == np.float64(b).tobytes()  # bitwise, NaN == NaN
    return type(a) is type(b) and a == b


def assert_same_step(r1: tuple, r2: tuple, where: object = "") -> None:
    """(obs, reward, terminated, truncated, info) equal bit for bit, or (obs, info) from reset."""
    assert len(r1) == len(r2)
    names = ("obs", "reward", "terminated", "truncated", "info") if len(r1) == 5 else ("obs", "info")
    for name, a, b in zip(names, r1, r2, strict=True):
        assert _same(a, b), f"{name} differs at {where}: {a!r} != {b!r}"


def digest(obj, h=None):
    """Feed obs/reward/info structures into a sha256 in a canonical order; returns the hash object."""
    h = hashlib.sha256() if h is None else h
    if isinstance(obj, dict):
        for key in sorted(obj):
            h.update(repr(key).encode())
            digest(obj[key], h)
    elif isinstance(obj, (tuple, list)):
        h.update(f"seq{len(obj)}".encode())
        for item in obj:
            digest(item, h)
    elif isinstance(obj, np.ndarray):
        h.update(str(obj.dtype).encode() + str(obj.shape).encode() + np.ascontiguousarray(obj).tobytes())
    elif isinstance(obj, float):
        h.update(np.float64(obj).tobytes())
    else:
        h.update(repr(obj).encode())
    return h


def run_pd(env, steps: int, obs: dict, plant=None) -> list[tuple]:
    """Step ``env`` ``steps`` times under the PD law from ``obs``; returns the step results."""
    plant = env.unwrapped.plant if plant is None else plant
    out = []
    for _ in range(steps):
        result = env.step(pd_action(plant, obs))
        out.append(result)
        obs = result[0]
    return out
