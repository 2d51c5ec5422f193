"""Speed against accuracy for every evaluation method (``spectral-phong bench``).

For each benchmark scene and each method setting: the warm render time per
megapixel (median of interleaved rounds after one warm-up) and ΔE2000 against the
reference render (mean, 95th percentile, max over covered pixels). Beside them,
in the same run: the integration step against colour-science's ``msds_to_XYZ``,
the plain-numpy equation (spectral_phong.validation.numpy_phong), a lean
geometry-only pass, and the 1024×1024 default-scene targets.
"""

from __future__ import annotations

import collections
import os
import platform
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any

import colour
import numba
import numpy as np
from tqdm import tqdm

from ._jit import workers
from ._provenance import commit
from .colorimetry import delta_e_2000, spectral_to_xyz, xyz_to_srgb
from .geometry import TriangleSoup, trace, trace_bands
from .grid import REFERENCE_GRID
from .methods import METHODS, charted, disperses, sampling_for
from .pipeline import auto_method, band_rows, render
from .scene import Scene, builtin_scene_path, load_scene
from .validation.numpy_phong import phong_spectral_radiance

__all__ = ["SETTINGS", "benchmark_scenes", "colorchecker_scene", "mesh_scene_description", "run_benchmark"]

SETTINGS: list[tuple[str, dict[str, float]]] = charted("benchmark")
LAMPS = ("D65", "A", "FL2", "FL11", "LED-B1")


