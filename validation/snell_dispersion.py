"""Snell and dispersion: a ray through a BK7 prism at its minimum-deviation incidence, wavelength by
wavelength, is deviated by the closed form δ(λ) = 2 asin(n(λ) sin(A/2)) − A, n from SCHOTT's
published Sellmeier coefficients [SCHOTT N-BK7 data sheet]; traced by the renderer's own refraction."""

from dataclasses import replace

import numpy as np

import spectral_phong as sp
from spectral_phong.geometry import Mesh
from spectral_phong.methods import follow_refraction

from ._common import CheckResult, Renderer, cli, reference_renderer, timed_check

NAME = "snell_dispersion"
TOLERANCE = 1e-9
REASON = "two refractions of a float64 ray at float64 faces: rounding, far below the 1e-9 rad asked"
APEX_DEG = 60.0
SCHOTT_BK7 = ((1.03961212, 0.231792344, 1.01046945), (0.00600069867, 0.0200179144, 103.560653))  # B_i; C_i in µm²


def bk7_index(wavelengths_nm: np.ndarray) -> np.ndarray:
    """n² = 1 + Σ B_i λ² / (λ² − C_i), λ in µm."""
    square = (np.asarray(wavelengths_nm) / 1000.0) ** 2
    b, c = SCHOTT_BK7
    return np.sqrt(1.0 + sum(bi * square / (square - ci) for bi, ci in zip(b, c, strict=True)))


def prism() -> Mesh:
    """A closed right prism (apex angle 60°) on a unit equilateral triangle in the x–z plane, apex towards −x,
    float64 throughout, its triangles wound outwards."""
    angles = np.radians([180.0, 300.0, 60.0])
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=1) / np.sqrt(3.0)
    vertices = np.array([(x, y, z) for y in (0.0, 1.0) for x, z in ring])
    sides = [t for i in range(3) for j in [(i + 1) % 3] for t in ((i, j, i + 3), (j, j + 3, i + 3))]
    triangles = np.array([(0, 1, 2), (3, 4, 5), *sides])
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), a - vertices.mean(axis=0)) < 0.0
    triangles[inward] = triangles[inward][:, ::-1]
    return Mesh(vertices, np.zeros_like(vertices), triangles, 0, "flat", "prism")


def _along(angle: float) -> np.ndarray:
    """The unit vector at ``angle`` (radians) from +x towards +z."""
    return np.array([np.cos(angle), 0.0, np.sin(angle)])


def run(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    def measure() -> tuple[float, str]:
        base = sp.Scene.from_dict({
            "render": {"white": "illuminant:D65"},
            "materials": [{"name": "BK7", "k_a": 0.0, "k_d": 0.0, "k_s": 0.0, "k_t": 1.0, "ior": "glass:BK7"}],
            "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "BK7"}],
        }, source="validation")
        scene = replace(base, objects=(prism(),))
        wavelengths = sp.REFERENCE_GRID.wavelengths
        samples = range(0, wavelengths.size, 10 if quick else 1)
        n = bk7_index(wavelengths)
        apex = np.radians(APEX_DEG)
        entry_centre = np.array([(-1.0 + 0.5) / (2.0 * np.sqrt(3.0)), 0.5, 0.25])  # middle of the face between apex and +z corner
        worst, spread = 0.0, []
        for s in samples:
            incidence = np.arcsin(n[s] * np.sin(apex / 2.0))
            # The entry face's inward normal points at −60°; the symmetric path inside runs along −z (−90°).
            direction = _along(np.radians(-60.0) - incidence)
            path = follow_refraction(scene, entry_centre - 2.0 * direction, direction, s)
            if len(path) != 2:
                return float("inf"), f"{wavelengths[s]:g} nm: the ray passed {len(path)} surfaces, not 2"
            out = path[1, 3:]
            deviation = np.arctan2(np.linalg.norm(np.cross(direction, out)), direction @ out)
            expected = 2.0 * incidence - apex
            worst = max(worst, abs(deviation - expected))
            spread.append(deviation)
        return worst, (f"{len(spread)} wavelengths 360–830 nm; deviation {np.degrees(max(spread)):.4f}° to "
                       f"{np.degrees(min(spread)):.4f}°, largest error {worst:.2e} rad")

    return timed_check(NAME, TOLERANCE, REASON, measure)


if __name__ == "__main__":
    cli(run)
