"""render(scene): the geometry pass, then the illumination pass, then colorimetry.

The image is rendered in bands of rows so that memory stays bounded and
progress can be shown; every band is independent.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from ._kernels import phong as _phong
from ._types import FloatArray
from .colorimetry import integration_weights, xyz_to_srgb
from .geometry import trace
from .grid import REFERENCE_GRID, WavelengthGrid
from .scene import Scene, SceneError

__all__ = ["RenderResult", "render"]

_BAND_PIXELS = 1 << 16  # pixels per band: a few MB of geometry buffers


@dataclass(frozen=True)
class RenderResult:
    """What ``render`` returns (DESIGN.md, "Public API").

    xyz : (H, W, 3) CIE XYZ, 0–1 scale (Y = 1 for the white diffuser); row 0 on top.
    srgb : (H, W, 3) encoded sRGB clipped to [0, 1].
    spectral : (H, W, B) float32 radiance box-averaged into bands centred on
        ``wavelengths`` (nm), same scale as the XYZ integrand; None when not kept.
    method, reason : the method used and why it was chosen.
    grid : the wavelength grid the illumination was evaluated on.
    seconds : wall time of each stage ("geometry", "illumination", "colour").
    """

    xyz: FloatArray
    srgb: FloatArray
    spectral: np.ndarray | None
    wavelengths: FloatArray
    method: str
    reason: str
    grid: WavelengthGrid
    seconds: dict[str, float] = field(default_factory=dict)


def _choose_method(scene: Scene, method: str | None) -> tuple[str, str]:
    requested = method or scene.render.method
    if requested == "auto":
        return "reference", "auto: reference is the only method available, exact on the 1 nm grid"
    if requested != "reference":
        raise SceneError(scene.source, "render.method", f"expected 'auto' or 'reference', got {requested!r}")
    return "reference", "requested"


def _spectral_bins(scene: Scene, grid: WavelengthGrid, keep: bool) -> tuple[FloatArray, np.ndarray, FloatArray]:
    """Output band centres and, per grid sample, its band (-1: none) and 1/count weights."""
    step = scene.render.spectral_step_nm
    if not keep or step == 0.0:
        return np.empty(0), np.full(grid.size, -1, dtype=np.int64), np.empty(0)
    start, stop = scene.render.spectral_range_nm
    centres = start + step * np.arange(int(np.floor((stop - start) / step + 1e-9)) + 1)
    band = np.floor((grid.wavelengths - start) / step + 0.5).astype(np.int64)
    band[(band < 0) | (band >= centres.size)] = -1
    counts = np.bincount(band[band >= 0], minlength=centres.size).astype(np.float64)
    if np.any(counts == 0):
        raise SceneError(scene.source, "render.spectral_step", f"{step} nm is finer than the {grid.step_nm} nm grid")
    return centres, band, 1.0 / counts


def render(scene: Scene, method: str | None = None, spectral: bool = True, progress: bool = False) -> RenderResult:
    """Render ``scene`` with the Phong equation of DESIGN.md.

    Parameters
    ----------
    scene : a validated Scene.
    method : an evaluation method, or None for the scene's (default "auto").
    spectral : keep the spectral image (``render.spectral_step`` 0 also drops it).
    progress : show a progress bar on stderr for renders longer than a second.

    Returns
    -------
    RenderResult.
    """
    method, reason = _choose_method(scene, method)
    grid = REFERENCE_GRID
    settings = scene.render
    supersample = int(round(np.sqrt(settings.samples_per_pixel)))
    width, height = settings.width * supersample, settings.height * supersample

    diffuse = np.array([m.diffuse.on_grid(grid) for m in scene.materials]).reshape(-1, grid.size)
    coefficients = np.array([m.coefficients() for m in scene.materials]).reshape(-1, _phong.COEFFICIENTS)
    ior_tables = [m.ior_on_grid(grid) for m in scene.materials]
    f0, ior_n, ior_k = (np.array([t[i] for t in ior_tables]).reshape(-1, grid.size) for i in range(3))
    light_spd = np.array([light.spectrum.on_grid(grid) * light.intensity for light in scene.lights]).reshape(-1, grid.size)
    attenuation = np.array([light.attenuation.as_row() for light in scene.lights]).reshape(-1, 4)
    ambient_spd = scene.ambient.spectrum.on_grid(grid) * scene.ambient.intensity
    weights = integration_weights(grid, settings.observer, scene.white().on_grid(grid))
    centres, band, band_scale = _spectral_bins(scene, grid, spectral)

    xyz = np.empty((height, width, 3))
    spectral_image = np.empty((height, width, centres.size), dtype=np.float32)
    seconds = {"geometry": 0.0, "illumination": 0.0, "colour": 0.0}
    band_rows = max(supersample, (_BAND_PIXELS // width) // supersample * supersample)
    starts = range(0, height, band_rows)
    for row_start in tqdm(starts, desc="render", unit="band", disable=not progress, delay=1.0, leave=False):
        row_stop = min(row_start + band_rows, height)
        n_band_pixels = (row_stop - row_start) * width
        tick = time.perf_counter()
        buffer = trace(scene.camera, scene.objects, scene.lights, width, height, (row_start, row_stop))
        seconds["geometry"] += time.perf_counter() - tick
        tick = time.perf_counter()
        _phong.shade_reference(
            buffer.material_id, buffer.normal, buffer.to_viewer, buffer.to_light,
            buffer.light_distance, buffer.visibility, attenuation, coefficients, diffuse,
            f0, ior_n, ior_k, light_spd, ambient_spd, weights, band, band_scale,
            xyz[row_start:row_stop].reshape(n_band_pixels, 3),
            spectral_image[row_start:row_stop].reshape(n_band_pixels, centres.size),
        )
        seconds["illumination"] += time.perf_counter() - tick

    tick = time.perf_counter()
    if supersample > 1:
        xyz = _box_downsample(xyz, supersample)
        spectral_image = _box_downsample(spectral_image, supersample).astype(np.float32)
    adapt_from = _white_xy(weights, scene, grid) if settings.adapt else None
    srgb = np.clip(xyz_to_srgb(xyz, encode=True, adapt_from_xy=adapt_from), 0.0, 1.0)
    seconds["colour"] += time.perf_counter() - tick
    return RenderResult(
        xyz=xyz,
        srgb=srgb,
        spectral=spectral_image if centres.size else None,
        wavelengths=centres,
        method=method,
        reason=reason,
        grid=grid,
        seconds=seconds,
    )


def _white_xy(weights: FloatArray, scene: Scene, grid: WavelengthGrid) -> FloatArray:
    white = scene.white().on_grid(grid) @ weights
    return white[:2] / white.sum()


def _box_downsample(image: np.ndarray, factor: int) -> np.ndarray:
    """Mean of each factor×factor block: the pixel's k×k stratified samples."""
    h, w, c = image.shape
    return image.reshape(h // factor, factor, w // factor, factor, c).mean(axis=(1, 3))
