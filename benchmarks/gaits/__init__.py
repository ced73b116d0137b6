"""The gait-library study (``python -m benchmarks.gaits``): :mod:`benchmarks.gaits.experiment` runs it,
:mod:`benchmarks.gaits.report` writes docs/gaits.md and the figure from its JSON."""
