"""Run the benchmark suite: ``python benchmarks/run.py [-n 2000] [--full-study] [--json]``.

Same as ``shoulder-pin bench``; the solver micro-benchmark is ``benchmarks/bench_solvers.py``.
"""

import sys

from shoulder_pin.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
