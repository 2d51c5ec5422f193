"""Ambient as a limit: a Lambertian patch under N directional lights spread over the
hemisphere, each of intensity I_a ΔΩ_j / π, converges to the ambient term k_d I_a O_d.

(The lecture: ambient light is Lambertian reflection integrated over infinitely
many point sources.) The lights sit at the midpoints of an n × 2n grid in (θ, φ),
so the error is the midpoint rule's, O(N⁻¹) in the number of lights N = 2n².
"""

import numpy as np

from ._common import CheckResult, Renderer, cli, directional, plane_scene, reference_renderer, timed_check

NAME = "ambient_limit"
REASON = "midpoint rule on the hemisphere: O(1/N); tolerance at the largest N, order in (-1.5, -0.7)"


def patch_under_lights(renderer: Renderer, n_theta: int) -> float:
    d_theta, d_phi = 90.0 / n_theta, 360.0 / (2 * n_theta)
    lights = []
    for i in range(n_theta):
        theta = (i + 0.5) * d_theta
        solid_angle = np.sin(np.radians(theta)) * np.radians(d_theta) * np.radians(d_phi)
        for j in range(2 * n_theta):
            lights.append(directional(theta, (j + 0.5) * d_phi, "illuminant:D65", solid_angle / np.pi) | {"shadows": False})
    scene = plane_scene(lights, {"type": "orthographic", "position": [0, 0, 5], "height": 0.2},
                        material={"k_a": 0.0, "k_d": 0.8}, size=2)
    return float(renderer(scene)[..., 1].mean())


def run(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    grids = (2, 4, 8) if quick else (2, 4, 8, 16, 32)
    ambient_scene = plane_scene([], {"type": "orthographic", "position": [0, 0, 5], "height": 0.2},
                                material={"k_a": 0.8, "k_d": 0.8}, ambient=1.0, size=2)
    tolerance = 2e-2 if quick else 2e-3

    def measure() -> tuple[float, str]:
        ambient = float(renderer(ambient_scene)[..., 1].mean())
        counts = np.array([2 * n * n for n in grids], dtype=float)
        errors = np.array([abs(patch_under_lights(renderer, n) / ambient - 1.0) for n in grids])
        order = float(np.polyfit(np.log(counts), np.log(errors), 1)[0])
        detail = ", ".join(f"N={int(c)}: {e:.2e}" for c, e in zip(counts, errors, strict=True)) + f"; observed order {order:.2f}"
        in_rate = -1.5 < order < -0.7
        return (float(errors[-1]) if in_rate else float("inf")), detail

    return timed_check(NAME, tolerance, REASON, measure)


if __name__ == "__main__":
    cli(run)
