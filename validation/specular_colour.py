"""Specular colour independence: the highlight's specular part has the chromaticity of
W(θ, λ) I_p whatever O_d — the light's own for constant W (the lecture: "the colour of
a specular reflection depends only on the colour of the incoming light"), and the
light's tilted only by the glass's dispersion for a dielectric W."""

import numpy as np

import spectral_phong as sp
from spectral_phong.fresnel import fresnel_reflectance, refractive_index

from ._common import CheckResult, Renderer, cli, directional, plane_scene, reference_renderer, timed_check, unit, view_camera

NAME = "specular_colour_independence"
TOLERANCE = 1e-9
REASON = "xy of (lit − unlit) against xy of W(θ, λ) I_p: float64 rounding of two renders' difference"


def run(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    patches = (
        ["colorchecker:red", "colorchecker:cyan"]
        if quick
        else ["colorchecker:red", "colorchecker:cyan", "colorchecker:yellow green", "colorchecker:purple"]
    )
    lights = ["illuminant:A"] if quick else ["illuminant:A", "illuminant:FL11", "illuminant:D65"]
    mirror = unit(40.0, 180.0)

    def measure() -> tuple[float, str]:
        worst, dispersion = 0.0, 0.0
        cos_theta = np.cos(np.radians(40.0))
        for light in lights:
            spd = sp.spectrum(light).on_grid()
            xyz_light = sp.spectral_to_xyz(spd, sp.REFERENCE_GRID.wavelengths)
            for specular in ("constant", {"fresnel": "dielectric", "ior": "glass:BK7"}):
                weight = np.ones_like(spd)
                if specular != "constant":
                    weight = fresnel_reflectance(cos_theta, *refractive_index("glass:BK7").on_grid())
                xyz_target = sp.spectral_to_xyz(weight * spd, sp.REFERENCE_GRID.wavelengths)
                target = xyz_target[:2] / xyz_target.sum()
                dispersion = max(dispersion, float(np.max(np.abs(target - xyz_light[:2] / xyz_light.sum()))))
                for patch in patches:

                    def luminous(k_s: float) -> np.ndarray:
                        scene = plane_scene(
                            [directional(40.0, 0.0, light)],
                            view_camera(mirror),
                            material={"diffuse": patch, "k_a": 0.0, "k_d": 0.5, "k_s": k_s, "n": 30, "specular": specular},
                            size=1,
                            white=light,
                        )
                        return renderer(scene)[0, 0]

                    part = luminous(0.5) - luminous(0.0)
                    worst = max(worst, float(np.max(np.abs(part[:2] / part.sum() - target))))
        return worst, (
            f"max |Δxy| over {len(lights)} lights × {len(patches)} O_d × (constant, BK7); "
            f"BK7's dispersion moves the highlight {dispersion:.1e} in xy from the light"
        )

    return timed_check(NAME, TOLERANCE, REASON, measure)


if __name__ == "__main__":
    cli(run)
