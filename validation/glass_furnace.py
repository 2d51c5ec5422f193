"""Glass furnace: lossless dielectric spheres, dispersive or not, inside a uniform background of
radiance B are invisible, and so are perfect mirror spheres: every pixel equals B to within the
render's stated truncation bound (the branches that min_weight and max_depth did not trace), for
reference and, where every path weight is a scalar, for factorized; one sphere and two, seen from
outside and, for glass, from inside one of them, and at max_depth 8 (a large bound, still
tight). At the default min_weight and max_depth the error itself stays below 1e-3 of B (the
defaults check).

The camera inside sits nearer a sphere's centre than R/n: in a sphere a ray keeps its angle of
incidence, so from further out the rays that pass the centre beyond R/n are totally reflected
for ever and see no background; inside a closed mirror no ray does."""

import itertools
from collections.abc import Iterator
from dataclasses import replace
from functools import cache

import numpy as np

import spectral_phong as sp
from spectral_phong.methods import scalar_path_weights

from ._common import CheckResult, Renderer, cli, reference_renderer, rendered_with_bound, timed_check

NAME = "glass_furnace"
TOLERANCE = 1e-12
REASON = "every branch traced sees B and weighs F + (1 − F) = 1 in all: float64 rounding beyond the truncation bound"
DEFAULTS_NAME = "glass_furnace_defaults"
DEFAULTS_TOLERANCE = 1e-3
DEFAULTS_REASON = ("what the defaults promise (docs/equation.md): a weak branch traced to its next surface leaves "
                   "out less than 1e-3 of B, even among thousands of internal reflections")
SPHERES = {
    "BK7 (dispersive)": {"k_t": 1.0, "ior": "glass:BK7"},
    "n = 1.5": {"k_t": 1.0, "ior": 1.5},
    "n = 1.9": {"k_t": 1.0, "ior": 1.9},
    "mirror k_r = 1": {"k_r": 1.0},
}
Layout = list[tuple[tuple[float, float, float], float]]
# name → (the spheres' centres and radii, a camera inside one of them within R/1.9 of its centre)
LAYOUTS: dict[str, tuple[Layout, dict[str, object]]] = {
    "one sphere": ([((0.0, 0.0, 0.0), 1.0)], {"position": [0.1, 0.05, 0.2], "look_at": [1, 0.3, 0], "fov": 90}),
    "two spheres": ([((-0.55, 0.0, 0.0), 0.5), ((0.55, 0.1, 0.0), 0.5)],
                    {"position": [0.6, 0.12, 0.1], "look_at": [-1, 0, 0], "fov": 90}),
}
OUTSIDE = {"position": [0, 0, 3.2], "look_at": [0, 0, 0], "fov": 45}


def furnace(sphere: dict[str, object], size: int, camera: dict[str, object] | None = None,
            layout: Layout = LAYOUTS["one sphere"][0]) -> sp.Scene:
    """Spheres of ``sphere``'s material (no direct terms) in a D65 background of Y = 1, at the default recursion limits."""
    return sp.Scene.from_dict({
        "render": {"width": size, "height": size, "spectral_step": 0, "white": "illuminant:D65"},
        "camera": camera or OUTSIDE,
        "background": {"spectrum": "illuminant:D65", "intensity": 1.0},
        "materials": [{"name": "ball", "k_a": 0.0, "k_d": 0.0, "k_s": 0.0} | sphere],
        "objects": [{"type": "sphere", "center": list(center), "radius": radius, "material": "ball"}
                    for center, radius in layout],
    }, source="validation")


def furnace_cases(size: int) -> Iterator[tuple[str, sp.Scene]]:
    """Every material, layout and camera of the check, labelled; a mirror only from outside (see above)."""
    for (label, sphere), (layout_name, (layout, inside)) in itertools.product(SPHERES.items(), LAYOUTS.items()):
        cameras = {"outside": OUTSIDE, "inside": inside} if "k_t" in sphere else {"outside": OUTSIDE}
        for camera_name, camera in cameras.items():
            yield f"{label}, {layout_name}, {camera_name}", furnace(sphere, size, camera, layout)


def limited_cases(size: int) -> Iterator[tuple[str, sp.Scene]]:
    """Dielectric spheres at max_depth 8 and min_weight 0, where the bound is large: the bound must still be tight."""
    for label, sphere in SPHERES.items():
        if "k_t" in sphere:
            scene = furnace(sphere, size)
            yield f"{label}, one sphere, outside, max_depth 8", replace(
                scene, render=replace(scene.render, max_depth=8, min_weight=0.0))


def furnace_radiance() -> np.ndarray:
    """B's XYZ: the D65 background of Y = 1."""
    d65 = sp.spectrum("illuminant:D65").on_grid()
    return sp.spectral_to_xyz(d65, sp.REFERENCE_GRID.wavelengths, white=d65)


@cache
def _errors(quick: bool, renderer: Renderer, limited: bool) -> tuple[list[tuple[str, float, float]], int]:
    """(case, max |ΔXYZ| from B, stated bound) of every furnace case (``limited``: of the limited ones), at ``renderer``
    and, where it claims exactness, factorized; and the image size. Both checks read the default cases: one set of
    renders."""
    size, background, cases = (16 if quick else 48), furnace_radiance(), []
    for case, scene in (limited_cases if limited else furnace_cases)(size):
        xyz, bound = rendered_with_bound(scene, renderer)
        cases.append((case, float(np.max(np.abs(xyz - background))), bound))
        if not scalar_path_weights(scene):
            # factorized claims exactness here too: every path weight is a scalar.
            result = sp.render(scene, "factorized", spectral=False)
            cases.append((f"{case}, factorized", float(np.max(np.abs(result.xyz - background))), result.truncation_bound))
    return cases, size


def run(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    def measure() -> tuple[float, str]:
        (defaults, size), (limited, _) = _errors(quick, renderer, False), _errors(quick, renderer, True)
        cases = defaults + limited
        excess = max(error - bound for _, error, bound in cases)
        worst = max(cases, key=lambda case: case[1] - case[2])
        widest = max(cases, key=lambda case: case[2])
        return max(excess, 0.0), (f"{size}² pixels, {len(defaults)} cases at the default limits and {len(limited)} at "
                                  f"max_depth 8; nearest its bound: {worst[0]}: |ΔXYZ| ≤ {worst[1]:.2e}, bound "
                                  f"{worst[2]:.2e}; largest bound: {widest[0]}: |ΔXYZ| ≤ {widest[1]:.2e}, bound "
                                  f"{widest[2]:.2e}")

    return timed_check(NAME, TOLERANCE, REASON, measure)


def run_defaults(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    def measure() -> tuple[float, str]:
        cases, size = _errors(quick, renderer, False)
        worst = max(cases, key=lambda case: case[1])
        return worst[1], (f"{size}² pixels, {len(cases)} cases; largest: {worst[0]}: |ΔXYZ| ≤ {worst[1]:.2e} "
                          f"(bound {worst[2]:.2e}), B's Y = 1; the renders of {NAME}, timed there")

    return timed_check(DEFAULTS_NAME, DEFAULTS_TOLERANCE, DEFAULTS_REASON, measure)


if __name__ == "__main__":
    cli(run, run_defaults)
