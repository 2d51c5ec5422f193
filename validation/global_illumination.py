"""Global illumination (render.indirect = "path") against closed forms and against the local model.

- sphere_emitter: a Lambertian plane under a uniform spherical emitter of emission E and radius r, whose centre is
  at distance d from a point and above its horizon, shows k_d O_dλ E (r/d)² cos θ there (the irradiance of a
  sphere, π L sin²α cos θ with sin α = r/d).
- small_emitter_limit: a sphere emitter of emission I/r² lights the plane as the inverse-square point light of
  intensity I does in the local model, as r shrinks.
- path_ambient_limit: a convex Lambertian object under the ambient environment alone, path-traced, equals the local
  model with k_a = k_d (every point sees the whole environment above it).
- path_energy: a convex normalised-Phong sphere under a uniform environment is never brighter than (k_d + k_s) times
  it, nor darker than k_d times it (the lobe's albedo lies in [0, 1]).
- path_unbiased: the mean of 16 renders of the Cornell box at 4 paths per pixel, seeds 1 to 16, equals one render at
  64 paths per pixel, seed 0, region by region, within their standard errors.
"""

import numpy as np

import spectral_phong as sp

from ._common import CheckResult, Renderer, cli, path_mean, reference_renderer, scene_xyz, timed_check

_SIGMAS = 4.0
_SIGMA_REASON = "Monte Carlo: within 4 standard errors of the estimate in X, Y and Z (two-sided, p ≈ 6e-5 per channel)"
_REFLECTANCE = "cornell:green"
_RADIUS, _HEIGHT = 0.5, 2.0  # the emitter's radius and its centre's height above the plane z = 0


def _path_render(scene: dict, paths: int, seed: int = 0) -> sp.RenderResult:
    scene["render"] = scene["render"] | {"indirect": "path", "samples_per_pixel": paths, "seed": seed}
    return sp.render(sp.Scene.from_dict(scene, source="validation"), "reference", spectral=False)


def _plane_under_sphere(size: int, radius: float, emission: float, lights: list | None = None) -> dict:
    """The plane z = 0 seen straight down through an orthographic window beside the sphere's footprint, lit by a
    sphere emitter of ``radius`` centred at height _HEIGHT (emission 0: no emitter, ``lights`` instead)."""
    objects = [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "floor"}]
    materials = [{"name": "floor", "diffuse": _REFLECTANCE, "k_a": 0.0, "k_d": 0.8, "k_s": 0.0, "model": "normalized"}]
    if emission > 0.0:
        objects.append({"type": "sphere", "center": [0, 0, _HEIGHT], "radius": radius, "material": "lamp"})
        materials.append({"name": "lamp", "diffuse": "constant:0", "k_a": 0.0, "k_d": 0.0, "k_s": 0.0,
                          "emission": "illuminant:D65", "emission_intensity": emission})
    return {"render": {"width": size, "height": size, "spectral_step": 0, "white": "illuminant:D65"},
            "camera": {"type": "orthographic", "position": [1.2, 0, 5], "look_at": [1.2, 0, 0], "up": [0, 1, 0],
                       "height": 0.4},
            "ambient": {"spectrum": "illuminant:D65", "intensity": 0.0}, "lights": lights or [],
            "materials": materials, "objects": objects}


def _sphere_irradiance(size: int, radius: float, emission: float, fine: int = 8) -> np.ndarray:
    """(size, size) the closed form E (r/d)² cos θ averaged over each pixel of the window (fine × fine points)."""
    offsets = (np.arange(size * fine) + 0.5) / (size * fine) * 0.4 - 0.2
    x, y = np.meshgrid(1.2 + offsets, -offsets)
    distance2 = x**2 + y**2 + _HEIGHT**2
    value = emission * radius**2 / distance2 * (_HEIGHT / np.sqrt(distance2))
    return value.reshape(size, fine, size, fine).mean(axis=(1, 3))


