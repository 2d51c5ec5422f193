"""Speed against accuracy for every method: the same as ``spectral-phong bench``.

    python benchmarks/bench_methods.py [--quick] [-o reports]

Writes reports/benchmark.md (table, side-by-side peers, 1024² targets, cold and
warm CLI times) and reports/benchmark_pareto.png. See spectral_phong/bench.py.
"""

import argparse
from pathlib import Path

from spectral_phong.bench import run_benchmark

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("-o", "--outdir", type=Path, default=Path(__file__).resolve().parents[1] / "reports")
    args = parser.parse_args()
    print(run_benchmark(args.outdir, quick=args.quick))
