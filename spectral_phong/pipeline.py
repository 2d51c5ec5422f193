"""render(scene): the geometry pass, then the illumination pass of the chosen method, then colour.

The image is rendered in bands of rows so that memory stays bounded and
progress can be shown; every band is independent, and each worker thread traces and
shades whole bands, taking the next one left. The methods, their set-up and
``auto``'s choice live in ``spectral_phong.methods``.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import NamedTuple

import numpy as np
from tqdm import tqdm

from ._jit import in_threads, workers
from ._types import FloatArray
from .colorimetry import delta_e_2000, xyz_to_srgb
from .geometry import TILE
from .method_names import METHOD_NAMES
from .methods import METHODS, Illumination, choose_method, lit_by_emitters, unbounded_causes
from .scene import Scene, SceneError
from .schema import field_rules

__all__ = ["PreparedRender", "RenderResult", "RenderedRows", "auto_method", "band_rows", "chosen_method", "prepare_render", "render",
           "render_rows", "result_of"]

_BAND_PIXELS = 1 << 15  # pixels per band: 3.7 MB of geometry buffers (fastest of 2^13–2^17 at 1024², 2 cores)
_BANDS_PER_WORKER = 4


@dataclass(frozen=True)
class RenderResult:
    """What ``render`` returns.

    xyz : (H, W, 3) CIE XYZ, 0–1 scale (Y = 1 for the white diffuser); row 0 on top.
    srgb : (H, W, 3) encoded sRGB clipped to [0, 1] (computed on first access; adapted where
        ``adapt_from_xy`` is set); linear_srgb the same unencoded, unadapted and unclipped.
    spectral : (H, W, B) float32 relative spectral radiance box-averaged into bands centred on
        ``wavelengths`` (nm): divided by the white's luminance, so that a white diffuser lit by the
        white has a ȳ-weighted mean of 1, its Y (``units`` "absolute": radiance in the units of the scene's
        spectra, W·m⁻²·sr⁻¹·nm⁻¹ where they are SI); None when not kept.
    method, reason : the method used and why it was chosen.
    n_wavelengths : spectral samples per pixel the method evaluated.
    seconds : wall time of each stage ("setup", "geometry", "illumination", "bvh", "auto": the
        choice of method with its probe renders, and "gouraud vertices" where there are any).
    adapt_from_xy : the white that sRGB is adapted from (Bradford), or None.
    texture_error : the largest ΔE2000 by which the method's projection of the textures on their
        basis spectra moves a texel's colour (0: untextured, or every basis spectrum used).
    truncation_bound : the largest over pixels and X, Y, Z of the bound on what the branches that
        recursion did not trace (``render.max_depth``, ``render.min_weight``) would have added
        (0: none cut, or a scene without recursion; inf: the scene's radiance has no bound).
    standard_error : (H, W, 3) the standard error of each pixel's XYZ, from its paths (path mode; inf with one
        path per pixel), or None where the render is deterministic.
    """

    xyz: FloatArray
    spectral: np.ndarray | None
    wavelengths: FloatArray
    method: str
    reason: str
    n_wavelengths: int
    seconds: dict[str, float] = field(default_factory=dict)
    adapt_from_xy: FloatArray | None = None
    texture_error: float = 0.0
    truncation_bound: float = 0.0
    units: str = "relative"
    standard_error: FloatArray | None = None

    @cached_property
    def srgb(self) -> FloatArray:
        return xyz_to_srgb(self.xyz, encode=True, adapt_from_xy=self.adapt_from_xy, clip=True)

    @cached_property
    def linear_srgb(self) -> FloatArray:
        """(H, W, 3) linear sRGB of ``xyz``, unadapted and unclipped: the EXR files' R, G, B."""
        return xyz_to_srgb(self.xyz, encode=False)


def render(scene: Scene, method: str | None = None, spectral: bool = True, progress: bool = False, *,
           band_pixels: int = _BAND_PIXELS) -> RenderResult:
    """Render ``scene`` with the Phong equation (docs/equation.md).

    Parameters
    ----------
    scene : a validated Scene.
    method : an evaluation method (``METHOD_NAMES``), or None for the scene's (default "auto").
    spectral : keep the spectral image where the method has one (``render.spectral_step`` 0 drops it).
    progress : show a progress bar on stderr for renders longer than a second.
    band_pixels : pixels per band of rows (rounded to whole tiles): bounds the memory of the
        geometry buffer, about 110 bytes a pixel for one light.

    Returns
    -------
    RenderResult.
    """
    scene, chosen, reason, choosing = chosen_method(scene, method, spectral)
    result = _render(scene, chosen, reason, spectral, progress, band_pixels)
    result.seconds["auto"] = choosing
    return result


