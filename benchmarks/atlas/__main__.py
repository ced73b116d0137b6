"""python -m benchmarks.atlas: runs :func:`benchmarks.atlas.experiment.main`."""

from benchmarks.atlas.experiment import main

if __name__ == "__main__":
    main()
