"""The recursion figures quoted in the docs, side by side in one run.

    python benchmarks/recursion_figures.py [--full]

- hero on the glass scene (48 px wide, 24 seeds, 4 samples): the image mean against reference in
  standard errors, and the variance over the prisms' columns with secondary wavelengths dropped
  where a dispersive refraction is taken (the renderer's policy) and at every dispersive hit
  (pbrt-v4's);
- grid and quadrature converging on a recursive scene without dispersion (tests/test_transport.py's);
- what auto picks on the glass scene and on the same scene with the prism's n constant;
- with ``--full``: grid at 2 nm's ΔE2000 on auto's 24×24 probe and on the 1333×749 image, and the warm
  times and errors of reference, adaptive and auto there, with the material of each one's worst pixel and its
  largest error through the dispersive prism, and adaptive's time with the prism's n constant and with
  render.min_weight 0.01, each of the faster ones the median of five renders (about four minutes).
"""

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import spectral_phong as sp  # noqa: E402
from spectral_phong.colorimetry import delta_e_2000  # noqa: E402
from spectral_phong.pipeline import auto_method  # noqa: E402
from spectral_phong.scene import builtin_scene_path, load_scene  # noqa: E402
from tests.test_transport import _hero_seeds, scalar_path_scene, scene_materials_hit  # noqa: E402

_REPEATS = 5  # timed renders of the faster methods at 1 MP: this machine's times swing by tens of percent


def glass(width: int, *changes: str) -> sp.Scene:
    return load_scene(builtin_scene_path("glass"), [f"render.width={width}", f"render.height={width * 9 // 16}",
                                                    "render.spectral_step=0", *changes])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--full", action="store_true", help="also the 1 MP figures (about four minutes)")
    args = parser.parse_args()

    scene = glass(48)
    reference = sp.render(scene, "reference").xyz
    columns = slice(None), slice(None), slice(scene.render.width // 5, scene.render.width * 9 // 20)
    for policy in ("refraction", "hit"):
        hero = _hero_seeds(scene, 24, policy)
        means = hero[..., 1].mean(axis=(1, 2))
        error = abs(means.mean() - reference[..., 1].mean()) / (means.std(ddof=1) / np.sqrt(len(means)))
        print(f"hero, drop at {policy}: image mean {error:.2f} standard errors from reference; "
              f"variance over the prisms' columns {hero[columns].var(axis=0).sum():.2f}")

    recursive = scalar_path_scene()
    truth = sp.render(recursive, "reference", spectral=False).xyz
    for method, changes in (("grid", {"step_nm": 20.0}), ("grid", {"step_nm": 2.0}), ("quadrature", {"samples": 4}),
                            ("quadrature", {"samples": 24})):
        xyz = sp.render(replace(recursive, render=replace(recursive.render, **changes)), method, spectral=False).xyz
        print(f"{method} {changes}: largest ΔE2000 {np.max(delta_e_2000(xyz, truth, recursive.white_xyz())):.3g} "
              f"on the mirrors-and-clear-glass scene")

    for label, changes in (("glass", ()), ("glass, the prism's n constant", ("materials.BK7.ior=1.52",))):
        print(f"{label}: {auto_method(glass(512, *changes), spectral=False)[2]}")

    if args.full:
        big = glass(1333)
        grid = replace(big, render=replace(big.render, step_nm=2.0))
        probe = replace(grid, render=replace(grid.render, width=24, height=24))
        probe_reference = replace(big, render=replace(big.render, width=24, height=24))
        on_probe = delta_e_2000(sp.render(probe, "grid").xyz, sp.render(probe_reference, "reference").xyz, big.white_xyz())
        timed = {}
        for name, method, each, repeats in (("reference", "reference", big, 1), ("grid 2 nm", "grid", grid, 1),
                                            ("adaptive", "adaptive", big, _REPEATS), ("auto", None, big, _REPEATS)):
            timed[name] = warm(each, method, repeats)
        full = delta_e_2000(timed["grid 2 nm"][0].xyz, timed["reference"][0].xyz, big.white_xyz())
        print(f"grid 2 nm: largest ΔE2000 {on_probe.max():.3g} on the 24×24 probe, {full.max():.3g} at 1333×749")
        hit = scene_materials_hit(big)
        names = [m.name for m in big.materials] + ["background"]
        for name, (result, seconds) in timed.items():
            errors = delta_e_2000(result.xyz, timed["reference"][0].xyz, big.white_xyz())
            worst = np.unravel_index(errors.argmax(), errors.shape)
            print(f"{name} at 1333×749: {spread(seconds)} warm ({result.method}; choosing {result.seconds['auto']:.2f} s); "
                  f"largest ΔE2000 {errors.max():.3g} (on '{names[hit[worst]]}'), through the BK7 prism "
                  f"{errors[hit == 0].max():.3g}; {result.reason.split(';')[0]}")
        # Where auto's adaptive spends its time: the same render without dispersion, and with a coarser recursion.
        for label, change in (("the prism's n constant", "materials.BK7.ior=1.52"), ("min_weight 0.01", "render.min_weight=0.01")):
            variant = glass(1333, "render.step=5", "render.dispersion_step=32", change)
            print(f"adaptive (5 nm, 32 nm) at 1333×749, {label}: {spread(warm(variant, 'adaptive', _REPEATS)[1])} warm")


def warm(scene: sp.Scene, method: str | None, repeats: int) -> tuple[sp.RenderResult, list[float]]:
    """The last of ``repeats`` timed renders after one untimed (compilation, caches), and each one's seconds."""
    sp.render(scene, method, spectral=False)
    seconds = []
    for _ in range(repeats):
        started = time.perf_counter()
        result = sp.render(scene, method, spectral=False)
        seconds.append(time.perf_counter() - started)
    return result, seconds


def spread(seconds: list[float]) -> str:
    if len(seconds) == 1:
        return f"{seconds[0]:.1f} s"
    return f"{np.median(seconds):.2f} s (median of {len(seconds)}, {min(seconds):.2f}–{max(seconds):.2f})"

if __name__ == "__main__":
    main()
