"""Benchmarks of the biped5afc project; ``python -m benchmarks.paper`` reproduces the paper."""
