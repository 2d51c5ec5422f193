"""Interreflection furnace: inside a closed sphere of Lambertian reflectance ρ(λ) (k_d = 1) that emits E(λ)
uniformly, every pixel shows the XYZ of E(λ)/(1 − ρ(λ)), the series E Σ ρ^k of the bounces (path mode).

Every method that traces paths is measured against the closed form at its own spectral samples, in standard errors
of its own estimate (the paths' sum is checked, whatever the error of the method's spectral model); how far that model
is from the 1 nm series is reported beside it: rgb, which multiplies three channels instead of spectra, gets the
colour visibly wrong.
"""

import numpy as np

import spectral_phong as sp

from ._common import CheckResult, Renderer, cli, path_mean, path_methods, reference_renderer, scene_xyz, timed_check

NAME = "interreflection_furnace"
TOLERANCE = 4.0
REASON = ("Monte Carlo: the image mean of each method within 4 standard errors of E/(1 − ρ) in X, Y and Z (two-sided, "
          "p ≈ 6e-5 per channel); max_bounces 64 truncates ρ^65/(1 − ρ) ≤ 2e-12 of it")
REFLECTANCE = "cornell:red"  # 0 to 0.66 over the spectrum: strong colour shifts with each bounce


def furnace_scene(size: int, paths: int, method: str = "reference", seed: int = 0) -> sp.Scene:
    """A pinhole at the centre of a radius-1 emitting sphere of reflectance ρ, looking at its wall."""
    return sp.Scene.from_dict({
        "render": {"width": size, "height": size, "spectral_step": 0, "white": "illuminant:D65", "indirect": "path",
                   "samples_per_pixel": paths, "method": method, "seed": seed, "samples": 16},
        "camera": {"position": [0, 0, 0], "look_at": [0, 0, 1], "up": [0, 1, 0], "fov": 60},
        "ambient": {"spectrum": "illuminant:D65", "intensity": 0.0},
        "materials": [{"name": "wall", "diffuse": REFLECTANCE, "k_a": 0.0, "k_d": 1.0, "k_s": 0.0, "model": "normalized",
                       "emission": "illuminant:D65", "emission_intensity": 1.0}],
        "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "wall"}],
    }, source="validation")


def expected_xyz(scene: sp.Scene | None = None, method: str = "reference") -> np.ndarray:
    """XYZ of E/(1 − ρ): on the 1 nm grid (no scene), or at ``method``'s own spectral samples of ``scene`` (the
    series its paths sum, whatever the error of its spectral model)."""
    if scene is None:
        emission = sp.spectrum("illuminant:D65").on_grid()
        return scene_xyz(emission / (1.0 - sp.spectrum(REFLECTANCE).on_grid()))
    from spectral_phong.methods import METHODS

    sampling, emitted = METHODS[method].strategy.spectra(scene, False)
    return (emitted.emission[0] / (1.0 - sampling.diffuse[0])) @ sampling.cmf_weights


def run(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    size, paths = (8, 4) if quick else (24, 16)
    exact = expected_xyz()
    white = scene_xyz(sp.spectrum("illuminant:D65").on_grid())

    def measure() -> tuple[float, str]:
        worst, parts = 0.0, []
        for method in path_methods(furnace_scene(size, paths)):
            scene = furnace_scene(size, paths, method)
            mean, error = path_mean(sp.render(scene, spectral=False))
            expected = expected_xyz(scene, method)
            sigmas = float(np.max(np.abs(mean - expected) / error))
            worst = max(worst, sigmas)
            model = float(sp.colorimetry.delta_e_2000(expected, exact, white))
            parts.append(f"{method}: {sigmas:.2f} σ (Y {mean[1]:.5f} ± {error[1]:.1e}; its spectral model ΔE2000 "
                         f"{model:.2g} from the 1 nm series)")
        return worst, f"E/(1 − ρ) on the 1 nm grid: Y {exact[1]:.5f}; " + "; ".join(parts)

    return timed_check(NAME, TOLERANCE, REASON, measure)


if __name__ == "__main__":
    cli(run)