def chosen_method(scene: Scene, method: str | None, spectral: bool) -> tuple[Scene, str, str, float]:
    """The scene at the settings of the method that renders it, the method (``method``, else the
    scene's; auto's pick where that is auto), why, and the seconds auto took to choose."""
    requested = method or scene.render.method
    if requested not in METHOD_NAMES:
        raise SceneError(scene.source, "render.method", f"expected one of {', '.join(METHOD_NAMES)}, got {requested!r}")
    tick = time.perf_counter()
    indirect = ""
    if scene.render.indirect == "auto":
        scene, indirect = auto_indirect(scene, None if requested == "auto" else requested)
    if requested == "auto":
        scene, requested, reason = auto_method(scene, spectral)
    else:
        reason = "requested"
    return scene, requested, indirect + reason, time.perf_counter() - tick


# indirect = "auto" compares the two models on a probe of this many pixels a side and paths per pixel, at the
# percentile of its pixels' ΔE2000 (a high one: a shadow or a corner the ambient term misses counts, one noisy
# pixel does not), less the ΔE2000 that two standard errors of the path probe make at that pixel.
_INDIRECT_PROBE_SIZE, _INDIRECT_PROBE_PATHS, _INDIRECT_PERCENTILE = 24, 16, 90
_INDIRECT_PROBE_METHOD = "grid"  # 5 nm: its spectral error is far below the differences between the models


def auto_indirect(scene: Scene, method: str | None) -> tuple[Scene, str]:
    """``render.indirect = "auto"``: the scene with "ambient" where the local model's probe render is within
    ``render.tolerance`` (ΔE2000) of the path-traced one, counting the path probe's noise, else with "path"; and why.
    The probes render with ``method`` (None: a 5 nm grid)."""
    def probe(indirect: str) -> RenderResult:
        settings = replace(scene.render, indirect=indirect, width=_INDIRECT_PROBE_SIZE, height=_INDIRECT_PROBE_SIZE,
                           samples_per_pixel=_INDIRECT_PROBE_PATHS if indirect == "path" else 1)
        return _render(replace(scene, render=settings), method or _INDIRECT_PROBE_METHOD, "probe", False, False)

    ambient, path = probe("ambient"), probe("path")
    white = scene.white_xyz()
    difference = delta_e_2000(ambient.xyz, path.xyz, white)
    noise = delta_e_2000(path.xyz, path.xyz + 2.0 * path.standard_error, white)
    excess = float(np.percentile(difference - noise, _INDIRECT_PERCENTILE))
    measured = (f"ambient's ΔE2000 against path {float(np.percentile(difference, _INDIRECT_PERCENTILE)):.3g} at the "
                f"{_INDIRECT_PERCENTILE}th-percentile pixel of a {_INDIRECT_PROBE_SIZE}² probe, "
                f"{excess:.3g} beyond 2 standard errors of its {_INDIRECT_PROBE_PATHS} paths per pixel")
    chosen = "ambient" if excess <= scene.render.tolerance else "path"
    verdict = "within" if chosen == "ambient" else "over"
    return (replace(scene, render=replace(scene.render, indirect=chosen)),
            f"indirect auto: {chosen}, {measured}, {verdict} the tolerance {scene.render.tolerance:g}; ")


def auto_method(scene: Scene, spectral: bool = True) -> tuple[Scene, str, str]:
    """What ``auto`` picks for ``scene``: the scene at the chosen settings, the method, and why
    (``methods.choose_method``, measuring on probe renders)."""
    return choose_method(scene, spectral, _probe)


def _probe(scene: Scene, method: str, rows: tuple[int, ...]) -> FloatArray:
    """XYZ of a small render, or of ``rows`` of the image alone (R, W, 3), for auto's measured error bounds."""
    if not rows:
        return _render(scene, method, "probe", False, False, probe=True).xyz
    prepared = prepare_render(scene, method, "probe", False, probe=True)
    return np.concatenate([render_rows(prepared, row, row + 1).xyz for row in rows])


@dataclass
class PreparedRender:
    """What every band of rows of one render needs, computed once (and sent once to a cluster's workers).

    illumination : the method's set-up (with the Gouraud vertices' shading, where there are any); supersample : k of
    the k×k samples per pixel; seconds : the set-up's stages.
    """

    scene: Scene
    method: str
    reason: str
    illumination: Illumination
    supersample: int
    seconds: dict[str, float]

    @property
    def band_centres(self) -> FloatArray:
        return self.illumination.band_centres


