"""python -m benchmarks.walk: runs :func:`benchmarks.walk.experiment.main`."""

from benchmarks.walk.experiment import main

if __name__ == "__main__":
    main()
