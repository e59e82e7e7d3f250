"""Run time against error: pymunk settings against the converged reference engine,
skipping switches on and off, and the pymunk loop's overhead (pymgran/study/bench.py).

    python scenarios/bench_time_vs_error.py --quick --out renders/bench_quick
    python scenarios/bench_time_vs_error.py --out renders/bench --scenes bead,rigid15

Same as ``pymgran bench``; writes DIR/time_vs_error.csv, time_vs_error_summary.csv,
skip_summary.csv, time_vs_error.png, overhead.json and README.md.
"""

import os
import sys

os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")

from pymgran.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
