"""The whole job a user waits for, measured side by side in one run on this machine.

    python benchmarks/whole_job.py [--repeats K] [--quick]

Prints, with the command-line summary lines where there are any:
- ``spectral-phong --help`` and ``scenes``, and the CLI render of the default scene with an
  empty numba cache (cold) and with it warm;
- the default scene at 1536²: its warm render against writing its EXR, spectral EXR and
  PNG (the default compression, and zstd);
- XYZ → encoded sRGB of a rendered 1 MP image: ours against colour.XYZ_to_sRGB;
- the exact-Fresnel set-up per material–light pair of the ``materials`` scene, and that
  scene at its own size through ``auto`` against ``reference``, interleaved;
- factorized per pixel at 4 MP against 1 MP, each size in fresh processes (as the CLI
  renders) and both in one process (where the heap recycles the 1 MP image's memory).
``--quick`` skips the cold render and the fresh-process runs.
"""

import argparse
import dataclasses
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import colour
import numpy as np

import spectral_phong as sp
from spectral_phong.fresnel import fresnel_table
from spectral_phong.methods import factorized_terms
from spectral_phong.output import write_exr, write_png, write_spectral_exr
from spectral_phong.scene import builtin_scene_path

_FRESH_RENDER = """
import sys, time, dataclasses, spectral_phong as sp
from spectral_phong.scene import builtin_scene_path
scene = sp.load_scene(builtin_scene_path("default"))
sized = lambda size: dataclasses.replace(scene, render=dataclasses.replace(scene.render, width=size, height=size))
sp.render(sized(64), "factorized", spectral=False)
started = time.perf_counter()
sp.render(sized(int(sys.argv[1])), "factorized", spectral=False)
print(time.perf_counter() - started)
"""


def sized(scene: sp.Scene, width: int, height: int | None = None) -> sp.Scene:
    return dataclasses.replace(scene, render=dataclasses.replace(scene.render, width=width, height=height or width))


def median_seconds(run, repeats: int) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        run()
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def cli(*args: str, env: dict[str, str] | None = None) -> tuple[float, str]:
    started = time.perf_counter()
    ran = subprocess.run([sys.executable, "-m", "spectral_phong.cli", *args], capture_output=True, text=True, check=True,
                         env=env)
    return time.perf_counter() - started, ran.stdout.strip().splitlines()[-1] if ran.stdout.strip() else ""