def prepare_render(scene: Scene, method: str, reason: str, spectral: bool, probe: bool = False) -> PreparedRender:
    """The set-up of a render with ``method`` (not auto): the method's, then the Gouraud vertices'."""
    settings = scene.render
    tick = time.perf_counter()
    illumination = METHODS[method].prepare(scene, spectral, probe)
    seconds = {"setup": time.perf_counter() - tick}
    # Path mode draws its samples_per_pixel paths per pixel itself.
    supersample = 1 if settings.indirect == "path" else int(round(np.sqrt(settings.samples_per_pixel)))
    tick = time.perf_counter()
    gouraud_vertices = scene.triangle_soup.gouraud_vertices  # the soup is built by the first render of these objects
    seconds["bvh"] = time.perf_counter() - tick
    if gouraud_vertices.size:
        seconds["gouraud vertices"] = illumination.shading_vertices(scene, settings.width * settings.height * supersample**2)
    return PreparedRender(scene, method, reason, illumination, supersample, seconds)


def _render(scene: Scene, method: str, reason: str, spectral: bool, progress: bool,
            band_pixels: int = _BAND_PIXELS, probe: bool = False) -> RenderResult:
    prepared = prepare_render(scene, method, reason, spectral, probe)
    rows = render_rows(prepared, 0, scene.render.height, progress, band_pixels)
    return result_of(prepared, rows.xyz, rows.spectral, prepared.seconds | rows.seconds, rows.truncation_bound,
                     rows.standard_error)


def result_of(prepared: PreparedRender, xyz: FloatArray, spectral_image: np.ndarray, seconds: dict[str, float],
              truncation_bound: float = 0.0, standard_error: FloatArray | None = None) -> RenderResult:
    """The RenderResult of a whole image rendered from ``prepared`` (``truncation_bound``: the largest of its bands';
    ``standard_error``: its pixels', where the method estimates it)."""
    scene, centres = prepared.scene, prepared.band_centres
    error, reason = prepared.illumination.texture_error, prepared.reason
    if error > 0.0 and "projection" not in reason:
        reason += f"; textures' projection on their leading basis spectra ΔE2000 ≤ {error:.2g}"
    if standard_error is not None:
        reason += "; " + noise_text(scene, xyz, standard_error)
    elif scene.recursive:
        reason += (f"; recursion to weight {scene.render.min_weight:g} (depth ≤ {scene.render.max_depth}), "
                   f"{_bound_text(scene, truncation_bound)}")
        if draws := lit_by_emitters(scene):
            reason += (f"; emitters light by {scene.render.light_samples} draw(s) each per shading point ({draws} "
                       f"lights; their geometric factor estimated)")
    return RenderResult(
        xyz=xyz,
        spectral=spectral_image if centres.size else None,
        wavelengths=centres,
        method=prepared.method,
        reason=reason,
        n_wavelengths=prepared.illumination.n_wavelengths,
        seconds=seconds,
        adapt_from_xy=_chromaticity(scene.white_xyz()) if scene.render.adapt else None,
        texture_error=prepared.illumination.texture_error,
        truncation_bound=truncation_bound,
        units=scene.render.units,
        standard_error=standard_error,
    )


def noise_text(scene: Scene, xyz: FloatArray, standard_error: FloatArray) -> str:
    """The path tracer's settings and its noise: the largest and median ΔE2000 between each pixel's XYZ and that
    XYZ moved by its standard error in every channel (the colour difference one standard error makes)."""
    settings = scene.render
    text = (f"global illumination by path tracing: {settings.samples_per_pixel} path(s) per pixel, "
            f"{settings.light_samples} emitter sample(s) per vertex, Russian roulette after {settings.min_bounces} bounces "
            f"(at most {settings.max_bounces})")
    if not np.isfinite(standard_error).all():
        return text + "; standard error unknown (one path per pixel)"
    moved = delta_e_2000(xyz, xyz + standard_error, scene.white_xyz())
    return text + f"; noise: one standard error is ΔE2000 {np.max(moved):.2g} at most, {np.median(moved):.2g} median"


# A truncation bound above 1 % of the white's Y can be seen: about one ΔE2000 on a mid grey.
_VISIBLE_TRUNCATION = 0.01


def _bound_text(scene: Scene, bound: float) -> str:
    """The truncation bound, relative to the white's Y (the XYZ scale), or what leaves it unbounded."""
    if math.isinf(bound):
        return "truncation unbounded: " + "; ".join(unbounded_causes(scene))
    text = f"truncation ≤ {bound:.2g} of the white's Y in any of X, Y, Z"
    settings = scene.render
    deepest = field_rules(type(settings))["max_depth"].high
    further = ([f"raise render.max_depth ({settings.max_depth})"] if settings.max_depth < deepest else []) \
        + ([f"lower render.min_weight ({settings.min_weight:g})"] if settings.min_weight > 0.0 else [])
    if bound > _VISIBLE_TRUNCATION and further:
        text += f": visible; {' or '.join(further)} to trace further"
    return text


