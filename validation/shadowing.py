"""Shadowing: a point in the shadow of every light shows only the ambient term."""

import numpy as np

import spectral_phong as sp

from ._common import CheckResult, Renderer, cli, directional, plane_scene, reference_renderer, timed_check

NAME = "shadowing"
TOLERANCE = 1e-12
REASON = "S = 0 for every light leaves k_a I_a O_d exactly: float64 rounding"


def run(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    # An occluding sphere straight above the patch centre blocks two near-vertical lights;
    # the orthographic camera looks from the side so that it sees the shadowed ground.
    lights = [directional(0.0, 0.0, "illuminant:D65"), directional(6.0, 0.0, "illuminant:A")]
    blocker = [{"type": "sphere", "center": [0, 0, 3], "radius": 1.0, "material": "blocker"}]

    def measure() -> tuple[float, str]:
        scene = plane_scene(
            lights,
            {"type": "orthographic", "position": [4, 0, 0.5], "look_at": [0, 0, 0], "up": [0, 0, 1], "height": 0.05},
            material={"diffuse": "colorchecker:green", "k_a": 0.9, "k_d": 0.8, "k_s": 0.5},
            ambient=0.2,
            extra_objects=blocker,
            extra_materials=[{"name": "blocker"}],
        )
        xyz = renderer(scene)
        expected = (
            0.9
            * 0.2
            * sp.spectral_to_xyz(
                sp.spectrum("colorchecker:green").on_grid() * sp.spectrum("illuminant:D65").on_grid(),
                sp.REFERENCE_GRID.wavelengths,
                white=sp.spectrum("illuminant:D65").on_grid(),
            )
        )
        return float(
            np.max(np.abs(xyz.reshape(-1, 3) - expected)) / expected[1]
        ), "patch at the origin under a blocker at height 3, two lights"

    return timed_check(NAME, TOLERANCE, REASON, measure)


if __name__ == "__main__":
    cli(run)
