"""Time one render at two git revisions in one process, interleaved (A, B, A, B, ...).

    python benchmarks/compare_revisions.py REV_A REV_B [--method M] [--size N] [--scene NAME] [--mesh] [--stage S] [--repeats K]

Each revision's ``spectral_phong/`` is exported with ``git archive`` into a temporary
folder under its own package name, so both load side by side (the package uses
relative imports only); each compiles its kernels afresh (about 20 s) before timing. Interleaving makes both
see the same machine load, which on a shared host swings by tens of percent from one
minute to the next. ``--mesh`` times the geometry pass of a 250 000-triangle sphere
over a plane instead of a render of the default scene; ``--stage geometry`` or ``--stage illumination``
only that pass of it (the method's shading of one traced buffer). ``--cold`` times instead the whole
``spectral-phong render`` of the default scene (start-up, compilation into an empty numba
cache, files written), one fresh process per run. ``--scene`` renders another built-in scene instead of the
default one, N wide at its own aspect (``--scene glass --size 666 --method adaptive``; with ``--cold``, that render
through the CLI).
"""

import argparse
import importlib
import importlib.util
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from spectral_phong.bench import mesh_scene_description  # the working tree's: plain data for either revision
from spectral_phong.scene import builtin_scene_path, load_scene  # the working tree's: for the cold run's --size

ROOT = Path(__file__).resolve().parents[1]
ROOT_OF: dict[str, Path] = {}  # exported package name → its folder


def export(revision: str, name: str, folder: Path) -> None:
    """Export ``revision``'s package into ``folder`` and import it as the package ``name``."""
    archive = subprocess.run(["git", "archive", revision, "spectral_phong"], cwd=ROOT, check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    package = folder / name
    (folder / "spectral_phong").rename(package)
    ROOT_OF[name] = package
    spec = importlib.util.spec_from_file_location(name, package / "__init__.py", submodule_search_locations=[str(package)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)


def workload(name: str, args: argparse.Namespace, mesh_path: Path):  # type: ignore[no-untyped-def]
    scene_module = importlib.import_module(f"{name}.scene")
    if args.mesh:
        geometry = importlib.import_module(f"{name}.geometry")
        scene = scene_module.Scene.from_dict(mesh_scene_description(mesh_path, args.size), source="compare")
        soup = geometry.TriangleSoup.from_objects(scene.objects)
        return lambda: geometry.trace(scene.camera, scene.objects, scene.lights, args.size, args.size, soup=soup)
    module = next(m for m in ("pipeline", "render", "shading") if (ROOT_OF[name] / f"{m}.py").is_file())  # as it was named
    pipeline = importlib.import_module(f"{name}.{module}")
    builtin = scene_module.load_scene(scene_module.builtin_scene_path(args.scene))
    scene = replace(builtin, render=replace(builtin.render, width=args.size, height=_height(builtin, args.size)))
    if args.stage == "geometry":
        geometry = importlib.import_module(f"{name}.geometry")
        return lambda: geometry.trace(scene.camera, scene.objects, scene.lights, args.size, args.size)
    if args.stage == "illumination":
        geometry, methods = importlib.import_module(f"{name}.geometry"), importlib.import_module(f"{name}.methods")
        traced = geometry.trace(scene.camera, scene.objects, scene.lights, args.size, args.size)
        illumination = methods.METHODS[args.method].prepare(scene, False)
        xyz, bands = np.empty((args.size * args.size, 3)), np.empty((args.size * args.size, 0), np.float32)
        return lambda: illumination.illuminate(traced, 0, xyz, bands)
    return lambda: pipeline.render(scene, args.method, spectral=False)


def _height(scene, width: int) -> int:  # type: ignore[no-untyped-def]
    """The height of ``scene`` rendered ``width`` wide: square for the default scene, as before; else its own aspect."""
    return width if scene.render.width == scene.render.height else max(1, round(width * scene.render.height / scene.render.width))


# A fresh process that imports an exported revision by its location and runs its CLI render.
_COLD_RUN = """
import importlib, importlib.util, sys
name, package, outdir, *flags = sys.argv[1:]
spec = importlib.util.spec_from_file_location(name, package + "/__init__.py", submodule_search_locations=[package])
sys.modules[name] = importlib.util.module_from_spec(spec)
spec.loader.exec_module(sys.modules[name])
sys.exit(importlib.import_module(name + ".cli").main(["render", *flags, "-o", outdir, "--quiet"]))
"""


def cold_run(name: str, flags: list[str]) -> float:
    """Seconds of one CLI render (of the default scene, or as ``flags`` say) by revision ``name`` with an empty numba
    cache."""
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as outdir:
        started = time.perf_counter()
        subprocess.run([sys.executable, "-c", _COLD_RUN, name, str(ROOT_OF[name]), outdir, *flags], check=True,
                       capture_output=True, env=dict(os.environ, NUMBA_CACHE_DIR=cache))
        return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("revisions", nargs=2)
    parser.add_argument("--method", default="factorized")
    parser.add_argument("--size", type=int, default=1024)
    parser.add_argument("--scene", default="default", help="a built-in scene (spectral-phong scenes)")
    parser.add_argument("--mesh", action="store_true")
    parser.add_argument("--stage", choices=("geometry", "illumination"))
    parser.add_argument("--cold", action="store_true")
    parser.add_argument("--repeats", type=int, default=12)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        folder_path = Path(folder)
        (folder_path / "spectra").symlink_to(ROOT / "spectra")
        mesh_path = folder_path / "sphere.ply"
        if args.mesh:
            import pyvista

            pyvista.Sphere(radius=1.0, theta_resolution=500, phi_resolution=250).save(mesh_path)
        runs = []
        for index, revision in enumerate(args.revisions):
            name = f"revision_{'ab'[index]}"
            export(revision, name, folder_path)
            if args.cold:
                height = _height(load_scene(builtin_scene_path(args.scene)), args.size)
                flags = [] if args.scene == "default" else ["--scene", args.scene, "--method", args.method, "--size",
                                                             f"{args.size}x{height}"]
                runs.append(lambda name=name, flags=flags: cold_run(name, flags))
                continue
            run = workload(name, args, mesh_path)
            run()  # JIT and caches
            runs.append(run)
        times: list[list[float]] = [[], []]
        for _ in range(args.repeats):
            for run, column in zip(runs, times, strict=True):
                started = time.perf_counter()
                run()
                column.append(time.perf_counter() - started)
    what = ("cold CLI render" if args.cold else "mesh geometry pass" if args.mesh else "geometry pass" if args.stage == "geometry"
            else f"{args.method} illumination pass" if args.stage else f"{args.method} render")
    for revision, column in zip(args.revisions, times, strict=True):
        size = "" if args.cold and args.scene == "default" else f" {args.size}²" if args.scene == "default" else \
            f" {args.scene} {args.size} wide"
        print(f"{revision}: {what}{size}, median {statistics.median(column):.4f} s, min {min(column):.4f} s")
    ratios = [b / a for a, b in zip(*times, strict=True)]
    print(f"{args.revisions[1]} / {args.revisions[0]}: median of pairs {statistics.median(ratios):.3f} "
          f"(range {min(ratios):.3f}–{max(ratios):.3f})")


if __name__ == "__main__":
    main()
