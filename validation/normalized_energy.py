"""Energy conservation and reciprocity of the normalised (modified) Phong model.

Directional albedo ρ(θ_i) = (1/π) ∫ f cos θ_o dω_o, with f = I_o / (I_p N·L) read
from renders of a patch seen along a midpoint grid of the hemisphere, must not
exceed k_d + k_s; and f(l, v) = f(v, l).
"""

import numpy as np

from ._common import CheckResult, Renderer, cli, directional, plane_scene, reference_renderer, timed_check, unit, view_camera

NAME = "normalized_energy_reciprocity"
# Midpoint rule on the view hemisphere (24 × 48 cells quick, 48 × 96 full): the n = 20
# lobe spans several cells; measured quadrature error ≤ 3e-3 relative, the check allows
# 1e-2 over k_d + k_s (the normalised model meets k_d + k_s exactly at normal incidence). Reciprocity is exact
# up to float64 rounding (< 1e-12).
REASON = "albedo ≤ (k_d + k_s)(1 + midpoint-rule error); reciprocity to float rounding"


def _brdf(renderer: Renderer, to_light: np.ndarray, to_viewer: np.ndarray) -> float:
    theta = float(np.degrees(np.arccos(to_light[2])))
    phi = float(np.degrees(np.arctan2(to_light[1], to_light[0])))
    scene = plane_scene(
        [directional(theta, phi, "illuminant:D65")],
        view_camera(to_viewer),
        material={"k_a": 0.0, "k_d": 0.3, "k_s": 0.7, "n": 20, "model": "normalized"},
        size=1,
    )
    return float(renderer(scene)[0, 0, 1]) / to_light[2]


def run(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    n_theta = 24 if quick else 48
    incidences = [0.0, 60.0] if quick else [0.0, 30.0, 60.0, 80.0]
    tolerance = 1e-2

    def measure() -> tuple[float, str]:
        thetas = (np.arange(n_theta) + 0.5) * 90.0 / n_theta
        phis = (np.arange(2 * n_theta) + 0.5) * 360.0 / (2 * n_theta)
        d_omega = np.radians(90.0 / n_theta) * np.radians(360.0 / (2 * n_theta))
        excess = []
        for incidence in incidences:
            to_light = unit(incidence, 0.0)
            albedo = (
                sum(
                    _brdf(renderer, to_light, unit(t, p)) * np.cos(np.radians(t)) * np.sin(np.radians(t)) * d_omega
                    for t in thetas
                    for p in phis
                )
                / np.pi
            )
            excess.append(albedo / 1.0 - 1.0)
        rng = np.random.default_rng(5)
        pairs = [(unit(*rng.uniform([5, 0], [80, 360])), unit(*rng.uniform([5, 0], [80, 360]))) for _ in range(4 if quick else 12)]
        asymmetry = max(abs(_brdf(renderer, l, v) - _brdf(renderer, v, l)) / max(_brdf(renderer, l, v), 1e-300) for l, v in pairs)
        detail = (
            ", ".join(f"ρ({i:g}°) − 1 = {e:+.2e}" for i, e in zip(incidences, excess, strict=True)) + f"; reciprocity gap {asymmetry:.1e}"
        )
        return max(max(excess), 0.0) + (0.0 if asymmetry < 1e-10 else float("inf")), detail

    return timed_check(NAME, tolerance, REASON, measure)


if __name__ == "__main__":
    cli(run)
