"""A spectral cube larger than memory, streamed to Zarr: peak memory and throughput beside the disk's.

    python benchmarks/zarr_stream.py [--size 8192] [--step 10] [--folder DIR]

Renders the default scene at SIZE² with a STEP nm spectral image (8192² at 10 nm: 41 bands,
an 11 GB float32 cube) with ``-f zarr`` as the command line does, in a child process whose
peak resident memory is read back (getrusage). Beside it, in the same run: the disk's raw
sequential write speed (64 MiB blocks, fsync at the end) into the same folder.
"""

import argparse
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def raw_write_speed(folder: Path, total_bytes: int) -> float:
    """MB/s of writing ``total_bytes`` of incompressible data sequentially, fsync included."""
    block = np.random.default_rng(0).integers(0, 256, 64 << 20, dtype=np.uint8).tobytes()
    target = folder / "raw.bin"
    started = time.perf_counter()
    with target.open("wb") as file:
        for _ in range(max(1, total_bytes // len(block))):
            file.write(block)
        file.flush()
        os.fsync(file.fileno())
    seconds = time.perf_counter() - started
    written = target.stat().st_size
    target.unlink()
    return written / seconds / 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=8192)
    parser.add_argument("--step", type=float, default=10.0)
    parser.add_argument("--folder", type=Path, default=None, help="where to write (default: a temporary folder)")
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(dir=args.folder))
    try:
        command = [sys.executable, "-m", "spectral_phong.cli", "render", "--scene", "default", "--size", f"{args.size}x{args.size}",
                   "--set", f"render.spectral_step={args.step:g}", "--method", "factorized", "-f", "zarr", "--quiet", "-o", str(folder)]
        started = time.perf_counter()
        completed = subprocess.run(command, capture_output=True, text=True)
        wall = time.perf_counter() - started
        if completed.returncode:
            sys.exit(completed.stderr)
        peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        bands = int(round(400 / args.step)) + 1
        cube = args.size * args.size * (4 * bands + 4 * 3 + 4 * 3) / 1e6  # spectral, XYZ and sRGB float32, MB
        on_disk = sum(p.stat().st_size for p in (folder / "default.zarr").rglob("*") if p.is_file()) / 1e6
        streamed = float(re.search(r"bands ([\d.]+) s", completed.stdout)[1])
        raw = raw_write_speed(folder, int(min(on_disk, 4000) * 1e6))
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    print(completed.stdout.strip())
    print(f"{args.size}² at {args.step:g} nm ({bands} bands): cube {cube / 1e3:.1f} GB uncompressed, {on_disk / 1e3:.2f} GB on disk; "
          f"peak resident memory {peak_mb:.0f} MB; whole command {wall:.1f} s")
    print(f"  streaming throughput {cube / streamed:.0f} MB/s of cube ({on_disk / streamed:.0f} MB/s written to disk) "
          f"against the disk's raw sequential write {raw:.0f} MB/s")


if __name__ == "__main__":
    main()
