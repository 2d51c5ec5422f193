"""Lambertian energy: reflected flux integrated over the view hemisphere = k_d × incident flux.

Convention (the classic form absorbs π into I_p): a point light rendered as
I = k_d I_p cos θ_i is radiance, so the irradiance it stands for is E = π I_p cos θ_i
and a Lambertian surface of albedo k_d must return exitance M = ∫ L cos θ_o dω = k_d E.
M is integrated from renders seen along Gauss–Legendre directions in cos θ_o × uniform φ.
"""

import numpy as np

from ._common import CheckResult, Renderer, cli, directional, plane_scene, reference_renderer, timed_check, unit, view_camera

NAME = "lambertian_energy"
# Gauss–Legendre in cos θ_o is exact for the constant Lambertian radiance (degree 1 in cos θ_o):
# what remains is float64 rounding of a few hundred renders' sums.
TOLERANCE = 1e-9
REASON = "Gauss–Legendre is exact for cos θ_o × constant radiance; float64 rounding"


def exitance(renderer: Renderer, theta_deg: float, k_d: float, nodes: int) -> float:
    """∫ L(ω_o) cos θ_o dω_o over the hemisphere from ``nodes`` × 2·``nodes`` renders."""
    mu, weights = np.polynomial.legendre.leggauss(nodes)
    cosines, cos_weights = 0.5 * (mu + 1.0), 0.5 * weights  # on [0, 1]
    phis = (np.arange(2 * nodes) + 0.5) * 360.0 / (2 * nodes)
    total = 0.0
    for cosine, weight in zip(cosines, cos_weights, strict=True):
        for phi in phis:
            view = unit(np.degrees(np.arccos(cosine)), phi)
            scene = plane_scene([directional(theta_deg, spectrum="illuminant:D65")], view_camera(view),
                                material={"k_d": k_d, "k_a": 0.0}, size=2)
            radiance = float(renderer(scene)[..., 1].mean())  # Y: the light's Y is 1
            total += radiance * cosine * weight * (2 * np.pi / phis.size)
    return total


def run(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    cases = [(0.0, 1.0), (45.0, 0.6)] if quick else [(0.0, 1.0), (30.0, 0.8), (60.0, 0.5), (80.0, 0.25)]
    nodes = 3 if quick else 6

    def measure() -> tuple[float, str]:
        errors = []
        for theta, k_d in cases:
            incident = np.pi * np.cos(np.radians(theta))  # E = π I_p cos θ_i, with Y(I_p) = 1
            errors.append(abs(exitance(renderer, theta, k_d, nodes) / (k_d * incident) - 1.0))
        detail = ", ".join(f"θ={t:g}° k_d={k:g}: {e:.1e}" for (t, k), e in zip(cases, errors, strict=True))
        return max(errors), "relative error of M / (k_d E): " + detail

    return timed_check(NAME, TOLERANCE, REASON, measure)


if __name__ == "__main__":
    cli(run)
