"""The gait-library study (``python -m benchmarks.gaits``): :mod:`benchmarks.gaits.experiment` runs it,
:mod:`benchmarks.gaits.report` writes docs/gaits.md and the figure from its JSON."""

# The controllers the study walks each gait with, and their names in the tables.
CONTROLLERS = ("pd", "afc", "ct")
NAMES = {"pd": "PD", "afc": "AFC-CA", "ct": "computed torque"}
