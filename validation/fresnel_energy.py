"""Fresnel energy and Beer–Lambert: at a lossless interface the renderer's reflectance R and the
transmittance T of the Fresnel amplitude coefficients sum to 1 per λ, entering and leaving; R = 1
beyond the critical angle (total internal reflection) and R < 1 before it; and a render through an
absorbing sphere of n = 1 against a background B shows B e^(−σ_λ d) per pixel, d its chord."""

import numpy as np

import spectral_phong as sp
from spectral_phong._kernels.transport import dielectric_fresnel
from spectral_phong.fresnel import refractive_index

from ._common import CheckResult, Renderer, cli, reference_renderer, timed_check

NAME = "fresnel_energy"
TOLERANCE = 1e-12
REASON = "closed forms evaluated in float64: rounding"
SIGMA = {"wavelengths": [360, 450, 550, 650, 830], "values": [2.0, 0.2, 1.5, 0.4, 0.1]}  # per scene unit


def transmittance(cos_i: float, n1: float, n2: float) -> float:
    """T = (n₂ cos θ_t)/(n₁ cos θ_i) · ½(t_s² + t_p²), t_s = 2n₁cos θ_i/(n₁cos θ_i + n₂cos θ_t),
    t_p = 2n₁cos θ_i/(n₂cos θ_i + n₁cos θ_t) [Hecht2017] §4.6.2 (0 beyond the critical angle)."""
    sin_t = n1 / n2 * np.sqrt(1.0 - cos_i * cos_i)
    if sin_t >= 1.0:
        return 0.0
    cos_t = np.sqrt(1.0 - sin_t * sin_t)
    t_s = 2.0 * n1 * cos_i / (n1 * cos_i + n2 * cos_t)
    t_p = 2.0 * n1 * cos_i / (n2 * cos_i + n1 * cos_t)
    return float(n2 * cos_t / (n1 * cos_i) * 0.5 * (t_s * t_s + t_p * t_p))


def slab_error(size: int, renderer: Renderer) -> tuple[float, int]:
    """Largest relative XYZ error of an orthographic render through an absorbing n = 1 sphere (radius 1)."""
    scene = sp.Scene.from_dict({
        "render": {"width": size, "height": size, "spectral_step": 0, "white": "illuminant:D65", "max_depth": 2},
        "camera": {"type": "orthographic", "position": [0, 0, 4], "look_at": [0, 0, 0], "height": 2.0},
        "background": {"spectrum": "illuminant:D65", "intensity": 1.0},
        "materials": [{"name": "filter", "k_a": 0.0, "k_d": 0.0, "k_s": 0.0, "k_t": 1.0, "ior": 1.0, "absorption": SIGMA}],
        "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "filter"}],
    }, source="validation")
    xyz = renderer(scene).reshape(-1, 3)
    centres = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    x, y = np.meshgrid(centres, -centres)
    chords = 2.0 * np.sqrt(np.clip(1.0 - x**2 - y**2, 0.0, None)).ravel()
    grid = sp.REFERENCE_GRID.wavelengths
    d65 = sp.spectrum("illuminant:D65").on_grid()
    sigma = np.interp(grid, SIGMA["wavelengths"], SIGMA["values"])
    expected = np.array([sp.spectral_to_xyz(d65 * np.exp(-sigma * d), grid, white=d65) for d in chords])
    return float(np.max(np.abs(xyz - expected)) / np.max(expected)), int(np.count_nonzero(chords))


def run(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    def measure() -> tuple[float, str]:
        cosines = np.linspace(0.0, 1.0, 41 if quick else 401)
        indices = refractive_index("glass:BK7").n[:: 50 if quick else 5]
        energy, tir = 0.0, 0.0
        for n in indices:
            critical = np.sqrt(1.0 - 1.0 / n**2)  # cos θ_c of glass → air
            for cos_i in cosines:
                for n1, n2 in ((1.0, n), (n, 1.0)):
                    reflected, _ = dielectric_fresnel(cos_i, n1 / n2)
                    if cos_i > 0.0:
                        energy = max(energy, abs(reflected + transmittance(cos_i, n1, n2) - 1.0))
                    if n1 > n2 and cos_i < critical:
                        tir = max(tir, abs(reflected - 1.0))
                    elif cos_i > 0.0 and not reflected < 1.0:
                        tir = max(tir, 1.0)
        beer, pixels = slab_error(12 if quick else 40, renderer)
        return max(energy, tir, beer), (f"{len(indices)} BK7 indices × {len(cosines)} angles both ways: |R + T − 1| ≤ {energy:.1e}, "
                                        f"TIR |R − 1| ≤ {tir:.1e}; Beer–Lambert over {pixels} pixels ≤ {beer:.1e}")

    return timed_check(NAME, TOLERANCE, REASON, measure)


if __name__ == "__main__":
    cli(run)
