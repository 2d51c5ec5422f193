"""Rigid-motion invariance: rotating and translating camera, lights and objects together
leaves the image unchanged."""

import numpy as np
from scipy.spatial.transform import Rotation

import spectral_phong as sp

from ._common import CheckResult, Renderer, cli, reference_renderer, timed_check

NAME = "rigid_motion_invariance"
# Ray–sphere roots and normals are recomputed in the moved frame: rounding of O(10)
# coordinates through a square root, ≈ 1e-14 relative, amplified by the specular
# exponent n = 25 near the highlight; measured ≲ 1e-10.
TOLERANCE = 1e-8
REASON = "geometry rounding in the moved frame, amplified by (R·V)^25"


def _scene(transform, size: int) -> sp.Scene:  # type: ignore[no-untyped-def]
    point, direction = transform
    return sp.Scene.from_dict(
        {
            "render": {"width": size, "height": size, "spectral_step": 0, "white": "illuminant:D65"},
            "camera": {"position": point([0, 2, 6]), "look_at": point([0, 0.4, 0]), "up": direction([0, 1, 0]), "fov": 45},
            "ambient": {"intensity": 0.1},
            "lights": [
                {
                    "type": "point",
                    "position": point([3, 4, 3]),
                    "spectrum": "illuminant:A",
                    "attenuation": "inverse_square",
                    "intensity": 20.0,
                },
                {"type": "directional", "direction": direction([-1, 1.5, 0.5]), "spectrum": "illuminant:D65", "intensity": 0.5},
            ],
            "materials": [
                {"name": "ball", "diffuse": "colorchecker:red", "k_d": 0.6, "k_s": 0.4, "n": 25},
                {"name": "floor", "diffuse": "colorchecker:neutral 8", "k_d": 0.9, "k_s": 0.0},
            ],
            "objects": [
                {"type": "sphere", "center": point([0, 0.8, 0]), "radius": 0.8, "material": "ball"},
                {"type": "sphere", "center": point([1.3, 0.3, 0.6]), "radius": 0.3, "material": "ball"},
                {"type": "plane", "point": point([0, 0, 0]), "normal": direction([0, 1, 0]), "material": "floor"},
            ],
        },
        source="validation",
    )


def _motion(rotation: Rotation, translation: np.ndarray):  # type: ignore[no-untyped-def]
    return (lambda p: list(rotation.apply(p) + translation)), (lambda d: list(rotation.apply(d)))


def run(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    size = 24 if quick else 64
    motions = [(Rotation.from_euler("xyz", [30, -50, 10], degrees=True), np.array([5.0, -2.0, 3.0]))]
    if not quick:
        motions += [
            (Rotation.from_euler("zyx", [170, 80, -35], degrees=True), np.array([-40.0, 12.0, 7.0])),
            (Rotation.identity(), np.array([1000.0, 0.0, 0.0])),
        ]

    def measure() -> tuple[float, str]:
        still = renderer(_scene(_motion(Rotation.identity(), np.zeros(3)), size))
        worst = 0.0
        for rotation, translation in motions:
            moved = renderer(_scene(_motion(rotation, translation), size))
            worst = max(worst, float(np.max(np.abs(moved - still)) / np.max(still)))
        return worst, f"{len(motions)} rigid motions, {size}×{size}"

    return timed_check(NAME, TOLERANCE, REASON, measure)


if __name__ == "__main__":
    cli(run)