def command_line(repeats: int, quick: bool) -> None:
    print("## Command line (wall time of the process)")
    for args in (["--help"], ["scenes"]):
        print(f"spectral-phong {' '.join(args)}: {statistics.median(cli(*args)[0] for _ in range(repeats)):.3f} s")
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as outdir:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        if not quick:
            seconds, summary = cli("render", "-o", outdir, "--quiet", env=env)
            print(f"cold render (empty numba cache): {seconds:.2f} s\n  {summary}")
        else:
            cli("render", "-o", outdir, "--quiet", env=env)
        runs = [cli("render", "-o", outdir, "--quiet", env=env) for _ in range(repeats)]
        seconds, summary = sorted(runs)[len(runs) // 2]
        print(f"warm render (median of {repeats}): {seconds:.2f} s\n  {summary}")


def file_output(repeats: int) -> None:
    print("## Default scene at 1536²: render against its files")
    scene = sized(sp.load_scene(builtin_scene_path("default")), 1536)
    sp.render(scene, "factorized")
    rendering = median_seconds(lambda: sp.render(scene, "factorized"), repeats)
    result = sp.render(scene, "factorized")
    with tempfile.TemporaryDirectory() as folder:
        for compression in ("zip", "zstd"):
            def write(compression: str = compression) -> None:
                fresh = dataclasses.replace(result)  # its sRGB conversions are computed afresh, as the CLI does
                write_exr(Path(folder) / "a.exr", fresh, compression)
                write_spectral_exr(Path(folder) / "a_spectral.exr", fresh, compression)
                write_png(Path(folder) / "a.png", fresh)

            write()
            writing = median_seconds(write, repeats)
            size = sum(p.stat().st_size for p in Path(folder).iterdir()) / 1e6
            print(f"render {rendering:.3f} s; EXR + spectral EXR + PNG ({compression}) {writing:.3f} s, {size:.0f} MB: "
                  f"{writing / rendering:.1f}× the render")


def srgb(repeats: int) -> None:
    print("## XYZ → encoded sRGB, rendered default scene at 1024²")
    xyz = sp.render(sized(sp.load_scene(builtin_scene_path("default")), 1024), "factorized", spectral=False).xyz
    sp.xyz_to_srgb(xyz[:1], clip=True)
    ours = median_seconds(lambda: sp.xyz_to_srgb(xyz, clip=True), repeats)
    theirs = median_seconds(lambda: np.clip(colour.XYZ_to_sRGB(xyz), 0.0, 1.0), repeats)
    difference = np.max(np.abs(sp.xyz_to_srgb(xyz) - colour.XYZ_to_sRGB(xyz)))
    print(f"ours {ours * 1e3:.1f} ms per MP; colour.XYZ_to_sRGB {theirs * 1e3:.1f} ms ({theirs / ours:.0f}×); "
          f"largest difference {difference:.1e}")


def exact_fresnel(repeats: int) -> None:
    print("## Exact Fresnel: the materials scene")
    scene = sp.load_scene(builtin_scene_path("materials"))
    pairs = len(scene.materials) * len(scene.lights)

    def set_up() -> None:
        fresnel_table.cache_clear()
        factorized_terms(scene)

    set_up()
    print(f"factorized set-up {median_seconds(set_up, repeats) / pairs * 1e3:.1f} ms per material–light pair ({pairs} pairs)")
    ratios = []
    for _ in range(repeats):
        fresnel_table.cache_clear()
        auto = median_seconds(lambda: sp.render(scene), 1)
        reference = median_seconds(lambda: sp.render(scene, "reference"), 1)
        ratios.append(reference / auto)
    print(f"auto ({sp.render(scene).method}) against reference at {scene.render.width}×{scene.render.height}: "
          f"{statistics.median(ratios):.1f}× faster (median of {repeats} interleaved pairs, {min(ratios):.1f}–{max(ratios):.1f})")


def scaling(repeats: int, quick: bool) -> None:
    print("## Factorized per pixel, 4 MP against 1 MP")
    scene = sp.load_scene(builtin_scene_path("default"))
    for size in (1024, 2048):
        sp.render(sized(scene, size), "factorized", spectral=False)
    one, four = (median_seconds(lambda s=s: sp.render(sized(scene, s), "factorized", spectral=False), repeats)
                 for s in (1024, 2048))
    print(f"one process: 1 MP {one * 1e3:.1f} ms, 4 MP {four * 1e3:.1f} ms, per-pixel ratio {four / 4 / one:.2f}")
    if quick:
        return
    fresh: dict[int, list[float]] = {1024: [], 2048: []}
    for _ in range(repeats):
        for size in fresh:
            ran = subprocess.run([sys.executable, "-c", _FRESH_RENDER, str(size)], capture_output=True, text=True, check=True)
            fresh[size].append(float(ran.stdout))
    one, four = (statistics.median(fresh[size]) for size in (1024, 2048))
    print(f"fresh processes: 1 MP {one * 1e3:.1f} ms, 4 MP {four * 1e3:.1f} ms, per-pixel ratio {four / 4 / one:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores, Python {sys.version.split()[0]}, numpy {np.__version__}, colour-science {colour.__version__}")
    command_line(args.repeats, args.quick)
    file_output(args.repeats)
    srgb(args.repeats)
    exact_fresnel(args.repeats)
    scaling(args.repeats, args.quick)


if __name__ == "__main__":
    main()