def run_sphere_emitter(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    size, paths = (8, 4) if quick else (16, 16)
    name = "sphere_emitter"
    reflected = scene_xyz(0.8 * sp.spectrum(_REFLECTANCE).on_grid() * sp.spectrum("illuminant:D65").on_grid())

    def measure() -> tuple[float, str]:
        result = _path_render(_plane_under_sphere(size, _RADIUS, 5.0), paths)
        mean, error = path_mean(result)
        expected = reflected * _sphere_irradiance(size, _RADIUS, 5.0).mean()
        sigmas = float(np.max(np.abs(mean - expected) / error))
        return sigmas, (f"r = {_RADIUS}, centre {_HEIGHT} above the plane, E = 5 D65; window mean Y {mean[1]:.6f} ± "
                        f"{error[1]:.1e}, closed form {expected[1]:.6f} ({sigmas:.2f} σ)")

    return timed_check(name, _SIGMAS, _SIGMA_REASON + "; the closed form averaged over each pixel (8 × 8 points)", measure)


def run_small_emitter(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    size, paths = (8, 4) if quick else (16, 16)
    name = "small_emitter_limit"
    intensity = 1.25
    radii = (0.2, 0.05) if quick else (0.4, 0.2, 0.1, 0.05)

    def measure() -> tuple[float, str]:
        light = {"type": "point", "position": [0, 0, _HEIGHT], "spectrum": "illuminant:D65", "intensity": intensity,
                 "attenuation": "inverse_square", "shadows": True}
        point = sp.Scene.from_dict(_plane_under_sphere(size, 1.0, 0.0, [light]), source="validation")
        local = sp.render(point, "reference", spectral=False).xyz.mean(axis=(0, 1))
        worst, parts = 0.0, []
        for radius in radii:
            mean, error = path_mean(_path_render(_plane_under_sphere(size, radius, intensity / radius**2), paths))
            sigmas = float(np.max(np.abs(mean - local) / error))
            worst = max(worst, sigmas)
            parts.append(f"r = {radius}: Y {mean[1]:.6f} ± {error[1]:.1e} ({sigmas:.2f} σ)")
        return worst, f"point light I = {intensity} at the centre: local model Y {local[1]:.6f}; " + "; ".join(parts)

    return timed_check(name, _SIGMAS, _SIGMA_REASON + " of the point light's local-model render (pixel centres, at the "
                       "pixel scale the irradiance is flat to 1e-4)", measure)


def _sphere_under_ambient(material: dict, size: int) -> dict:
    return {"render": {"width": size, "height": size, "spectral_step": 0, "white": "illuminant:D65"},
            "camera": {"position": [0, 0, 6], "look_at": [0, 0, 0], "up": [0, 1, 0], "fov": 25},
            "ambient": {"spectrum": "illuminant:FL11", "intensity": 0.7},
            "background": {"spectrum": "illuminant:D65", "intensity": 0.0},
            "materials": [{"name": "ball", "diffuse": _REFLECTANCE, "model": "normalized"} | material],
            "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "ball"}]}


def _inside(covered: np.ndarray) -> np.ndarray:
    """Pixels whose 3 × 3 neighbourhood is all covered: their whole footprint on the object."""
    padded = np.pad(covered, 1)
    return np.all([padded[1 + dy:padded.shape[0] - 1 + dy, 1 + dx:padded.shape[1] - 1 + dx]
                   for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)


def run_ambient_limit(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    size = 12 if quick else 32
    name = "path_ambient_limit"

    def measure() -> tuple[float, str]:
        scene = _sphere_under_ambient({"k_a": 0.8, "k_d": 0.8, "k_s": 0.0}, size)
        local = sp.render(sp.Scene.from_dict(scene, source="validation"), "reference", spectral=False).xyz
        traced = _path_render(scene, 4).xyz
        inside = _inside(np.any(local > 0.0, axis=-1))
        error = float(np.max(np.abs(traced[inside] - local[inside])) / np.max(local[inside]))
        return error, f"{int(inside.sum())} pixels inside the sphere's outline; largest relative difference {error:.2e}"

    return timed_check(name, 1e-12, "cosine-weighted sampling of a Lambertian under a uniform environment has no variance "
                                    "(f cos θ / p = k_d O_dλ for every direction): float64 rounding only", measure)


def run_energy(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    size, paths = (8, 16) if quick else (16, 64)
    name = "path_energy"
    k_d, k_s = 0.3, 0.7
    environment = 0.7 * scene_xyz(sp.spectrum("illuminant:FL11").on_grid())

    def measure() -> tuple[float, str]:
        scene = _sphere_under_ambient({"diffuse": "constant:1", "k_a": 0.0, "k_d": k_d, "k_s": k_s, "n": 20}, size)
        result = _path_render(scene, paths)
        inside = _inside(np.any(result.xyz > 0.0, axis=-1))
        xyz, error = result.xyz[inside], result.standard_error[inside]
        above = float(np.max((xyz - (k_d + k_s) * environment) / error))
        below = float(np.max((k_d * environment - xyz) / error))
        return max(above, below), (f"{int(inside.sum())} pixels, k_d {k_d}, k_s {k_s}, n 20: brightest pixel {above:.2f} σ "
                                   f"above (k_d + k_s) × the environment, darkest {below:.2f} σ below k_d × it")

    return timed_check(name, _SIGMAS, "Monte Carlo, one-sided per pixel: a pixel more than 4 of its standard errors "
                                      "outside [k_d, k_d + k_s] × the environment", measure)


def run_unbiased(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    size, regions = (16, 2) if quick else (32, 4)
    name = "path_unbiased"

    def measure() -> tuple[float, str]:
        from spectral_phong.scene import read_scene_data
        from spectral_phong.scenes import builtin_scene_path

        path = builtin_scene_path("cornell")
        data = read_scene_data(path) | {"lights": []}
        data["render"] = data["render"] | {"width": size, "height": size, "indirect": "path", "method": "quadrature",
                                           "light_samples": 1}
        data["ambient"] = data["ambient"] | {"intensity": 0.0}

        def rendered(paths: int, seed: int) -> sp.RenderResult:
            data["render"] = data["render"] | {"samples_per_pixel": paths, "seed": seed}
            return sp.render(sp.Scene.from_dict(data, str(path), path.parent), spectral=False)

        low = [rendered(4, seed) for seed in range(1, 17)]
        high = rendered(64, 0)
        low_xyz = np.mean([r.xyz for r in low], axis=0)
        low_error = np.sqrt(np.sum([r.standard_error**2 for r in low], axis=0)) / len(low)
        step = size // regions
        worst = 0.0
        for i in range(regions):
            for j in range(regions):
                window = (slice(i * step, (i + 1) * step), slice(j * step, (j + 1) * step))
                count = step * step
                a, b = low_xyz[window].reshape(-1, 3).mean(axis=0), high.xyz[window].reshape(-1, 3).mean(axis=0)
                error_a = np.sqrt((low_error[window].reshape(-1, 3) ** 2).sum(axis=0)) / count
                error_b = np.sqrt((high.standard_error[window].reshape(-1, 3) ** 2).sum(axis=0)) / count
                worst = max(worst, float(np.max(np.abs(a - b) / np.hypot(error_a, error_b))))
        return worst, f"{regions}×{regions} regions of a {size}² render; largest difference {worst:.2f} σ"

    return timed_check(name, _SIGMAS, _SIGMA_REASON + " of the difference of two independent estimates", measure)


if __name__ == "__main__":
    cli(run_sphere_emitter, run_small_emitter, run_ambient_limit, run_energy, run_unbiased)
