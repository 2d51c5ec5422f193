"""Emitters as lights in the local model (render.indirect = "ambient") against closed forms.

- emitter_light_sphere: a Lambertian plane under a uniform spherical emitter of emission E and radius r, whose
  centre is at distance d from a point and above its horizon, shows k_d O_dλ E (r/d)² cos θ there (the irradiance
  of a sphere, π L sin²α cos θ with L = E/π and sin α = r/d).

Both checks render in the local model with every method exact on the scene (reference, and factorized, whose
spectral part is exact: only the emitter draws' geometric factor is estimated).
- emitter_light_polygon: the floor of the Cornell box under its light, the published 130 × 105 mm panel, one-sided,
  alone: each point shows k_d O_dλ E/(2π) Σ_i θ_i n·γ_i (Lambert's formula for the irradiance from a uniform
  polygon: θ_i the angle its edge i subtends at the point, γ_i the unit normal of the plane through the point and
  that edge), in the local model and path-traced (reference).

Every pixel is an independent estimate at its centre (its own draws), so the residuals against the closed form at
the pixel centres have mean 0 where the estimate is unbiased; their mean is compared with its standard error, the
residuals' spread over √N.
"""

import math

import numpy as np

import spectral_phong as sp

from ..scenes import builtin_scene_path
from ._common import CheckResult, Renderer, cli, exact_methods, reference_renderer, scene_xyz, timed_check
from .global_illumination import _HEIGHT, _RADIUS, _REFLECTANCE, _plane_under_sphere

_SIGMAS = 4.0
_SIGMA_REASON = ("Monte Carlo: the pixels' mean residual against the closed form at their centres within 4 standard "
                 "errors (their spread / √N) in X, Y and Z (two-sided, p ≈ 6e-5 per channel)")
_LIGHT_CORNERS = np.array([(343.0, 227.0), (343.0, 332.0), (213.0, 332.0), (213.0, 227.0)])  # x, z (mm), published
_PANEL_HEIGHT = 548.8 - 0.5  # the panel of the built-in box, 0.5 mm below its ceiling
_PANEL_EMISSION = 69.32
_WINDOW = 400.0  # mm of floor the orthographic camera sees, centred under the panel


