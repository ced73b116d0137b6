"""The paper's experiment on hardware a robot could have: geared motors with limits, a
minimum-jerk move, realistic sensors, a foot that can tip; the largest pulse survived.

    python -m benchmarks.hardware --help

Modules: experiment (the runs, the bisection, the CLI), report (table, figure, REPORT.md section).
"""
