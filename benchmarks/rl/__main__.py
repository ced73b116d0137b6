"""python -m benchmarks.rl: runs :func:`benchmarks.rl.baseline.main`."""

from benchmarks.rl.baseline import main

if __name__ == "__main__":
    main()
