"""render(scene): the geometry pass, then the illumination pass of the chosen method, then colour.

The image is rendered in bands of rows so that memory stays bounded and
progress can be shown; every band is independent. ``auto`` picks the cheapest
method whose error for this scene is below ``render.tolerance`` (ΔE2000): exact
methods by derivation, the others by measurement on the scene's own spectra.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from tqdm import tqdm

from ._kernels import phong as _phong
from ._types import FloatArray
from .colorimetry import delta_e_2000, xyz_to_srgb
from .fresnel import fresnel_reflectance, schlick_reflectance
from .geometry import TILE, GeometryBuffer, trace_bands, trace_points
from .grid import REFERENCE_GRID
from .methods import FRESNEL_TABLE_SIZE, FactorizedTerms, SpectralSampling, factorized_terms, grid_for_step, sampling_for
from .scene import METHODS, Scene, SceneError

__all__ = ["RenderResult", "band_rows", "choose_method", "render"]

_BAND_PIXELS = 1 << 15  # pixels per band: 3.7 MB of geometry buffers (fastest of 2^13–2^17 at 1024², 2 cores)
_PROBE_SIZE = 24  # pixels per side of the scene probe that auto measures errors on
_PROBE_COSINES = (1.0, 0.5, 0.05)  # angles of incidence at which auto checks Fresnel terms
_EXACT_FRESNEL_COST = 12.0  # one complex Fresnel evaluation ≈ this many multiply-adds (measured)
SPECTRAL_METHODS = ("reference", "grid", "factorized")  # the methods that produce a spectral image


@dataclass(frozen=True)
class RenderResult:
    """What ``render`` returns (DESIGN.md, "Public API").

    xyz : (H, W, 3) CIE XYZ, 0–1 scale (Y = 1 for the white diffuser); row 0 on top.
    srgb : (H, W, 3) encoded sRGB clipped to [0, 1] (computed on first access).
    spectral : (H, W, B) float32 radiance box-averaged into bands centred on
        ``wavelengths`` (nm), same scale as the XYZ integrand; None when not kept.
    method, reason : the method used and why it was chosen.
    n_wavelengths : spectral samples per pixel the method evaluated.
    seconds : wall time of each stage ("setup", "geometry", "illumination").
    adapt_from_xy : the white that sRGB is adapted from (Bradford), or None.
    """

    xyz: FloatArray
    spectral: np.ndarray | None
    wavelengths: FloatArray
    method: str
    reason: str
    n_wavelengths: int
    seconds: dict[str, float] = field(default_factory=dict)
    adapt_from_xy: FloatArray | None = None

    @cached_property
    def srgb(self) -> FloatArray:
        return np.clip(xyz_to_srgb(self.xyz, encode=True, adapt_from_xy=self.adapt_from_xy), 0.0, 1.0)


def _method_label(scene: Scene, method: str) -> str:
    if method == "grid":
        return f"grid (step {scene.render.step_nm:g} nm)"
    if method in ("quadrature", "hero"):
        return f"{method} ({scene.render.samples} samples)"
    return method


def render(scene: Scene, method: str | None = None, spectral: bool = True, progress: bool = False) -> RenderResult:
    """Render ``scene`` with the Phong equation of DESIGN.md.

    Parameters
    ----------
    scene : a validated Scene.
    method : an evaluation method (``METHODS``), or None for the scene's (default "auto").
    spectral : keep the spectral image where the method has one (``render.spectral_step`` 0 drops it).
    progress : show a progress bar on stderr for renders longer than a second.

    Returns
    -------
    RenderResult.
    """
    requested = method or scene.render.method
    if requested not in METHODS:
        raise SceneError(scene.source, "render.method", f"expected one of {', '.join(METHODS)}, got {requested!r}")
    if requested == "auto":
        scene, requested, reason = choose_method(scene, spectral)
    else:
        reason = "requested"
    return _render(scene, requested, reason, spectral, progress)


def _render(scene: Scene, method: str, reason: str, spectral: bool, progress: bool) -> RenderResult:
    settings = scene.render
    tick = time.perf_counter()
    terms: FactorizedTerms | None = None
    sampling: SpectralSampling | None = None
    if method == "factorized":
        terms = factorized_terms(scene, spectral)
        centres, n_wavelengths = terms.band_centres, REFERENCE_GRID.size
    else:
        sampling = sampling_for(scene, method, spectral)
        centres, n_wavelengths = sampling.band_centres, sampling.wavelengths.size
        if method == "hero":
            n_wavelengths = settings.samples
    coefficients = np.array([m.coefficients() for m in scene.materials]).reshape(-1, _phong.COEFFICIENTS)
    attenuation = np.array([light.attenuation.as_row() for light in scene.lights]).reshape(-1, 4)
    seconds = {"setup": time.perf_counter() - tick, "geometry": 0.0, "illumination": 0.0}

    supersample = int(round(np.sqrt(settings.samples_per_pixel)))
    width, height = settings.width * supersample, settings.height * supersample
    n_outputs = 3 + centres.size

    factorized_scratch = np.empty((0, n_outputs))

    def illuminate(g: GeometryBuffer, pixel_offset: int, xyz_out: FloatArray, spectral_out: np.ndarray) -> None:
        """XYZ (N, 3) and float32 spectral bands (N, B) of the points of ``g`` with the chosen method."""
        nonlocal factorized_scratch
        n_points = g.material_id.shape[0]
        geometry = (g.material_id, g.normal, g.to_viewer, g.to_light, g.light_distance, g.visibility, attenuation, coefficients)
        if terms is not None:
            if centres.size == 0:
                out = xyz_out
            else:
                if factorized_scratch.shape[0] < n_points:
                    factorized_scratch = np.empty((n_points, n_outputs))
                out = factorized_scratch[:n_points]
            _phong.shade_factorized(*geometry, terms.ambient, terms.diffuse, terms.diffuse_schlick, terms.specular,
                                    terms.specular_schlick, terms.diffuse_fresnel_table, terms.specular_fresnel_table, out)
            if centres.size:
                xyz_out[:], spectral_out[:] = out[:, :3], out[:, 3:]
            return
        assert sampling is not None
        if method == "hero":
            _phong.shade_hero(*geometry, sampling.diffuse, sampling.f0, sampling.ior_n, sampling.ior_k, sampling.light_spd,
                              sampling.ambient_spd, sampling.weights, settings.samples, settings.seed, pixel_offset, xyz_out)
            return
        _phong.shade_spectral(*geometry, sampling.diffuse, sampling.f0, sampling.ior_n, sampling.ior_k,
                              sampling.light_spd, sampling.ambient_spd, sampling.weights, sampling.bands,
                              sampling.band_scale, xyz_out, spectral_out)

    soup = scene.triangle_soup
    seconds["bvh"] = soup.build_seconds
    gouraud_vertices = soup.gouraud_vertices
    if gouraud_vertices.size:
        # Gouraud shading: the illumination model at the vertices, interpolated across each face.
        tick = time.perf_counter()
        vertex_xyz = np.zeros((soup.vertices.shape[0], 3))
        vertex_spectral = np.zeros((soup.vertices.shape[0], centres.size), dtype=np.float32)
        at_vertices = trace_points(scene.camera, scene.objects, scene.lights, soup.vertices[gouraud_vertices],
                                   soup.normals[gouraud_vertices], soup)
        at_vertices = replace(at_vertices, material_id=soup.vertex_material[gouraud_vertices])
        xyz_part = np.empty((gouraud_vertices.size, 3))
        spectral_part = np.empty((gouraud_vertices.size, centres.size), dtype=np.float32)
        illuminate(at_vertices, width * height, xyz_part, spectral_part)
        vertex_xyz[gouraud_vertices], vertex_spectral[gouraud_vertices] = xyz_part, spectral_part
        seconds["gouraud vertices"] = time.perf_counter() - tick

    xyz = np.empty((height, width, 3))
    spectral_image = np.empty((height, width, centres.size), dtype=np.float32)
    rows_per_band = band_rows(width, supersample)
    bands = trace_bands(scene.camera, scene.objects, scene.lights, width, height, rows_per_band, soup)
    tick = time.perf_counter()
    for row_start, row_stop, g in tqdm(bands, total=-(-height // rows_per_band), desc="render", unit="band",
                                       disable=not progress, delay=1.0, leave=False):
        seconds["geometry"] += time.perf_counter() - tick  # the band was traced inside the iterator
        tick = time.perf_counter()
        n_band = (row_stop - row_start) * width
        xyz_band = xyz[row_start:row_stop].reshape(n_band, 3)
        spectral_band = spectral_image[row_start:row_stop].reshape(n_band, centres.size)
        illuminate(g, row_start * width, xyz_band, spectral_band)
        if gouraud_vertices.size:
            gouraud = np.flatnonzero(g.triangle >= 0)
            u, v = g.barycentric[gouraud, 0:1], g.barycentric[gouraud, 1:2]
            corners = soup.triangles[g.triangle[gouraud]]
            for image, at_corner in ((xyz_band, vertex_xyz), (spectral_band, vertex_spectral)):
                image[gouraud] = (1.0 - u - v) * at_corner[corners[:, 0]] + u * at_corner[corners[:, 1]] + v * at_corner[corners[:, 2]]
        seconds["illumination"] += time.perf_counter() - tick
        tick = time.perf_counter()

    if supersample > 1:
        xyz = _box_downsample(xyz, supersample)
        spectral_image = _box_downsample(spectral_image, supersample).astype(np.float32)
    return RenderResult(
        xyz=xyz,
        spectral=spectral_image if centres.size else None,
        wavelengths=centres,
        method=method,
        reason=reason,
        n_wavelengths=n_wavelengths,
        seconds=seconds,
        adapt_from_xy=_white_xy(scene) if settings.adapt else None,
    )


def band_rows(width: int, supersample: int = 1) -> int:
    """Rows per band of a render ``width`` pixels wide: about _BAND_PIXELS pixels in whole supersample
    blocks, and whole culling tiles where the band is at least one tile high."""
    rows = max(supersample, (_BAND_PIXELS // width) // supersample * supersample)
    unit = math.lcm(TILE, supersample)
    return rows // unit * unit if rows >= unit else rows


def _white_xyz(scene: Scene) -> FloatArray:
    sampling = sampling_for(scene, "reference", keep_spectral=False)
    return scene.white().on_grid(REFERENCE_GRID) @ sampling.weights


def _white_xy(scene: Scene) -> FloatArray:
    white = _white_xyz(scene)
    return white[:2] / white.sum()


def _box_downsample(image: np.ndarray, factor: int) -> np.ndarray:
    """Mean of each factor×factor block: the pixel's k×k stratified samples."""
    h, w, c = image.shape
    return image.reshape(h // factor, factor, w // factor, factor, c).mean(axis=(1, 3))


# ------------------------------------------------------------------ auto ---


def _candidates(scene: Scene) -> list[tuple[str, Scene]]:
    """Every method at the settings auto considers, each as the scene it would render."""
    def with_render(**changes: float) -> Scene:
        return replace(scene, render=replace(scene.render, **changes))

    options = [("factorized", scene), ("rgb", scene)]
    options += [("quadrature", with_render(samples=s)) for s in (3, 4, 6, 8, 12, 16)]
    options += [("grid", with_render(step_nm=s)) for s in (40.0, 20.0, 10.0, 5.0, 2.0)]
    # hero is never a candidate: its per-pixel error is random, and its maximum over
    # an image grows with the pixel count, so no bound measured on a probe holds.
    return options + [("reference", scene)]


def _estimated_cost(scene: Scene, method: str) -> float:
    """Operations of the illumination pass: pixels × samples × (4 + 2 per light), or for
    factorized pixels × outputs × (1 + 2 per light) plus its set-up."""
    settings = scene.render
    pixels = settings.width * settings.height * settings.samples_per_pixel
    lights = len(scene.lights)
    exact = any(m.specular in ("dielectric", "conductor") for m in scene.materials)
    fresnel = _EXACT_FRESNEL_COST if exact else 1.0
    span = settings.spectral_range_nm[1] - settings.spectral_range_nm[0]
    bands = int(span / settings.spectral_step_nm + 1) if settings.spectral_step_nm else 0
    if method == "factorized":
        outputs = 3 + bands
        table = FRESNEL_TABLE_SIZE * (_EXACT_FRESNEL_COST + outputs) if exact else 0
        setup = max(1, len(scene.materials)) * max(1, lights) * REFERENCE_GRID.size * (5 * outputs + table)
        return pixels * outputs * (1 + 2 * lights) + setup
    samples = {"reference": REFERENCE_GRID.size, "grid": grid_for_step(settings.step_nm).size,
               "quadrature": settings.samples, "hero": settings.samples, "rgb": 3}[method]
    return pixels * samples * (4 + 2 * lights * fresnel)


def _exact_by_derivation(scene: Scene, method: str) -> bool:
    if method == "reference":
        return True
    return method == "factorized" and not any(m.specular in ("dielectric", "conductor") for m in scene.materials)


def _term_xyz(scene: Scene, sampling: SpectralSampling) -> FloatArray:
    """XYZ of each pure term at full weight: ambient, and per light the diffuse and the specular lobe at a few θ."""
    terms = []
    for m, material in enumerate(scene.materials):
        terms.append(material.k_a * (sampling.ambient_spd * sampling.diffuse[m]) @ sampling.weights)
        for p in range(sampling.light_spd.shape[0]):
            light = sampling.light_spd[p]
            terms.append(material.k_d * (light * sampling.diffuse[m]) @ sampling.weights)
            for cosine in _PROBE_COSINES:
                if material.specular == "constant":
                    fresnel = np.ones_like(light)
                elif material.specular == "schlick":
                    fresnel = schlick_reflectance(cosine, sampling.ior_n[m], sampling.ior_k[m])
                else:
                    fresnel = fresnel_reflectance(cosine, sampling.ior_n[m], sampling.ior_k[m])
                terms.append(material.k_s * (light * fresnel) @ sampling.weights)
    return np.array(terms).reshape(-1, 3)


def _measured_error(scene: Scene, method: str, reference: tuple[FloatArray, FloatArray], white: FloatArray) -> float:
    """Largest ΔE2000 against reference over a small render of the scene and every pure term.

    The pure terms are checked for the sampled methods; factorized's only error is its
    Fresnel table's, which the render checks.
    """
    probe = replace(scene, render=replace(scene.render, width=_PROBE_SIZE, height=_PROBE_SIZE, samples_per_pixel=1))
    image = _render(probe, method, "probe", False, False).xyz
    errors = [float(np.max(delta_e_2000(image, reference[0], white)))]
    if method != "factorized":
        errors.append(float(np.max(delta_e_2000(_term_xyz(scene, sampling_for(scene, method, False)), reference[1], white))))
    return max(errors)


def choose_method(scene: Scene, spectral: bool = True) -> tuple[Scene, str, str]:
    """The cheapest method whose error bound for ``scene`` is under ``render.tolerance``.

    Returns the scene with the chosen method's settings, the method, and why. Exact
    methods have bound 0 by construction; every other bound is measured: the largest
    ΔE2000 against reference over a 24×24 render of the scene and over each pure
    term (ambient, each light's diffuse, its lobe at three angles) at full weight.
    Methods without a spectral image are skipped when one is asked for; hero never
    qualifies (noise has no bound that a probe could measure).
    """
    tolerance = scene.render.tolerance
    needs_spectral = spectral and scene.render.spectral_step_nm > 0
    options = [(method, s) for method, s in _candidates(scene) if not needs_spectral or method in SPECTRAL_METHODS]
    options.sort(key=lambda option: _estimated_cost(option[1], option[0]))
    reference_cost = _estimated_cost(scene, "reference")
    white = _white_xyz(scene)
    rejected: list[str] = []
    measured_reference: tuple[FloatArray, FloatArray] | None = None
    for method, candidate in options:
        label = _method_label(candidate, method)
        cost = _estimated_cost(candidate, method) / reference_cost
        if _exact_by_derivation(candidate, method):
            why = "exact: XYZ of each spectral product precomputed" if method == "factorized" else "exact on the 1 nm grid"
            return candidate, method, _auto_reason(label, why, cost, rejected)
        if measured_reference is None:
            probe = replace(scene, render=replace(scene.render, width=_PROBE_SIZE, height=_PROBE_SIZE, samples_per_pixel=1))
            measured_reference = (_render(probe, "reference", "probe", False, False).xyz,
                                  _term_xyz(scene, sampling_for(scene, "reference", False)))
        error = _measured_error(candidate, method, measured_reference, white)
        if error <= tolerance:
            return candidate, method, _auto_reason(label, f"measured ΔE2000 ≤ {error:.3g} on this scene", cost, rejected)
        rejected.append(f"{label} ΔE2000 {error:.3g}")
    raise AssertionError("reference is always a candidate")  # pragma: no cover


def _auto_reason(label: str, why: str, cost: float, rejected: list[str]) -> str:
    reason = f"auto: {label}, {why}; est. cost {cost:.3g}× reference"
    if rejected:
        reason += f"; cheaper but over tolerance: {', '.join(rejected)}"
    return reason
