"""python -m benchmarks.gaits: runs :func:`benchmarks.gaits.experiment.main`."""

from benchmarks.gaits.experiment import main

if __name__ == "__main__":
    main()
