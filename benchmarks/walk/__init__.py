"""Walking: Biped5Walk-v0 under every controller: the walk, the Poincaré map, pushes, stress, terrain.

    python -m benchmarks.walk --help

Modules: experiment (the runs, the grid scans, the CLI), report (figure, REPORT.md section, the docs block).
"""
