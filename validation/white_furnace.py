"""White furnace: a white sphere (k_a = 1, O_d = 1) under ambient light only renders I_a
everywhere it covers, from any view."""

import numpy as np

import spectral_phong as sp

from ._common import CheckResult, Renderer, cli, reference_renderer, timed_check, unit

NAME = "white_furnace"
TOLERANCE = 1e-12
REASON = "k_a · 1 · I_a summed on the same grid as the white: float64 rounding only"


def run(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    views = [(0.0, 0.0), (70.0, 30.0)] if quick else [(0.0, 0.0), (40.0, 0.0), (70.0, 30.0), (120.0, 200.0), (175.0, 10.0)]
    ambient = "illuminant:FL11"
    expected = sp.spectral_to_xyz(sp.spectrum(ambient).on_grid(), sp.REFERENCE_GRID.wavelengths,
                                  white=sp.spectrum("illuminant:D65").on_grid()) * 0.7

    def measure() -> tuple[float, str]:
        worst = 0.0
        for theta, phi in views:
            scene = sp.Scene.from_dict({
                "render": {"width": 24, "height": 24, "spectral_step": 0, "white": "illuminant:D65"},
                "camera": {"position": list(6 * unit(theta, phi)), "look_at": [0, 0, 0],
                           "up": [0, 1, 0] if abs(unit(theta, phi)[1]) < 0.9 else [1, 0, 0], "fov": 30},
                "ambient": {"spectrum": ambient, "intensity": 0.7},
                "materials": [{"name": "white", "diffuse": "constant:1", "k_a": 1.0, "k_d": 1.0, "k_s": 1.0}],
                "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1.2, "material": "white"}],
            }, source="validation")
            xyz = renderer(scene)
            covered = np.any(xyz != 0, axis=-1)
            if covered.mean() < 0.2:  # the sphere fills about half the frame: a black image fails
                return float("inf"), f"view ({theta}°, {phi}°): the sphere renders black"
            worst = max(worst, float(np.max(np.abs(xyz[covered] - expected)) / expected[1]))
        return worst, f"{len(views)} views; expected XYZ {np.round(expected, 6).tolist()}"

    return timed_check(NAME, TOLERANCE, REASON, measure)


if __name__ == "__main__":
    cli(run)
