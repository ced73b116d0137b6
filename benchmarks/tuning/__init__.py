"""The comparators' defaults (sliding mode, DOB, ADRC, TDC) by one stated procedure.

    python -m benchmarks.tuning --help

Modules: experiment (the procedure, the DOB/AFC-CA study, the CLI).
"""