class RenderedRows(NamedTuple):
    """What ``render_rows`` returns: XYZ (R, W, 3), float32 spectral bands (R, W, B), the geometry and
    illumination seconds, the rows' truncation bound (``RenderResult.truncation_bound``) and their pixels' standard
    error (R, W, 3), or None (``RenderResult.standard_error``)."""

    xyz: FloatArray
    spectral: np.ndarray
    seconds: dict[str, float]
    truncation_bound: float
    standard_error: FloatArray | None = None


def render_rows(prepared: PreparedRender, row_start: int, row_stop: int, progress: bool = False,
                band_pixels: int = _BAND_PIXELS) -> RenderedRows:
    """Image rows [row_start, row_stop) of the render (RenderedRows). Any split of the image into row ranges renders each
    pixel with the same arithmetic, so the ranges put together equal the whole render bit for bit."""
    scene, illumination, supersample = prepared.scene, prepared.illumination, prepared.supersample
    centres = illumination.band_centres
    width, height = scene.render.width * supersample, scene.render.height * supersample
    first, last = row_start * supersample, row_stop * supersample
    xyz = np.empty((last - first, width, 3))
    spectral_image = np.empty((last - first, width, centres.size), dtype=np.float32)
    standard_error = np.empty((last - first, width, 3)) if illumination.estimates_error else None
    # At least _BANDS_PER_WORKER bands a worker where the image allows, so that uneven bands balance.
    threads = workers()
    rows_per_band = band_rows(width, supersample, min(band_pixels, width * (last - first) // (_BANDS_PER_WORKER * threads)))
    # Fewer bands than threads (auto's single rows through the glass): each band's pixels are shared out instead.
    share_bands = -(-(last - first) // rows_per_band) < threads
    starts = iter(range(first, last, rows_per_band))
    next_lock, failed = threading.Lock(), threading.Event()
    stage_seconds = np.zeros((threads, 2))  # per worker: geometry, illumination
    bounds = np.zeros(threads)  # per worker: the largest truncation bound of its bands

    def work(worker: int) -> None:
        """Render whole bands on this thread, one at a time from those left, beside the other workers, until none are
        left or a worker failed."""
        bound = np.zeros(rows_per_band * width)  # stays 0 where a method has no recursion to truncate
        try:
            while not failed.is_set():
                with next_lock:
                    band_start = next(starts, None)
                if band_start is None:
                    return
                tick = time.perf_counter()
                band_stop = min(band_start + rows_per_band, last)
                n_band = (band_stop - band_start) * width
                rows = slice(band_start - first, band_stop - first)
                estimate = {} if standard_error is None else {"error_out": standard_error[rows].reshape(n_band, 3)}
                geometry = illumination.render_rows(scene, width, height, band_start, band_stop, xyz[rows].reshape(n_band, 3),
                                                    spectral_image[rows].reshape(n_band, centres.size), bound[:n_band],
                                                    parallel=share_bands, **estimate)
                bounds[worker] = max(bounds[worker], float(bound[:n_band].max()))
                stage_seconds[worker] += geometry, time.perf_counter() - tick - geometry
                bar.update()
        except BaseException:
            failed.set()
            raise

    with tqdm(total=-(-(last - first) // rows_per_band), desc="render", unit="band", disable=not progress, delay=1.0,
              leave=False) as bar:
        tick = time.perf_counter()
        try:
            if share_bands:
                work(0)
            else:
                in_threads(work)
        except BaseException:
            failed.set()  # an interruption while waiting for the others: they stop after their band
            raise
        wall = time.perf_counter() - tick
    # The workers' stage times, scaled to the wall time of the loop they shared.
    busy = stage_seconds.sum(axis=0)
    geometry, shading = (float(s) for s in busy * (wall / max(busy.sum(), 1e-12)))
    if supersample > 1:
        xyz = _box_downsample(xyz, supersample)
        spectral_image = _box_downsample(spectral_image, supersample).astype(np.float32)
    return RenderedRows(xyz, spectral_image, {"geometry": geometry, "illumination": shading}, float(bounds.max()),
                        standard_error)


def band_rows(width: int, supersample: int = 1, band_pixels: int = _BAND_PIXELS) -> int:
    """Rows per band of a render ``width`` pixels wide: about ``band_pixels`` pixels in whole supersample
    blocks, and whole culling tiles where the band is at least one tile high."""
    rows = max(supersample, (band_pixels // width) // supersample * supersample)
    unit = math.lcm(TILE, supersample)
    return rows // unit * unit if rows >= unit else rows


def _chromaticity(xyz: FloatArray) -> FloatArray:
    return xyz[:2] / xyz.sum()


def _box_downsample(image: np.ndarray, factor: int) -> np.ndarray:
    """Mean of each factor×factor block: the pixel's k×k stratified samples."""
    h, w, c = image.shape
    return image.reshape(h // factor, factor, w // factor, factor, c).mean(axis=(1, 3))
