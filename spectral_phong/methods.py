"""Evaluation methods: how the spectra of a scene are sampled before the illumination pass.

| method | spectral samples | exact? |
| --- | --- | --- |
| reference | the 1 nm grid, 360–830 nm | ground truth |
| grid | a uniform grid of ``render.step`` nm (spectra hat/point-sampled onto it) | approximate |
| quadrature | ``render.samples`` Gauss nodes against each CMF [Meyer1988], white-balanced per channel, plus every emission line exactly | approximate |
| hero | ``render.samples`` 1 nm-grid wavelengths per pixel, hero + rotations [Wilkie2014] | unbiased, noisy |
| rgb | the three linear-sRGB channels: every spectrum reduced to a triplet first | biased |
| factorized | XYZ (and spectral bands) of each spectral product precomputed on the 1 nm grid | exact (Fresnel: table error) |

Every sampled method (all but factorized and hero) is a ``SpectralSampling``: values
of every spectrum at S samples and an (S, 3) matrix with XYZ = Σ_s I_s M_s.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import colour
import numpy as np
from scipy.linalg import eigh_tridiagonal

from ._kernels import fresnel as _fresnel
from ._types import FloatArray
from .colorimetry import cmfs_at, integration_weights
from .fresnel import normal_incidence_reflectance
from .grid import REFERENCE_GRID, WavelengthGrid
from .scene import Scene

__all__ = [
    "FRESNEL_TABLE_SIZE",
    "METHODS",
    "RGB_WAVELENGTHS_NM",
    "FactorizedTerms",
    "SpectralSampling",
    "factorized_terms",
    "gauss_nodes",
    "grid_for_step",
    "sampling_for",
]

METHODS = ("auto", "reference", "grid", "quadrature", "hero", "rgb", "factorized")
FRESNEL_TABLE_SIZE = 1025  # cos θ samples of the exact-Fresnel tables: step 1/1024
RGB_WAVELENGTHS_NM = (612.0, 549.0, 465.0)  # where the rgb method reads an IOR (sRGB primaries' dominant λ)
_SRGB = colour.RGB_COLOURSPACES["sRGB"]


@dataclass(frozen=True)
class SpectralSampling:
    """The scene's spectra at S samples, for the ``shade_spectral`` kernel.

    wavelengths (S,) nm; weights (S, 3) XYZ per unit radiance at each sample;
    diffuse, f0, ior_n, ior_k (M, S); light_spd (P, S); ambient_spd (S,);
    bands (S,) spectral-output band of each sample (-1: none) and band_scale (B,).
    """

    wavelengths: FloatArray
    weights: FloatArray
    diffuse: FloatArray
    f0: FloatArray
    ior_n: FloatArray
    ior_k: FloatArray
    light_spd: FloatArray
    ambient_spd: FloatArray
    band_centres: FloatArray
    bands: np.ndarray
    band_scale: FloatArray


def grid_for_step(step_nm: float) -> WavelengthGrid:
    """The uniform grid from 360 nm with ``step_nm`` that stays inside 360–830 nm."""
    count = int(np.floor((REFERENCE_GRID.stop_nm - REFERENCE_GRID.start_nm) / step_nm + 1e-9))
    return WavelengthGrid(REFERENCE_GRID.start_nm, REFERENCE_GRID.start_nm + count * step_nm, step_nm)


def _bands(scene: Scene, wavelengths: FloatArray, keep: bool) -> tuple[FloatArray, np.ndarray, FloatArray]:
    """Spectral-output band centres, the band of each sample (-1: none) and 1/count per band."""
    step = scene.render.spectral_step_nm
    if not keep or step == 0.0:
        return np.empty(0), np.full(wavelengths.size, -1, dtype=np.int64), np.empty(0)
    start, stop = scene.render.spectral_range_nm
    centres = start + step * np.arange(int(np.floor((stop - start) / step + 1e-9)) + 1)
    band = np.floor((wavelengths - start) / step + 0.5).astype(np.int64)
    band[(band < 0) | (band >= centres.size)] = -1
    counts = np.bincount(band[band >= 0], minlength=centres.size).astype(np.float64)
    if np.any(counts == 0):
        # Samples coarser than the bands: one band per sample inside the range instead.
        inside = (wavelengths >= start - step / 2) & (wavelengths < stop + step / 2)
        centres = wavelengths[inside]
        band = np.where(inside, np.cumsum(inside) - 1, -1).astype(np.int64)
        counts = np.ones(centres.size)
    return centres, band, 1.0 / counts


def _material_tables(scene: Scene, grid: WavelengthGrid) -> tuple[FloatArray, ...]:
    # Materials often share one library spectrum object: resample each once.
    diffuse_on_grid: dict[int, FloatArray] = {}
    ior_on_grid: dict[int, tuple[FloatArray, FloatArray, FloatArray]] = {}
    for m in scene.materials:
        if id(m.diffuse) not in diffuse_on_grid:
            diffuse_on_grid[id(m.diffuse)] = m.diffuse.on_grid(grid)
        if id(m.ior) not in ior_on_grid:
            ior_on_grid[id(m.ior)] = m.ior_on_grid(grid)
    diffuse = np.array([diffuse_on_grid[id(m.diffuse)] for m in scene.materials]).reshape(-1, grid.size)
    tables = [ior_on_grid[id(m.ior)] for m in scene.materials]
    f0, n, k = (np.array([t[i] for t in tables]).reshape(-1, grid.size) for i in range(3))
    return diffuse, f0, n, k


def _grid_sampling(scene: Scene, grid: WavelengthGrid, keep_spectral: bool) -> SpectralSampling:
    diffuse, f0, n, k = _material_tables(scene, grid)
    light_spd = np.array([light.spectrum.on_grid(grid) * light.intensity for light in scene.lights]).reshape(-1, grid.size)
    weights = integration_weights(grid, scene.render.observer, scene.white().on_grid(grid))
    centres, bands, scale = _bands(scene, grid.wavelengths, keep_spectral)
    return SpectralSampling(grid.wavelengths, weights, diffuse, f0, n, k, light_spd,
                            scene.ambient.spectrum.on_grid(grid) * scene.ambient.intensity, centres, bands, scale)


@lru_cache(maxsize=64)
def gauss_nodes(observer: str, channel: int, count: int) -> tuple[FloatArray, FloatArray]:
    """Gauss nodes (nm) and weights for the discrete measure Σ_j c̄(λ_j) Δλ δ(λ − λ_j) on the 1 nm grid.

    Golub–Welsch [GolubWelsch1969] on the Stieltjes recurrence of the measure; the
    rule integrates (polynomial of degree ≤ 2·count − 1) × c̄ exactly, after [Meyer1988].
    """
    wavelengths = REFERENCE_GRID.wavelengths
    measure = cmfs_at(wavelengths, observer)[:, channel] * REFERENCE_GRID.step_nm
    centre, half = 595.0, 235.0
    t = (wavelengths - centre) / half
    alphas, betas = [], []
    previous, current = np.zeros_like(t), np.ones_like(t)
    norm = float(measure @ current**2)
    total = norm
    for _ in range(count):
        alpha = float(measure @ (t * current**2)) / norm
        alphas.append(alpha)
        following = (t - alpha) * current - (betas[-1] if betas else 0.0) * previous
        following_norm = float(measure @ following**2)
        betas.append(following_norm / norm)
        previous, current, norm = current, following, following_norm
    nodes, vectors = eigh_tridiagonal(np.array(alphas), np.sqrt(np.array(betas[:-1])))
    return centre + half * nodes, total * vectors[0] ** 2


def _quadrature_sampling(scene: Scene, samples: int) -> SpectralSampling:
    """Gauss nodes for x̄, ȳ, z̄ (samples split as evenly as possible), plus one node per emission line."""
    observer = scene.render.observer
    per_channel = [samples // 3 + (1 if c < samples % 3 else 0) for c in (1, 0, 2)]  # ȳ first
    nodes, rows = [], []
    for channel, count in zip((1, 0, 2), per_channel, strict=True):
        if count == 0:
            continue
        wavelengths, weights = gauss_nodes(observer, channel, count)
        nodes.append(wavelengths)
        block = np.zeros((count, 3))
        block[:, channel] = weights
        rows.append(block)
    gauss_wavelengths, gauss_weights = np.concatenate(nodes), np.concatenate(rows)
    emitters = [(light.spectrum, light.intensity) for light in scene.lights] + [(scene.ambient.spectrum, scene.ambient.intensity)]
    line_nm = np.unique(np.concatenate([spd.lines_nm for spd, _ in emitters] + [np.empty(0)]))
    wavelengths = np.concatenate([gauss_wavelengths, line_nm])
    cmf_at_lines = cmfs_at(line_nm, observer)
    weights = np.concatenate([gauss_weights, cmf_at_lines])

    def emitter_values(spd, intensity):  # type: ignore[no-untyped-def]
        dense = np.concatenate([spd.at(gauss_wavelengths), np.zeros(line_nm.size)])
        for position, power in zip(spd.lines_nm, spd.line_powers, strict=True):
            dense[gauss_wavelengths.size + int(np.searchsorted(line_nm, position))] += power
        return dense * intensity

    light_spd = np.array([emitter_values(s, i) for s, i in emitters[:-1]]).reshape(-1, wavelengths.size)
    ambient_spd = emitter_values(*emitters[-1])
    # Normalise each channel so that the scene white integrates to its exact XYZ: the
    # white diffuser is then exact and near-neutral colours err least.
    white = scene.white()
    exact_white = white.on_grid(REFERENCE_GRID) @ integration_weights(REFERENCE_GRID, observer, white.on_grid(REFERENCE_GRID))
    normaliser = (emitter_values(white, 1.0) @ weights) / exact_white
    diffuse = np.array([m.diffuse.at(wavelengths) for m in scene.materials]).reshape(-1, wavelengths.size)
    iors = [m.ior for m in scene.materials]
    n = np.array([np.interp(wavelengths, i.wavelengths, i.n) if i else np.zeros(wavelengths.size) for i in iors]).reshape(-1, wavelengths.size)
    k = np.array([np.interp(wavelengths, i.wavelengths, i.k) if i else np.zeros(wavelengths.size) for i in iors]).reshape(-1, wavelengths.size)
    centres, bands, scale = _bands(scene, wavelengths, False)
    return SpectralSampling(wavelengths, weights / normaliser, diffuse, normal_incidence_reflectance(n, k), n, k,
                            light_spd, ambient_spd, centres, bands, scale)


def _rgb_sampling(scene: Scene) -> SpectralSampling:
    """The usual shortcut: lights as the linear sRGB of their XYZ, reflectances as their sRGB under D65."""
    grid = REFERENCE_GRID
    to_rgb = np.asarray(_SRGB.matrix_XYZ_to_RGB)
    xyz_weights = integration_weights(grid, scene.render.observer, scene.white().on_grid(grid))
    d65 = colour.SDS_ILLUMINANTS["D65"]
    d65_values = np.interp(grid.wavelengths, d65.wavelengths, d65.values, left=0.0, right=0.0)
    reflectance_weights = integration_weights(grid, scene.render.observer, d65_values) * d65_values[:, None]

    def light_rgb(spd):  # type: ignore[no-untyped-def]
        return (spd.on_grid(grid) @ xyz_weights) @ to_rgb.T

    light_spd = np.array([light_rgb(light.spectrum) * light.intensity for light in scene.lights]).reshape(-1, 3)
    ambient = light_rgb(scene.ambient.spectrum) * scene.ambient.intensity
    diffuse = np.array([(m.diffuse.on_grid(grid) @ reflectance_weights) @ to_rgb.T for m in scene.materials]).reshape(-1, 3)
    wavelengths = np.array(RGB_WAVELENGTHS_NM)
    iors = [m.ior for m in scene.materials]
    n = np.array([np.interp(wavelengths, i.wavelengths, i.n) if i else np.zeros(3) for i in iors]).reshape(-1, 3)
    k = np.array([np.interp(wavelengths, i.wavelengths, i.k) if i else np.zeros(3) for i in iors]).reshape(-1, 3)
    weights = np.linalg.inv(to_rgb).T  # XYZ = RGB @ M⁻¹ᵀ
    centres, bands, scale = _bands(scene, wavelengths, False)
    return SpectralSampling(wavelengths, weights, diffuse, normal_incidence_reflectance(n, k), n, k,
                            light_spd, ambient, centres, bands, scale)


def sampling_for(scene: Scene, method: str, keep_spectral: bool = True) -> SpectralSampling:
    """The SpectralSampling of a sampled method (reference, grid, quadrature, rgb); hero uses reference's."""
    if method in ("reference", "hero"):
        return _grid_sampling(scene, REFERENCE_GRID, keep_spectral and method == "reference")
    if method == "grid":
        return _grid_sampling(scene, grid_for_step(scene.render.step_nm), keep_spectral)
    if method == "quadrature":
        return _quadrature_sampling(scene, scene.render.samples)
    if method == "rgb":
        return _rgb_sampling(scene)
    raise ValueError(f"method '{method}' has no spectral sampling")


