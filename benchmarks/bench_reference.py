"""Benchmark the reference method on the default scene (issue #2's targets).

    python benchmarks/bench_reference.py [--size 1024] [--repeats 5] [--out reports/benchmark_reference.md]

Measures, side by side in one run on this machine:
- cold CLI render of the default scene with an empty numba cache (JIT included),
  then the same command with the cache warm;
- warm in-process render at SIZE×SIZE (median of REPEATS), split into geometry,
  illumination (per-wavelength Phong fused with the CMF contraction) and colour;
- the plain-numpy equation (tests/reference/phong.py) on the same geometry, as the peer.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import colour
import numba
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import spectral_phong as sp  # noqa: E402
from spectral_phong.colorimetry import integration_weights  # noqa: E402
from spectral_phong.geometry import trace  # noqa: E402
from spectral_phong.scene import builtin_scene_path  # noqa: E402
from tests.reference.phong import phong_spectral_radiance  # noqa: E402


def _cli_seconds(cache_dir: str, outdir: str) -> float:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "spectral_phong.cli", "render", "-o", outdir, "--quiet"],
                   check=True, env=env, capture_output=True)
    return time.perf_counter() - started


def _numpy_reference_seconds(scene: sp.Scene, size: int) -> float:
    """The plain-numpy equation on the same geometry (one material at a time), whole image."""
    buffer = trace(scene.camera, scene.objects, scene.lights, size, size)
    grid = sp.REFERENCE_GRID
    weights = integration_weights(grid, white=scene.white().on_grid(grid))
    light_spd = np.array([light.spectrum.on_grid(grid) * light.intensity for light in scene.lights])
    ambient = scene.ambient.spectrum.on_grid(grid) * scene.ambient.intensity
    started = time.perf_counter()
    xyz = np.zeros((size * size, 3))
    for index, material in enumerate(scene.materials):
        pixels = buffer.material_id == index
        radiance = phong_spectral_radiance(
            buffer.normal[pixels], buffer.to_viewer[pixels], buffer.to_light[pixels], buffer.visibility[pixels],
            np.ones(buffer.visibility[pixels].shape), material.k_a, material.k_d, material.k_s, material.shininess,
            material.diffuse.on_grid(grid), light_spd, ambient,
        )
        xyz[pixels] = radiance @ weights
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=1024)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, default=ROOT / "reports" / "benchmark_reference.md")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as outdir:
        cold = _cli_seconds(cache, outdir)
        warm_cache = _cli_seconds(cache, outdir)

    base = sp.load_scene(builtin_scene_path("default"))
    scene = replace(base, render=replace(base.render, width=args.size, height=args.size))
    sp.render(scene, spectral=False)  # compile / load the kernels
    runs = []
    for _ in range(args.repeats):
        started = time.perf_counter()
        result = sp.render(scene, spectral=False)
        runs.append((time.perf_counter() - started, result.seconds))
    total = statistics.median(r[0] for r in runs)
    stages = {k: statistics.median(r[1][k] for r in runs) for k in runs[0][1]}
    numpy_seconds = _numpy_reference_seconds(scene, args.size)

    lines = [
        "# Reference method benchmark (default scene)",
        "",
        f"Command: `python benchmarks/bench_reference.py --size {args.size} --repeats {args.repeats}`",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
        f"Python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}, "
        f"colour-science {colour.__version__}; numba threads {numba.get_num_threads()}.",
        "",
        "| measurement | seconds |",
        "| --- | ---: |",
        f"| CLI render of the default scene (512×512), cold numba cache (JIT included) | {cold:.2f} |",
        f"| the same CLI command, numba cache warm | {warm_cache:.2f} |",
        f"| warm render {args.size}×{args.size}, 471 wavelengths, median of {args.repeats} | {total:.3f} |",
        *[f"| — {stage} | {seconds:.3f} |" for stage, seconds in stages.items()],
        f"| plain-numpy equation on the same geometry (illumination + CMF only) | {numpy_seconds:.3f} |",
        "",
        f"Illumination kernel vs plain numpy: {numpy_seconds / stages['illumination']:.1f}× faster.",
        "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
