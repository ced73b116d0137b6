"""Module aliases: an old or short module path that names a module living elsewhere.

``alias("biped_env.disturbances", "biped_env.world.disturbances")`` makes the first name the
second module itself (``sys.modules``), so ``import``, ``from … import`` and pickles see one
module. With ``deprecated=True`` the import warns once (``DeprecationWarning``): such a path is
kept for one release after the module moved.
"""

from __future__ import annotations

import importlib
import sys
import warnings


def alias(name: str, target: str, *, deprecated: bool = False) -> None:
    """Make module ``name`` the module ``target`` (imported now)."""
    if deprecated:
        warnings.warn(f"{name} moved to {target}; the old path is removed in the next release",
                      DeprecationWarning, stacklevel=3)
    sys.modules[name] = importlib.import_module(target)
