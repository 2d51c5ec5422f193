"""View-orientation and viewer-distance invariance of Lambertian radiance.

The lecture's two compensating effects: a slanted patch sends less light per unit
area towards the viewer (cos) but more area fills each pixel (1/cos); a farther
patch sends less light per area (1/d²) but more area fills each pixel (d²). The
renderer evaluates radiance per ray, so both must hold to float rounding.
"""

import numpy as np

from ._common import (
    CheckResult,
    Renderer,
    cli,
    directional,
    plane_scene,
    reference_renderer,
    relative_error,
    timed_check,
    unit,
    view_camera,
)

# N·L and the CMF sums do not depend on the view; only the rounding of the ray's
# hit point does, through N (exact for a plane): float64 rounding.
TOLERANCE = 1e-12
REASON = "radiance per ray does not depend on the view: float64 rounding"


def _patch(renderer: Renderer, camera: dict) -> np.ndarray:
    scene = plane_scene(
        [directional(35.0, 20.0, "illuminant:A")], camera, material={"diffuse": "colorchecker:orange", "k_a": 0.0, "k_d": 0.7}
    )
    return renderer(scene).reshape(-1, 3)


def run_orientation(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    views = [(0, 0), (60, 90)] if quick else [(0, 0), (20, 0), (45, 120), (70, 200), (85, 300)]

    def measure() -> tuple[float, str]:
        facing = _patch(renderer, view_camera(unit(0, 0)))[0]
        worst = max(
            relative_error(_patch(renderer, view_camera(unit(t, p), orthographic=o)), facing) for t, p in views for o in (True, False)
        )
        return worst, f"{len(views)} view directions × orthographic and perspective"

    return timed_check("view_orientation_invariance", TOLERANCE, REASON, measure)


def run_distance(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    distances = [2.0, 200.0] if quick else [1.5, 5.0, 20.0, 100.0, 1000.0]

    def measure() -> tuple[float, str]:
        near = _patch(renderer, view_camera(unit(30, 45), 1.0, orthographic=False))[0]
        worst = max(relative_error(_patch(renderer, view_camera(unit(30, 45), d, orthographic=False)), near) for d in distances)
        return worst, "perspective camera at distances " + ", ".join(f"{d:g}" for d in distances)

    return timed_check("viewer_distance_invariance", TOLERANCE, REASON, measure)


if __name__ == "__main__":
    cli(run_orientation, run_distance)
