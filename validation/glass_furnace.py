"""Glass furnace: a lossless dielectric sphere, dispersive or not, inside a uniform background of
radiance B is invisible, and so is a perfect mirror sphere: every pixel equals B to within the
render's stated truncation bound (the branches that max_depth and min_weight did not trace), for
reference and, where every path weight is a scalar, for factorized."""


import numpy as np

import spectral_phong as sp
from spectral_phong.methods import scalar_path_weights

from ._common import CheckResult, Renderer, cli, reference_renderer, rendered_with_bound, timed_check

NAME = "glass_furnace"
TOLERANCE = 1e-12
REASON = "every branch traced sees B and weighs F + (1 − F) = 1 in all: float64 rounding beyond the truncation bound"
SPHERES = {
    "BK7 (dispersive)": {"k_t": 1.0, "ior": "glass:BK7"},
    "n = 1.9": {"k_t": 1.0, "ior": 1.9},
    "mirror k_r = 1": {"k_r": 1.0},
}


def furnace(sphere: dict[str, object], size: int, camera: dict[str, object] | None = None) -> sp.Scene:
    """A unit sphere of ``sphere``'s material (no direct terms) at the origin in a D65 background of Y = 1."""
    return sp.Scene.from_dict({
        "render": {"width": size, "height": size, "spectral_step": 0, "white": "illuminant:D65", "max_depth": 8},
        "camera": camera or {"position": [0, 0, 3.2], "look_at": [0, 0, 0], "fov": 45},
        "background": {"spectrum": "illuminant:D65", "intensity": 1.0},
        "materials": [{"name": "ball", "k_a": 0.0, "k_d": 0.0, "k_s": 0.0} | sphere],
        "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "ball"}],
    }, source="validation")


def run(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    size = 16 if quick else 48

    def measure() -> tuple[float, str]:
        excess, details = -np.inf, []
        for label, sphere in SPHERES.items():
            scene = furnace(sphere, size)
            background = sp.spectral_to_xyz(sp.spectrum("illuminant:D65").on_grid(), sp.REFERENCE_GRID.wavelengths,
                                            white=sp.spectrum("illuminant:D65").on_grid())
            xyz, bound = rendered_with_bound(scene, renderer)
            error = float(np.max(np.abs(xyz - background)))
            excess = max(excess, error - bound)
            details.append(f"{label}: |ΔXYZ| ≤ {error:.2e}, bound {bound:.2e}")
            if not scalar_path_weights(scene):
                # factorized claims exactness here too: every path weight is a scalar.
                result = sp.render(scene, "factorized", spectral=False)
                error = float(np.max(np.abs(result.xyz - background)))
                excess = max(excess, error - result.truncation_bound)
                details.append(f"factorized {error:.2e}")
        return max(excess, 0.0), f"{size}² pixels, max_depth 8; " + "; ".join(details)

    return timed_check(NAME, TOLERANCE, REASON, measure)


if __name__ == "__main__":
    cli(run)