def colorchecker_scene(lamp: str, size: int = 96) -> Scene:
    """The 24 ColorChecker N Ohta patches as Lambertian spheres (6 × 4), lit from the camera by ``lamp``."""
    patches = list(colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"])
    materials = [{"name": p, "diffuse": f"colorchecker:{p}", "k_a": 0.0, "k_d": 1.0, "k_s": 0.0} for p in patches]
    objects = [{"type": "sphere", "center": [-2.5 + (i % 6), 1.5 - i // 6, 0], "radius": 0.46, "material": p}
               for i, p in enumerate(patches)]
    return Scene.from_dict({
        "render": {"width": size, "height": size * 2 // 3, "spectral_step": 0},
        "camera": {"type": "orthographic", "position": [0, 0, 10], "height": 4.0},
        "lights": [{"type": "directional", "direction": [0.2, 0.3, 1.0], "spectrum": f"illuminant:{lamp}"}],
        "materials": materials, "objects": objects,
    }, source=f"colorchecker under {lamp}")


def _sized(scene: Scene, width: int, height: int) -> Scene:
    return replace(scene, render=replace(scene.render, width=width, height=height, spectral_step_nm=0.0))


def benchmark_scenes(size: int) -> dict[str, Scene]:
    scenes = {"default": _sized(load_scene(builtin_scene_path("default")), size, size)}
    scenes |= {f"ColorChecker/{lamp}": colorchecker_scene(lamp, size) for lamp in LAMPS}
    scenes["materials"] = _sized(load_scene(builtin_scene_path("materials")), size, size * 9 // 16)
    scenes["glass"] = _sized(load_scene(builtin_scene_path("glass")), size, size * 9 // 16)
    return scenes


def _timed(function: Any, repeats: int) -> tuple[float, Any]:
    function()  # warm-up: JIT, caches
    times, value = [], None
    for _ in range(repeats):
        started = time.perf_counter()
        value = function()
        times.append(time.perf_counter() - started)
    return statistics.median(times), value


@dataclass
class Row:
    scene: str
    method: str
    seconds_per_megapixel: float
    mean: float
    p95: float
    max: float


def _interleaved(functions: list[Any], rounds: int, progress: Any) -> list[tuple[float, Any]]:
    """The median time and last value of each function over ``rounds`` rounds that run every function
    once in turn, after a warm-up of each: drift in the host's load falls on all alike, so their ratios
    hold (timed one after the other, drift falls on whichever runs during it)."""
    values = [function() for function in functions]  # warm-up: JIT, caches
    times: list[list[float]] = [[] for _ in functions]
    for _ in range(rounds):
        for index, function in enumerate(functions):
            started = time.perf_counter()
            values[index] = function()
            times[index].append(time.perf_counter() - started)
        progress.update()
    return [(statistics.median(spent), value) for spent, value in zip(times, values)]


def _method_rows(scenes: dict[str, Scene], rounds: int, progress: bool) -> list[Row]:
    rows = []
    with tqdm(total=len(scenes) * rounds, desc="bench", disable=not progress, leave=False) as bar:
        for name, scene in scenes.items():
            # Recursion refuses factorized: its products cannot carry a path's spectral weights. Without dispersion
            # adaptive is grid.
            settings = [(method, changes) for method, changes in SETTINGS if not (scene.recursive and method == "factorized")
                        and (method != "adaptive" or disperses(scene))]
            configured = [replace(scene, render=replace(scene.render, **changes)) for _, changes in settings]
            timed = _interleaved([partial(render, each, method, spectral=False)
                                  for each, (method, _) in zip(configured, settings)], rounds, bar)
            reference = next(result.xyz for (method, _), (_, result) in zip(settings, timed) if method == "reference")
            covered = np.any(reference > 0, axis=-1)
            megapixels = scene.render.width * scene.render.height / 1e6
            for (method, changes), (seconds, result) in zip(settings, timed):
                errors = delta_e_2000(result.xyz[covered], reference[covered], scene.white_xyz())
                rows.append(Row(name, setting_label(method, changes), seconds / megapixels, float(errors.mean()),
                                float(np.percentile(errors, 95)), float(errors.max())))
    return rows


def _peers(size: int, repeats: int) -> list[tuple[str, float, str]]:
    """(name, seconds, note) of the side-by-side measurements on the default scene."""
    scene = _sized(load_scene(builtin_scene_path("default")), size, size)
    peers = []
    geometry, buffer = _timed(lambda: trace(scene.camera, scene.objects, scene.lights, size, size), repeats)
    peers.append((f"geometry-only pass (trace), {size}²", geometry, "primary + shadow rays"))
    full = replace(scene, render=replace(scene.render, spectral_step_nm=1.0, spectral_range_nm=(360.0, 830.0)))
    spectral = render(full, "reference").spectral  # float32, as the renderer keeps it
    sampling = sampling_for(scene, "reference", False)
    white = scene.white().on_grid(REFERENCE_GRID)
    shape = colour.SpectralShape(REFERENCE_GRID.start_nm, REFERENCE_GRID.stop_nm, REFERENCE_GRID.step_nm)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    # msds_to_XYZ weights by an illuminant: a flat one, with k fixed to our normaliser
    # (times 100: colour-science's integration result is on its 0–100 scale).
    flat = colour.SpectralDistribution(np.ones(REFERENCE_GRID.size), REFERENCE_GRID.wavelengths)
    k = 100.0 / float(white @ cmfs.values[:, 1] * REFERENCE_GRID.step_nm)

    def ours() -> np.ndarray:
        return spectral_to_xyz(spectral, REFERENCE_GRID.wavelengths, white=white)

    def theirs() -> np.ndarray:
        return colour.msds_to_XYZ(spectral, cmfs, flat, k=k, method="Integration", shape=shape)

    # Interleaved pairs with a pause after each: colour-science's matrix product leaves BLAS
    # threads spinning for a while, which slowed whatever ran next on these 2 cores.
    ratio, low, high, our_seconds, their_seconds = _paired(ours, theirs, repeats, settle_seconds=0.3)
    xyz, their_xyz = ours(), theirs()
    gap = float(np.max(np.abs(their_xyz - xyz)) / np.max(np.abs(xyz)))
    peers.append((f"integration: spectral_to_xyz on the ({size}, {size}, 471) float32 spectral image", our_seconds,
                  "one parallel pass, float64 sums"))
    peers.append(("integration: colour.msds_to_XYZ on the same array", their_seconds,
                  f"{ratio:.1f}× slower (median of interleaved pairs, range {low:.1f}–{high:.1f}); "
                  f"max relative gap {gap:.1e}"))
    def numpy_reference() -> None:
        for index, material in enumerate(scene.materials):
            pixels = buffer.material_id == index
            radiance = phong_spectral_radiance(buffer.normal[pixels], buffer.to_viewer[pixels], buffer.to_light[pixels],
                                               buffer.visibility[pixels], np.ones(buffer.visibility[pixels].shape),
                                               material.k_a, material.k_d, material.k_s, material.shininess,
                                               sampling.diffuse[index], sampling.light_spd, sampling.ambient_spd)
            _ = radiance @ sampling.cmf_weights

    plain, _ = _timed(numpy_reference, max(1, repeats // 2))
    peers.append((f"plain-numpy equation (validation.numpy_phong) on the same geometry, {size}²", plain, "illumination + CMF only"))
    return peers


def _lean_geometry(scene: Scene) -> None:
    """The geometry pass alone, band by band into one buffer (as a direct render traces its bands)."""
    width, height = scene.render.width, scene.render.height
    for _ in trace_bands(scene.camera, scene.objects, scene.lights, width, height, band_rows(width), scene.triangle_soup):
        pass


def _paired(first: Any, second: Any, repeats: int, settle_seconds: float = 0.0) -> tuple[float, float, float, float, float]:
    """second's time over first's, measured in interleaved pairs so that both see the same machine
    load, with a pause of ``settle_seconds`` after each pair: (median ratio, lowest, highest, median
    first s, median second s)."""
    first(), second()
    pairs = []
    for _ in range(max(repeats, 7)):
        time.sleep(settle_seconds)
        started = time.perf_counter()
        first()
        middle = time.perf_counter()
        second()
        pairs.append((middle - started, time.perf_counter() - middle))
    ratios = [b / a for a, b in pairs]
    return (statistics.median(ratios), min(ratios), max(ratios),
            statistics.median(a for a, _ in pairs), statistics.median(b for _, b in pairs))


def _targets(repeats: int) -> list[tuple[str, float, str]]:
    """The 1024×1024 default-scene targets: factorized ≤ 0.15 s and ≤ 2× the geometry pass, reference ≤ 1.5 s."""
    scene = _sized(load_scene(builtin_scene_path("default")), 1024, 1024)
    ratio, low, high, lean, factorized = _paired(lambda: _lean_geometry(scene),
                                                 lambda: render(scene, "factorized", spectral=False), repeats)
    reference, _ = _timed(lambda: render(scene, "reference", spectral=False), repeats)
    result = render(scene, "factorized", spectral=False)
    srgb, _ = _timed(lambda: xyz_to_srgb(result.xyz, clip=True), repeats)
    colour_srgb, _ = _timed(lambda: np.clip(colour.XYZ_to_sRGB(result.xyz), 0, 1), repeats)
    return [
        ("geometry-only pass, default scene 1024² (bands into one buffer, as render)", lean, "the lean pass factorized is compared with"),
        ("factorized, default scene 1024² (to XYZ)", factorized,
         f"{ratio:.2f}× the geometry pass (median of interleaved pairs, range {low:.2f}–{high:.2f}); target ≤ 0.15 s, ≤ 2×"),
        ("reference, default scene 1024² (to XYZ)", reference, "target ≤ 1.5 s; ratio to factorized below"),
        ("XYZ → encoded sRGB of that image (xyz_to_srgb, clipped)", srgb, "RenderResult.srgb; target ≤ 0.010 s"),
        ("the same by colour.XYZ_to_sRGB and np.clip", colour_srgb, f"{colour_srgb / srgb:.0f}× ours"),
    ]


def glass_targets(repeats: int, width: int = 1333) -> list[tuple[str, float, str]]:
    """The built-in glass scene at about 1 MP (``width`` × 9/16 of it): reference ≤ 30 s warm, and auto at
    tolerance 0.1 ≤ 3 s warm with its error measured against that reference."""
    scene = _sized(load_scene(builtin_scene_path("glass")), width, width * 9 // 16)
    reference_seconds, reference = _timed(lambda: render(scene, "reference", spectral=False), repeats)
    chosen, method, _ = auto_method(scene, spectral=False)
    auto_seconds, picked = _timed(lambda: render(scene, spectral=False), repeats)
    errors = delta_e_2000(picked.xyz, reference.xyz, scene.white_xyz())
    megapixels = width * (width * 9 // 16) / 1e6
    return [
        (f"reference, glass scene {width}×{width * 9 // 16} ({megapixels:.2f} MP, to XYZ)", reference_seconds,
         f"target ≤ 30 s; truncation bound {reference.truncation_bound:.2g}"),
        (f"auto at tolerance 0.1, glass scene, the same size: {setting_label(method, _changes(chosen, method))}",
         auto_seconds, f"target ≤ 3 s (its choice included); ΔE2000 against reference: mean {errors.mean():.3f}, "
                       f"p99.9 {np.percentile(errors, 99.9):.3f}, max {errors.max():.3f}"),
    ]


def _changes(scene: Scene, method: str) -> dict[str, float]:
    """The settings of ``method`` that auto varies, at their values in ``scene``, as SETTINGS writes them."""
    keys = sorted({key for settings in METHODS[method].auto_settings for key in settings})
    return {key: getattr(scene.render, key) for key in keys}


def _ratio_lines(repeats: int) -> list[str]:
    """The reference/factorized speed ratio (target ≥ 20×) at 1024² and at the default scene's own size, whole
    renders and their illumination passes alone (the geometry pass is the same for both)."""
    default = load_scene(builtin_scene_path("default"))
    lines = ["## Reference against factorized, interleaved pairs", "",
             "Each pair renders factorized then reference (to XYZ), so both see the same machine load. Target ≥ 20×.", "",
             "| default scene | factorized s (median) | reference s (median) | ratio, median of pairs | lowest | highest "
             "| illumination passes only |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for size in (1024, default.render.width):
        scene = _sized(default, size, size)
        illumination: dict[str, list[float]] = collections.defaultdict(list)

        def run(method: str, scene: Scene = scene, illumination: dict[str, list[float]] = illumination) -> None:
            illumination[method].append(render(scene, method, spectral=False).seconds["illumination"])

        median, low, high, fast, slow = _paired(lambda: run("factorized"), lambda: run("reference"), repeats)
        passes = statistics.median(illumination["reference"]) / statistics.median(illumination["factorized"])
        lines.append(f"| {size}² | {fast:.4f} | {slow:.4f} | {median:.1f}× | {low:.1f}× | {high:.1f}× | {passes:.0f}× |")
    return lines


def mesh_scene_description(path: Path, size: int) -> dict[str, Any]:
    """The mesh benchmark scene (a size² view of the mesh at ``path`` over a plane, one shadowing
    point light) as a scene-file dict: plain data, so that benchmarks/compare_revisions.py can
    hand it to any revision's Scene.from_dict."""
    return {
        "render": {"width": size, "height": size, "spectral_step": 0},
        "camera": {"position": [0, 0.5, 5], "look_at": [0, 0, 0], "fov": 40},
        "lights": [{"type": "point", "position": [3, 4, 5]}],
        "materials": [{"name": "m"}],
        "objects": [{"type": "mesh", "path": str(path), "material": "m"},
                    {"type": "plane", "point": [0, -1, 0], "normal": [0, 1, 0], "material": "m"}],
    }


def _mesh_targets(repeats: int) -> list[tuple[str, float, str]]:
    """The mesh target: 1024² visibility of a 1M-triangle mesh with one shadowing point light ≤ 1.5 s."""
    import tempfile

    import pyvista

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "sphere.ply"
        pyvista.Sphere(radius=1.0, theta_resolution=1000, phi_resolution=502).save(path)
        started = time.perf_counter()
        scene = Scene.from_dict(mesh_scene_description(path, 1024), source="bench")
        load = time.perf_counter() - started
    build, soup = _timed(lambda: TriangleSoup.from_objects(scene.objects), max(1, repeats // 2))
    visibility, _ = _timed(lambda: trace(scene.camera, scene.objects, scene.lights, 1024, 1024, soup=soup), repeats)
    triangles = len(soup.triangles)
    return [
        (f"read + triangulate + normals of a {triangles:,}-triangle PLY (pyvista)", load, "scene load"),
        (f"BVH build, {triangles:,} triangles", build, "set-up, once per scene"),
        ("visibility 1024² (primary + shadow rays), 1M-triangle mesh + plane, 1 point light", visibility, "target ≤ 1.5 s"),
    ]


def _cold_cli_seconds() -> tuple[float, float]:
    import tempfile

    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as outdir:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        times = []
        for _ in range(2):
            started = time.perf_counter()
            subprocess.run([sys.executable, "-m", "spectral_phong.cli", "render", "-o", outdir, "--quiet"],
                           check=True, env=env, capture_output=True)
            times.append(time.perf_counter() - started)
    return times[0], times[1]


TOLERANCES = (0.1, 1.0, 5.0)  # the ΔE2000 tolerances the chart marks, with auto's pick at each


def setting_label(method: str, changes: dict[str, float]) -> str:
    """``grid step=10``: a method and the render settings it runs at, as the reports label them."""
    return method + "".join(f" {k.removesuffix('_nm')}={v:g}" for k, v in changes.items())


def auto_picks(scenes: dict[str, Scene]) -> dict[str, dict[float, str]]:
    """What ``auto`` picks for each scene (to XYZ) at each of TOLERANCES, labelled as the benchmark rows are."""
    picks: dict[str, dict[float, str]] = {}
    for name, scene in scenes.items():
        picks[name] = {}
        for tolerance in TOLERANCES:
            chosen, method, _ = auto_method(replace(scene, render=replace(scene.render, tolerance=tolerance)), spectral=False)
            picks[name][tolerance] = setting_label(method, _changes(chosen, method))
    return picks


def fastest_within(rows: list[Row], scene: str, tolerance: float) -> Row | None:
    """The scene's fastest row whose largest ΔE2000 is within ``tolerance``."""
    within = [row for row in rows if row.scene == scene and row.max <= tolerance]
    return min(within, key=lambda row: row.seconds_per_megapixel) if within else None


def _fastest_and_pick(rows: list[Row], scene: str, tolerance: float, pick: str) -> str:
    fastest = fastest_within(rows, scene, tolerance)
    picked = next((row for row in rows if row.scene == scene and row.method == pick), None)
    ratio = f" ({picked.seconds_per_megapixel / fastest.seconds_per_megapixel:.2f}×)" if fastest and picked else ""
    return f"{fastest.method if fastest else '—'} | {pick}{ratio}"


def pareto_front(rows: list[Row]) -> list[Row]:
    """The rows no other row beats in both time and largest error, by rising error."""
    front: list[Row] = []
    for row in sorted(rows, key=lambda r: (r.max, r.seconds_per_megapixel)):
        if not front or row.seconds_per_megapixel < front[-1].seconds_per_megapixel:
            front.append(row)
    return front


def _pareto_chart(rows: list[Row], picks: dict[str, dict[float, str]], path: Path) -> None:
    """Small multiples, one panel per scene: each method's settings joined by a line and labelled, the
    Pareto front, the tolerance lines and auto's pick at each tolerance."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    floor = 1e-6  # exact methods (ΔE at float rounding) are drawn on this line
    scenes = list(dict.fromkeys(row.scene for row in rows))
    columns = 4
    figure, axes = plt.subplots(-(-len(scenes) // columns), columns, figsize=(4.2 * columns, 3.6 * -(-len(scenes) // columns)),
                                dpi=110, squeeze=False)
    families = list(dict.fromkeys(row.method.split(" ")[0] for row in rows))
    styles = dict(zip(families, zip("osD^vP*X", plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False), strict=False))
    for axis, scene in zip(axes.flat, scenes, strict=False):
        mine = [row for row in rows if row.scene == scene]
        for family in families:
            chosen = [row for row in mine if row.method.split(" ")[0] == family]
            marker, colour_ = styles[family]
            axis.plot([max(r.max, floor) for r in chosen], [r.seconds_per_megapixel for r in chosen], marker=marker,
                      color=colour_, lw=1, ms=4, label=family)
            for row in chosen:
                setting = row.method.partition(" ")[2].partition("=")[2]
                if setting:
                    axis.annotate(setting, (max(row.max, floor), row.seconds_per_megapixel), fontsize=6, color=colour_,
                                  xytext=(2, 2), textcoords="offset points")
        front = pareto_front(mine)
        axis.step([max(r.max, floor) for r in front], [r.seconds_per_megapixel for r in front], where="post", color="black",
                  lw=0.8, ls="--", label="Pareto front")
        picked: dict[str, list[float]] = {}
        for tolerance in TOLERANCES:
            axis.axvline(tolerance, color="grey", lw=0.6, ls=":")
            picked.setdefault(picks.get(scene, {}).get(tolerance, ""), []).append(tolerance)
        for label, tolerances in picked.items():
            pick = next((row for row in mine if row.method == label), None)
            if pick is not None:
                axis.scatter([max(pick.max, floor)], [pick.seconds_per_megapixel], s=140, facecolors="none",
                             edgecolors="red", lw=1.2, zorder=5)
                axis.annotate("auto ≤ " + ", ".join(f"{t:g}" for t in tolerances), (max(pick.max, floor),
                              pick.seconds_per_megapixel), fontsize=6, color="red", xytext=(4, -9), textcoords="offset points")
        axis.set_xscale("log")
        axis.set_yscale("log")
        axis.set_title(scene, fontsize=9)
        axis.set_xlabel("largest ΔE2000 (exact at 1e-6)", fontsize=7)
        axis.set_ylabel("warm s per megapixel", fontsize=7)
        axis.tick_params(labelsize=6)
    spare = list(axes.flat)[len(scenes):]
    for axis in spare:
        axis.set_axis_off()
    handles, labels = axes.flat[0].get_legend_handles_labels()
    (spare[0] if spare else axes.flat[0]).legend(handles, labels, fontsize=8, loc="center")
    figure.suptitle("spectral_phong: speed against colour error per scene; red rings: auto's pick at ΔE2000 0.1, 1, 5")
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)




def path_convergence(outdir: Path, quick: bool = False, chart_link: str = "path_convergence.png") -> list[str]:
    """The Cornell box path-traced at rising paths per pixel by each method charted: warm time against the
    mean ΔE2000 to a converged reference render (another seed), charted into ``outdir``; returns the report's lines."""
    size, counts, converged_paths = (24, (1, 4, 16), 256) if quick else (128, (1, 4, 16, 64, 256), 4096)
    base = load_scene(builtin_scene_path("cornell"), [f"render.width={size}", f"render.height={size}"])
    white = base.white_xyz()

    def with_settings(method: str, paths: int, seed: int, **settings: float) -> Scene:
        return replace(base, render=replace(base.render, method=method, samples_per_pixel=paths, seed=seed, **settings))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    converged = render(with_settings("reference", converged_paths, 1 << 20), spectral=False)
    floor = float(np.mean(delta_e_2000(converged.xyz, converged.xyz + converged.standard_error, white)))
    rows = []
    for method, settings in charted("path convergence"):  # reference's 471 λ a path, quadrature's nodes, hero's 4 λ, rgb
        render(with_settings(method, 1, 0, **settings), spectral=False)  # compile or load the kernel first
        for paths in counts:
            tick = time.perf_counter()
            result = render(with_settings(method, paths, 1, **settings), spectral=False)
            seconds = time.perf_counter() - tick
            rows.append((setting_label(method, settings), paths, seconds,
                         float(np.mean(delta_e_2000(result.xyz, converged.xyz, white)))))
    figure, axes = plt.subplots(figsize=(6.4, 4.4), dpi=100)
    for label in dict.fromkeys(row[0] for row in rows):
        own = [row for row in rows if row[0] == label]
        axes.loglog([r[2] for r in own], [r[3] for r in own], "o-", label=label)
        for r in own:
            axes.annotate(str(r[1]), (r[2], r[3]), textcoords="offset points", xytext=(3, 3), fontsize=7)
    axes.axhline(floor, color="grey", linestyle=":", label="the converged render's own noise")
    axes.set_xlabel("warm render time, s")
    axes.set_ylabel("mean ΔE2000 against the converged render")
    axes.set_title(f"Cornell box {size}², path mode (labels: paths per pixel)")
    axes.legend(fontsize=8)
    figure.tight_layout()
    outdir.mkdir(parents=True, exist_ok=True)
    figure.savefig(outdir / chart_link)
    plt.close(figure)
    return ["## Path tracing: convergence", "",
            f"The Cornell box at {size}², path-traced by each method at {', '.join(map(str, counts))} paths per pixel: "
            f"warm time (one render after the method's first) against the mean ΔE2000 to a reference render of "
            f"{converged_paths} paths per pixel with another seed, whose own noise (one standard error, as ΔE2000, "
            f"mean {floor:.2g}) is the floor.", "", f"![convergence chart]({chart_link})", "",
            "| method | paths per pixel | seconds | mean ΔE2000 |", "| --- | ---: | ---: | ---: |",
            *[f"| {label} | {paths} | {seconds:.3f} | {error:.3g} |" for label, paths, seconds, error in rows], ""]


def run_benchmark(outdir: Path, quick: bool = False, progress: bool = True) -> Path:
    """Run everything and write ``benchmark.md`` and ``benchmark_pareto.png`` into ``outdir``."""
    size, repeats = (48, 3) if quick else (256, 5)
    scenes = benchmark_scenes(size)
    rows = _method_rows(scenes, 3 * repeats, progress)
    peers = _peers(size, repeats)
    targets = [] if quick else _targets(repeats) + _mesh_targets(repeats) + glass_targets(max(1, repeats // 2))
    cold, warm = (float("nan"), float("nan")) if quick else _cold_cli_seconds()
    outdir.mkdir(parents=True, exist_ok=True)
    chart = outdir / "benchmark_pareto.png"
    picks = auto_picks(scenes)
    _pareto_chart(rows, picks, chart)
    lines = [
        "# Speed against accuracy",
        "",
        f"Generated by `spectral-phong bench{' --quick' if quick else ''}` at commit {commit()}. "
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, kernel threads {workers()}; "
        f"Python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}, "
        f"colour-science {colour.__version__}.",
        "",
        f"Images {size} px wide; warm time is the median of {3 * repeats} rounds after a warm-up, each round "
        "running every setting of a scene once in turn, to XYZ "
        "(geometry + illumination, no file output). ΔE2000 is over the pixels the reference covers, "
        "in CIELAB of the scene white.",
        "",
        f"![Pareto chart]({chart.name})",
        "",
        "At each tolerance, the fastest setting measured whose largest ΔE2000 is within it, and auto's pick "
        "(from its cost model and its probe's error bounds) with its time over the fastest's:",
        "",
        "| scene | " + " | ".join(f"fastest ≤ {t:g} | auto ≤ {t:g}" for t in TOLERANCES) + " |",
        "| --- | " + " | ".join("--- | ---" for _ in TOLERANCES) + " |",
        *[f"| {name} | " + " | ".join(_fastest_and_pick(rows, name, t, picks[name][t]) for t in TOLERANCES) + " |"
          for name in scenes],
        "",
        "| scene | method | s / MP | ΔE mean | ΔE p95 | ΔE max |",
        "| --- | --- | ---: | ---: | ---: | ---: |",
        *[f"| {r.scene} | {r.method} | {r.seconds_per_megapixel:.3f} | {r.mean:.3g} | {r.p95:.3g} | {r.max:.3g} |" for r in rows],
        "",
        "## Side by side, same run",
        "",
        "| measurement | seconds | note |",
        "| --- | ---: | --- |",
        *[f"| {name} | {seconds:.4f} | {note} |" for name, seconds, note in peers + targets],
    ]
    if not quick:
        lines += [f"| CLI render of the default scene, empty numba cache (JIT included) | {cold:.2f} | target ≤ 15 s |",
                  f"| the same, numba cache warm | {warm:.2f} | target ≤ 1.5 s |", "",
                  *_ratio_lines(repeats)]
    lines += ["", *path_convergence(outdir, quick)]
    report = outdir / "benchmark.md"
    report.write_text("\n".join(lines) + "\n")
    return report
