"""python -m benchmarks.walk_atlas: runs :func:`benchmarks.walk_atlas.experiment.main`."""

from benchmarks.walk_atlas.experiment import main

if __name__ == "__main__":
    main()
