"""Where a factorized render of the default scene spends its time, at several band sizes.

    python benchmarks/render_stages.py [--size N] [--repeats K] [--band-pixels 13 14 15 16 17]

For each band size (log2 pixels; the renderer's default is marked), interleaved with the
others so that all see the same machine load: the whole render and its set-up, geometry
and illumination stages (RenderResult.seconds), and the lean geometry pass the bench
compares factorized with; minimum and median over the repeats. Then, at the default band
size: ``factorized_terms`` alone, and the factorized kernel on one middle band whose buffer
stays hot in cache, per hit pixel. Run with NUMBA_NUM_THREADS=1 for single-threaded figures.
"""

import argparse
import inspect
import time

import numpy as np

from spectral_phong.bench import _lean_geometry, _sized
from spectral_phong.geometry import trace_bands
from spectral_phong.methods import METHODS, factorized_terms
from spectral_phong.pipeline import band_rows, render
from spectral_phong.scene import builtin_scene_path, load_scene

DEFAULT_BAND_PIXELS = inspect.signature(render).parameters["band_pixels"].default


def stages(scene, band_exponents, repeats):  # type: ignore[no-untyped-def]
    samples = {e: [] for e in band_exponents}
    for exponent in band_exponents:  # warm-up: JIT and caches
        render(scene, "factorized", spectral=False, band_pixels=1 << exponent)
    for _ in range(repeats):
        for exponent in band_exponents:
            started = time.perf_counter()
            result = render(scene, "factorized", spectral=False, band_pixels=1 << exponent)
            total = time.perf_counter() - started
            started = time.perf_counter()
            _lean_geometry(scene)
            lean = time.perf_counter() - started
            seconds = result.seconds
            samples[exponent].append((total, seconds["setup"], seconds["geometry"], seconds["illumination"], lean))
    print("band px   | total ms min/median | setup | geometry | illumination | lean geometry | total/lean")
    for exponent, rows in samples.items():
        table = np.array(rows) * 1e3
        low, middle = table.min(axis=0), np.median(table, axis=0)
        mark = " (default)" if 1 << exponent == DEFAULT_BAND_PIXELS else ""
        print(f"2^{exponent}{mark:10} | {low[0]:.2f} / {middle[0]:.2f} | {middle[1]:.2f} | {middle[2]:.2f} | "
              f"{middle[3]:.2f} | {low[4]:.2f} / {middle[4]:.2f} | {middle[0] / middle[4]:.2f}")


def hot_band(scene, repeats):  # type: ignore[no-untyped-def]
    """The factorized illumination of the band with the most hit pixels, again and again on the same buffer."""
    width, height = scene.render.width, scene.render.height
    hottest, hits = None, -1
    for _, _, band in trace_bands(scene.camera, scene.objects, scene.lights, width, height, band_rows(width),
                                  scene.triangle_soup):
        count = int(np.count_nonzero(band.material_id >= 0))
        if count > hits:
            hottest, hits = type(band)(*(np.array(array) for array in band)), count
    illumination = METHODS["factorized"].prepare(scene, keep_spectral=False)
    xyz, no_bands = np.empty((hottest.material_id.size, 3)), np.empty((hottest.material_id.size, 0), np.float32)
    illumination.illuminate(hottest, 0, xyz, no_bands)
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        illumination.illuminate(hottest, 0, xyz, no_bands)
        times.append(time.perf_counter() - started)
    print(f"shade_factorized, one hot band of {hottest.material_id.size} pixels ({hits} hit): min {min(times) * 1e3:.3f} ms, "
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
