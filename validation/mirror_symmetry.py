"""Mirror symmetry: a scene seen in a k_r = 1 plane mirror equals the scene without the mirror seen
from the camera reflected in its plane, flipped left–right, pixel for pixel where the mirror is seen."""

from typing import Any

import numpy as np

import spectral_phong as sp
from spectral_phong.geometry import trace

from ._common import CheckResult, Renderer, cli, reference_renderer, timed_check

NAME = "mirror_symmetry"
TOLERANCE = 1e-9
REASON = "the mirrored ray and the reflected camera's ray are one line, started from different points: float64 rounding"
_MIRROR = {"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "mirror"}


def scene(camera: dict[str, Any], size: int, with_mirror: bool) -> sp.Scene:
    """Two spheres (one glossy, one matte) above the mirror plane y = 0, lit by D65 and A."""
    return sp.Scene.from_dict({
        "render": {"width": size, "height": size, "spectral_step": 0, "white": "illuminant:D65"},
        "camera": camera,
        "ambient": {"spectrum": "illuminant:D65", "intensity": 0.1},
        "lights": [{"type": "directional", "direction": [0.3, 1.0, 0.4], "spectrum": "illuminant:D65"},
                   {"type": "point", "position": [-2, 3, 1], "spectrum": "illuminant:A", "intensity": 0.8}],
        "materials": [
            {"name": "mirror", "k_a": 0.0, "k_d": 0.0, "k_s": 0.0, "k_r": 1.0},
            {"name": "glossy", "diffuse": "colorchecker:red", "k_s": 0.5, "n": 30},
            {"name": "matte", "diffuse": "colorchecker:cyan", "k_s": 0.0},
        ],
        "objects": [
            {"type": "sphere", "center": [-0.6, 0.7, 0], "radius": 0.6, "material": "glossy"},
            {"type": "sphere", "center": [0.8, 0.5, -0.5], "radius": 0.5, "material": "matte"},
            *([_MIRROR] if with_mirror else []),
        ],
    }, source="validation")


def run(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    size = 24 if quick else 64
    camera = {"position": [0.5, 1.6, 5.0], "look_at": [0, 0.2, 0], "up": [0, 1, 0], "fov": 45}
    reflected = {"position": [0.5, -1.6, 5.0], "look_at": [0, -0.2, 0], "up": [0, -1, 0], "fov": 45}

    def measure() -> tuple[float, str]:
        mirrored = scene(camera, size, True)
        in_mirror = trace(mirrored.camera, mirrored.objects, mirrored.lights, size, size).material_id.reshape(size, size) == 0
        seen = renderer(mirrored)
        direct = renderer(scene(reflected, size, False))[:, ::-1]
        error = float(np.max(np.abs(seen - direct)[in_mirror]) / np.max(direct[in_mirror][:, 1]))
        return error, f"{int(in_mirror.sum())} of {size}² pixels see the mirror (largest Y there {np.max(direct[in_mirror][:, 1]):.3g})"

    return timed_check(NAME, TOLERANCE, REASON, measure)


if __name__ == "__main__":
    cli(run)
