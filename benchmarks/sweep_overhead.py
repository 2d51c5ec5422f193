"""What a Dask cluster costs a sweep: 16 variants of the default scene, one after another in one
process against ``--workers 2``, each as the whole command a user runs (start-up, cluster, files).

    python benchmarks/sweep_overhead.py [--variants 16] [--size 512] [--repeats 2]

Two cores cannot show a speed-up; they show the overhead. Runs alternate (in-process, cluster,
in-process, …) so that both see the same machine load. Prints the wall times and their ratio,
the per-task overhead on the cluster (the workers' time not spent in the tasks' own render and
files, per task), and the time projected for N machines from those measurements.
"""

import argparse
import csv
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def sweep(outdir: Path, variants: int, size: int, cluster: bool) -> tuple[float, list[float]]:
    values = ",".join(str(5 + 5 * i) for i in range(variants))
    command = [sys.executable, "-m", "spectral_phong.cli", "sweep", "--scene", "default", "--set", f"materials.0.n={values}",
               "--size", f"{size}x{size}", "--quiet", "-o", str(outdir)] + (["--workers", "2"] if cluster else [])
    started = time.perf_counter()
    completed = subprocess.run(command, capture_output=True, text=True)
    wall = time.perf_counter() - started
    if completed.returncode:
        sys.exit(completed.stderr)
    with (outdir / "sweep.csv").open() as table:
        return wall, [float(row["seconds"]) for row in csv.DictReader(table)]


def cluster_start_and_close(fork: bool) -> tuple[float, float]:
    """Seconds to start and to close a 2-worker LocalCluster as the command line does (fork) or spawned."""
    from spectral_phong.distributed import start_cluster
    from spectral_phong.sweep import render_variant  # noqa: F401  (what forked workers inherit)

    started = time.perf_counter()
    _, close = start_cluster(2, announce=lambda line: None, fork=fork)
    opened = time.perf_counter()
    close()
    return opened - started, time.perf_counter() - opened


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=16)
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    alone, spread, fixed, task_seconds = [], [], [], []
    with tempfile.TemporaryDirectory() as scratch:
        sweep(Path(scratch) / "warm", 2, 64, cluster=False)  # numba's cache, the OS's file cache
        for repeat in range(args.repeats):
            alone.append(sweep(Path(scratch) / f"alone{repeat}", args.variants, args.size, cluster=False)[0])
            wall, seconds = sweep(Path(scratch) / f"spread{repeat}", args.variants, args.size, cluster=True)
            spread.append(wall)
            task_seconds += seconds
            fixed.append(sweep(Path(scratch) / f"fixed{repeat}", 2, 16, cluster=True)[0])  # start-up and cluster, no work
    one, two, start = statistics.median(alone), statistics.median(spread), statistics.median(fixed)
    task = statistics.median(task_seconds)
    # Two one-core workers have 2 (T - S) seconds between them; what the tasks did not use is overhead.
    overhead = max(0.0, (2 * (two - start) - args.variants * task) / args.variants)
    print(f"{args.variants} variants of the default scene at {args.size}², {args.repeats} alternating runs each (medians):")
    print(f"  one process, one after another (2 kernel threads): {one:.2f} s")
    print(f"  --workers 2 (LocalCluster, 1 kernel thread each):  {two:.2f} s = {two / one:.2f}× the single process")
    print(f"  fixed cost S (start-up, cluster start, 2 tiny tasks): {start:.2f} s; task t (render + files on one core): "
          f"{task:.3f} s; overhead per task o: {overhead:.3f} s")
    for fork in (True, False):
        opening, closing = cluster_start_and_close(fork)
        print(f"  LocalCluster of 2 workers alone, {'forked' if fork else 'spawned'}: start {opening:.2f} s, close {closing:.2f} s")
    print("  projected T(N) = S + ceil(V / N) (t + o) for V = 1024 variants on N one-core machines (equal tasks, dispatch")
    print("  and a shared file system not the bottleneck, S unchanged):")
    for machines in (1, 4, 16, 64, 256):
        projected = start + math.ceil(1024 / machines) * (task + overhead)
        print(f"    N = {machines:>3}: {projected:8.1f} s  (speed-up {(start + 1024 * (task + overhead)) / projected:.1f}×)")


if __name__ == "__main__":
    main()
