"""Size and write time of each lossless OpenEXR compression on the default scene's files, per thread count.

    python benchmarks/exr_compression.py [--size N] [--repeats K]

Renders the default scene once at N² (factorized), then writes its EXR and spectral EXR
(float32 and half) with every lossless compression the bindings offer, at 1 thread and at
one per core, interleaved; prints the median seconds and the size of each, beside the
render's own time. The measurement behind ``render.exr_compression``'s default.
"""

import argparse
import os
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import OpenEXR

from spectral_phong.output import write_exr, write_spectral_exr
from spectral_phong.pipeline import render
from spectral_phong.scene import builtin_scene_path, load_scene

LOSSLESS = ("none", "rle", "zips", "zip", "piz", "zstd", "htj2k256", "htj2k32")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=1536)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    scene = load_scene(builtin_scene_path("default"))
    scene = replace(scene, render=replace(scene.render, width=args.size, height=args.size))
    render(scene, "factorized")
    started = time.perf_counter()
    result = render(scene, "factorized")
    rendering = time.perf_counter() - started
    bands = result.spectral.shape[-1]
    print(f"default scene {args.size}², {bands} spectral bands: render {rendering:.3f} s (warm)")
    threads = sorted({1, len(os.sched_getaffinity(0))})
    cases = [(kind, compression, dtype, count) for compression in LOSSLESS for count in threads
             for kind, dtype in (("exr", "float32"), ("spectral", "float32"), ("spectral", "half"))]
    seconds: dict[tuple, list[float]] = {case: [] for case in cases}
    sizes: dict[tuple, int] = {}
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(args.repeats):
            for case in cases:
                kind, compression, dtype, count = case
                OpenEXR.set_global_thread_count(count)
                path = Path(folder) / f"{kind}.exr"
                started = time.perf_counter()
                if kind == "exr":
                    write_exr(path, result, compression=compression)
                else:
                    write_spectral_exr(path, result, compression=compression, dtype=dtype)
                seconds[case].append(time.perf_counter() - started)
                sizes[case] = path.stat().st_size
    print(f"{'file':<9} {'dtype':<8} {'compression':<11} {'threads':>7} {'seconds':>8} {'MB':>8}")
    for case in cases:
        kind, compression, dtype, count = case
        print(f"{kind:<9} {dtype:<8} {compression:<11} {count:>7} {statistics.median(seconds[case]):8.3f} {sizes[case] / 1e6:8.1f}")


if __name__ == "__main__":
    main()
