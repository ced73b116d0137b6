"""python -m benchmarks.hardware: runs :func:`benchmarks.hardware.experiment.main`."""

from benchmarks.hardware.experiment import main

if __name__ == "__main__":
    main()
