"""The walking robustness atlas: which controller keeps the walking biped walking, and where does
AFC-CA's estimate help or hurt it?

    python -m benchmarks.walk_atlas --help

Modules: experiment (the grid, the CLI), analysis (walk rates, AFC-CA against PD, stepping),
figures. ``walk_sweep.toml`` is a small walking sweep for ``python -m biped_env.experiments``.
"""