def _sigmas(rendered: np.ndarray, expected: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """The largest |mean residual| / its standard error over X, Y, Z, the mean rendered XYZ and its standard error."""
    residual = (rendered - expected).reshape(-1, 3)
    error = residual.std(axis=0, ddof=1) / np.sqrt(residual.shape[0])
    sigmas = float(np.max(np.abs(residual.mean(axis=0)) / error))
    # A pixel that is not finite fails the check (NaN would slip through the max over methods).
    return sigmas if np.isfinite(sigmas) else math.inf, rendered.reshape(-1, 3).mean(axis=0), error


def _sphere_at_centres(size: int, radius: float, emission: float) -> np.ndarray:
    """(size, size) the closed form E (r/d)² cos θ at each pixel centre of _plane_under_sphere's window."""
    offsets = (np.arange(size) + 0.5) / size * 0.4 - 0.2
    x, y = np.meshgrid(1.2 + offsets, -offsets)
    distance2 = x**2 + y**2 + _HEIGHT**2
    return emission * radius**2 / distance2 * (_HEIGHT / np.sqrt(distance2))


def run_sphere(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    size = 12 if quick else 32
    name = "emitter_light_sphere"
    reflected = scene_xyz(0.8 * sp.spectrum(_REFLECTANCE).on_grid() * sp.spectrum("illuminant:D65").on_grid())

    def measure() -> tuple[float, str]:
        scene = sp.Scene.from_dict(_plane_under_sphere(size, _RADIUS, 5.0), source="validation")
        expected = _sphere_at_centres(size, _RADIUS, 5.0)[..., None] * reflected
        worst, parts = 0.0, []
        for method in exact_methods(scene):
            sigmas, mean, error = _sigmas(sp.render(scene, method, spectral=False).xyz, expected)
            worst = max(worst, sigmas)
            parts.append(f"{method}: Y {mean[1]:.6f} ± {error[1]:.1e} ({sigmas:.2f} σ)")
        return worst, (f"local model, r = {_RADIUS}, centre {_HEIGHT} above the plane, E = 5 D65, "
                       f"{scene.render.light_samples} draws per pixel; closed form mean Y {expected[..., 1].mean():.6f}; "
                       + "; ".join(parts))

    return timed_check(name, _SIGMAS, _SIGMA_REASON, measure)


def _floor_under_panel(size: int, indirect: str) -> dict:
    """The floor (y = 0) of the box seen straight down over a _WINDOW mm square under the panel, lit by the panel
    alone (the box's walls left out: nothing but the panel reaches the floor)."""
    models = builtin_scene_path("cornell").parent / "models"
    centre = _LIGHT_CORNERS.mean(axis=0)
    return {"render": {"width": size, "height": size, "spectral_step": 0, "white": "cornell:light", "indirect": indirect,
                       "samples_per_pixel": 4 if indirect == "path" else 1, "light_samples": 16},
            "camera": {"type": "orthographic", "position": [centre[0], 300.0, centre[1]],
                       "look_at": [centre[0], 0.0, centre[1]], "up": [0, 0, 1], "height": _WINDOW},
            "ambient": {"spectrum": "cornell:light", "intensity": 0.0}, "lights": [],
            "materials": [{"name": "floor", "diffuse": "cornell:white", "k_a": 0.0, "k_d": 1.0, "k_s": 0.0},
                          {"name": "light", "diffuse": "constant:0", "k_a": 0.0, "k_d": 0.0, "k_s": 0.0,
                           "emission": "cornell:light", "emission_intensity": _PANEL_EMISSION}],
            "objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "floor"},
                        {"type": "mesh", "path": str(models / "cornell_light.ply"), "smooth": False, "shading": "flat",
                         "material": "light"}]}


def polygon_irradiance(points: np.ndarray, normal: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """(N,) the irradiance at ``points`` (N, 3) of normal ``normal`` from a uniform polygon of radiance 1/π with
    ``corners`` (K, 3) in order, wholly above their horizon: (1/2π) |Σ_i θ_i n·γ_i| (Lambert's formula)."""
    to_corner = corners[None, :, :] - points[:, None, :]
    ahead = np.roll(to_corner, -1, axis=1)
    cross = np.cross(to_corner, ahead)
    angle = np.arctan2(np.linalg.norm(cross, axis=2), np.einsum("nkc,nkc->nk", to_corner, ahead))
    gamma = cross / np.linalg.norm(cross, axis=2, keepdims=True)
    return np.abs((angle * (gamma @ normal)).sum(axis=1)) / (2.0 * np.pi)


def _panel_over_pixels(size: int, fine: int) -> np.ndarray:
    """(size, size) E × the panel's irradiance over each pixel of _floor_under_panel's window: at its centre (fine =
    1), or averaged over fine × fine points (path mode draws its camera rays over the pixel)."""
    centre = _LIGHT_CORNERS.mean(axis=0)
    offsets = (np.arange(size * fine) + 0.5) / (size * fine) * _WINDOW - _WINDOW / 2.0
    # looking down −y with up = +z: image rows run down in z, columns left in x (right = up × back = −x)
    x, z = np.meshgrid(centre[0] - offsets, centre[1] - offsets)
    points = np.stack([x.ravel(), np.zeros(x.size), z.ravel()], axis=1)
    corners = np.column_stack([_LIGHT_CORNERS[:, 0], np.full(4, _PANEL_HEIGHT), _LIGHT_CORNERS[:, 1]])
    irradiance = polygon_irradiance(points, np.array([0.0, 1.0, 0.0]), corners).reshape(size, fine, size, fine)
    return _PANEL_EMISSION * irradiance.mean(axis=(1, 3))


def run_polygon(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    size = 12 if quick else 32
    name = "emitter_light_polygon"
    reflected = scene_xyz(sp.spectrum("cornell:white").on_grid() * sp.spectrum("cornell:light").on_grid(),
                          white="cornell:light")

    def measure() -> tuple[float, str]:
        worst, parts = 0.0, []
        local = sp.Scene.from_dict(_floor_under_panel(size, "ambient"), source="validation")
        traced = sp.Scene.from_dict(_floor_under_panel(size, "path"), source="validation")
        for scene, method in [*((local, name) for name in exact_methods(local)), (traced, "reference")]:
            indirect = scene.render.indirect
            expected = _panel_over_pixels(size, 6 if indirect == "path" else 1)[..., None] * reflected
            sigmas, mean, error = _sigmas(sp.render(scene, method, spectral=False).xyz, expected)
            worst = max(worst, sigmas)
            parts.append(f"{indirect} {method}: Y {mean[1]:.5f} ± {error[1]:.1e} ({sigmas:.2f} σ)")
        return worst, (f"the Cornell box's panel, E = {_PANEL_EMISSION}, {_PANEL_HEIGHT} mm over a white floor, "
                       f"{_WINDOW:.0f} mm window; Lambert's formula mean Y {expected[..., 1].mean():.5f}; " + "; ".join(parts))

    return timed_check(name, _SIGMAS, _SIGMA_REASON + "; path mode's pixels each the mean of their 4 paths, drawn over "
                       "the pixel, against the closed form averaged over it (6 × 6 points)", measure)


if __name__ == "__main__":
    cli(run_sphere, run_polygon)
