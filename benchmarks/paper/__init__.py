"""The paper reproduction: the experiment of sections 3.2.1, 4 and 5, and past it.

    python -m benchmarks.paper --help

Modules: experiment (which jobs run, the CLI), analysis (the paper's numbers, the K_in grid, optimum and
stability edge), robust (disturbance metrics, the robust K_in), comparison (every controller side
by side), figures (the PNGs), report (REPORT.md and the console summary).
"""
