"""The robustness atlas: where AFC-CA beats PD when the world is not the paper's.

    python -m benchmarks.atlas --help

Modules: experiment (the grid, the CLI), analysis (cells, failures, wins, the worst-case-best K_in),
figures (heatmaps), report (REPORT.md section).
"""
