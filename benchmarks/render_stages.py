"""Where a factorized render of the default scene spends its time, at several band sizes.

    python benchmarks/render_stages.py [--size N] [--repeats K] [--band-pixels 13 14 15 16 17]

For each band size (log2 pixels; the renderer's default is marked), interleaved with the
others so that all see the same machine load: the whole render and its set-up, geometry
and illumination stages (RenderResult.seconds), and the lean geometry pass the bench
compares factorized with; minimum and median over the repeats. Then, at the default band
size: ``factorized_terms`` alone, and ``shade_factorized`` on one middle band whose buffer
stays hot in cache, per hit pixel. Run with NUMBA_NUM_THREADS=1 for single-threaded figures.
"""

import argparse
import time

import numpy as np

from spectral_phong import shading
from spectral_phong._kernels import phong
from spectral_phong.bench import _lean_geometry, _sized
from spectral_phong.methods import factorized_terms
from spectral_phong.scene import builtin_scene_path, load_scene


def stages(scene, band_exponents, repeats):  # type: ignore[no-untyped-def]
    default = shading._BAND_PIXELS
    samples = {e: [] for e in band_exponents}
    for exponent in band_exponents:  # warm-up: JIT and caches
        shading._BAND_PIXELS = 1 << exponent
        shading.render(scene, "factorized", spectral=False)
    for _ in range(repeats):
        for exponent in band_exponents:
            shading._BAND_PIXELS = 1 << exponent
            started = time.perf_counter()
            result = shading.render(scene, "factorized", spectral=False)
            total = time.perf_counter() - started
            started = time.perf_counter()
            _lean_geometry(scene)
            lean = time.perf_counter() - started
            seconds = result.seconds
            samples[exponent].append((total, seconds["setup"], seconds["geometry"], seconds["illumination"], lean))
    shading._BAND_PIXELS = default
    print("band px   | total ms min/median | setup | geometry | illumination | lean geometry | total/lean")
    for exponent, rows in samples.items():
        table = np.array(rows) * 1e3
        low, middle = table.min(axis=0), np.median(table, axis=0)
        mark = " (default)" if 1 << exponent == default else ""
        print(f"2^{exponent}{mark:10} | {low[0]:.2f} / {middle[0]:.2f} | {middle[1]:.2f} | {middle[2]:.2f} | "
              f"{middle[3]:.2f} | {low[4]:.2f} / {middle[4]:.2f} | {middle[0] / middle[4]:.2f}")


def hot_band(scene, repeats):  # type: ignore[no-untyped-def]
    """shade_factorized on the band with the most hit pixels, called again and again on the same buffer."""
    captured = []
    kernel = phong.shade_factorized

    def capture(*args):  # type: ignore[no-untyped-def]
        captured.append(tuple(np.array(a) if isinstance(a, np.ndarray) else a for a in args))
        return kernel(*args)

    phong.shade_factorized = capture
    try:
        shading.render(scene, "factorized", spectral=False)
    finally:
        phong.shade_factorized = kernel
    args = max(captured, key=lambda band: int(np.count_nonzero(band[0] >= 0)))
    kernel(*args)
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        kernel(*args)
        times.append(time.perf_counter() - started)
    hits = int(np.count_nonzero(args[0] >= 0))
    print(f"shade_factorized, one hot band of {args[0].size} pixels ({hits} hit): min {min(times) * 1e3:.3f} ms, "
          f"{min(times) / hits * 1e9:.1f} ns per hit pixel")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=1024)
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--band-pixels", type=int, nargs="+", default=[13, 14, 15, 16, 17], metavar="LOG2")
    args = parser.parse_args()
    scene = _sized(load_scene(builtin_scene_path("default")), args.size, args.size)
    stages(scene, args.band_pixels, args.repeats)
    factorized_terms(scene, False)
    started = time.perf_counter()
    for _ in range(100):
        factorized_terms(scene, False)
    print(f"factorized_terms: {(time.perf_counter() - started) * 10:.3f} ms per call (mean of 100)")
    hot_band(scene, 10 * args.repeats)


if __name__ == "__main__":
    main()