@dataclass(frozen=True)
class FactorizedTerms:
    """Precomputed output functionals (C = 3 XYZ + B bands) of each spectral product, see shade_factorized."""

    ambient: FloatArray
    diffuse: FloatArray
    diffuse_schlick: FloatArray
    specular: FloatArray
    specular_schlick: FloatArray
    diffuse_fresnel_table: FloatArray
    specular_fresnel_table: FloatArray
    band_centres: FloatArray
    table_error: float


def _fresnel_matrix(cosines: FloatArray, n: FloatArray, k: FloatArray) -> FloatArray:
    """(T, L) exact Fresnel reflectance for every cos θ sample and wavelength."""
    shape = (cosines.size, n.size)
    out = np.empty(shape)
    c, nn, kk = (np.ascontiguousarray(np.broadcast_to(a, shape)).ravel() for a in (cosines[:, None], n, k))
    _fresnel.fresnel_exact_array(c, nn, kk, out.reshape(-1))
    return out


def factorized_terms(scene: Scene, keep_spectral: bool = True) -> FactorizedTerms:
    """Every spectral product's XYZ and band values on the 1 nm grid (the equation is linear in the spectra)."""
    base = _grid_sampling(scene, REFERENCE_GRID, keep_spectral)
    bands = np.zeros((REFERENCE_GRID.size, base.band_centres.size))
    inside = base.bands >= 0
    bands[np.flatnonzero(inside), base.bands[inside]] = base.band_scale[base.bands[inside]]
    functionals = np.concatenate([base.weights, bands], axis=1)
    n_materials, n_lights, n_outputs = base.diffuse.shape[0], base.light_spd.shape[0], functionals.shape[1]
    exact = [m.specular in ("dielectric", "conductor") for m in scene.materials]
    table_size = FRESNEL_TABLE_SIZE if any(exact) else 2
    cosines = np.linspace(0.0, 1.0, table_size)
    tables = np.zeros((2, n_materials, n_lights, table_size, n_outputs))
    table_error = 0.0
    for m, is_exact in enumerate(exact):
        if not is_exact:
            continue
        fresnel = _fresnel_matrix(cosines, base.ior_n[m], base.ior_k[m])
        midpoints = _fresnel_matrix(0.5 * (cosines[1:] + cosines[:-1]), base.ior_n[m], base.ior_k[m])
        table_error = max(table_error, float(np.max(np.abs(0.5 * (fresnel[1:] + fresnel[:-1]) - midpoints))))
        for p in range(n_lights):
            light = base.light_spd[p]
            tables[1, m, p] = (fresnel * light) @ functionals
            tables[0, m, p] = ((1.0 - fresnel) * light * base.diffuse[m]) @ functionals
    schlick = np.array([m.specular == "schlick" for m in scene.materials])[:, None]
    specular_spd = np.where(schlick, base.f0, 1.0)
    products = base.light_spd[None, :, :]
    return FactorizedTerms(
        ambient=(base.ambient_spd * base.diffuse) @ functionals,
        diffuse=(products * base.diffuse[:, None, :]) @ functionals,
        diffuse_schlick=(products * (base.diffuse * (1.0 - base.f0))[:, None, :]) @ functionals,
        specular=(products * specular_spd[:, None, :]) @ functionals,
        specular_schlick=(products * (1.0 - base.f0)[:, None, :]) @ functionals,
        diffuse_fresnel_table=tables[0],
        specular_fresnel_table=tables[1],
        band_centres=base.band_centres,
        table_error=table_error,
    )
