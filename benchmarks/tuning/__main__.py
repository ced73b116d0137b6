"""python -m benchmarks.tuning: runs :func:`benchmarks.tuning.experiment.main`."""

from benchmarks.tuning.experiment import main

if __name__ == "__main__":
    main()
