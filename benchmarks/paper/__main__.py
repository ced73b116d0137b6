"""python -m benchmarks.paper: runs :func:`benchmarks.paper.experiment.main`."""

from benchmarks.paper.experiment import main

if __name__ == "__main__":
    main()
