"""Gaits for ``Biped5Walk-v0``: the shipped gait library and the optimizer that makes it.

* :mod:`~biped_env.gaits.library` (no CasADi): the library's gaits (``assets/gaits/*.json``),
  :func:`library_gait` (a speed → that gait, or the blend of its neighbours);
* :mod:`~biped_env.gaits.model`, :mod:`~biped_env.gaits.hzd`, :mod:`~biped_env.gaits.optimize`
  (need CasADi: ``pip install ".[gaits]"``): the walker's dynamics in CasADi symbols, its hybrid
  zero dynamics and the collocation NLP on IPOPT;
* the CLI: ``python -m biped_env.gaits optimize --speed 0.6 --slope 0 --out gait.json``
  (``docs/gaits.md``).

Importing this package does not import CasADi.
"""

from biped_env.gaits.library import LibraryEntry, blend, gait_library, library_dir, library_gait, speed_range

__all__ = ["LibraryEntry", "blend", "gait_library", "library_dir", "library_gait", "speed_range"]
