"""Spectral samplings: a scene's spectra at a method's S samples, and the XYZ weights that contract them.

Every sampled method (all but factorized) runs on a ``SpectralSampling``: the values of every spectrum at S
samples and an (S, 3) matrix with XYZ = Σ_s I_s M_s. Here: the uniform grids (reference at 1 nm, grid, adaptive's
coarse nodes), rgb's three channels and hero's sampling density; quadrature's rules are in ``quadrature``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .._tables import ILLUMINANTS, stored_array, stored_spectrum
from .._types import FloatArray
from ..colorimetry import integration_weights
from ..fresnel import normal_incidence_reflectance
from ..grid import REFERENCE_GRID, WavelengthGrid

if TYPE_CHECKING:
    from ..scene import Scene
    from ..spectra import Spectrum

__all__ = ["RGB_WAVELENGTHS_NM", "EmittedSpectra", "SpectralSampling", "adaptive_nodes", "adaptive_sampling", "disperses",
           "emitted_spectra", "emitter_spectra", "grid_for_step", "grid_sampling", "hero_cdf", "hero_pdf", "material_tables",
           "output_bands", "reference_sampling", "rgb_sampling", "texture_basis"]

RGB_WAVELENGTHS_NM = (612.0, 549.0, 465.0)  # where the rgb method reads an IOR (sRGB primaries' dominant λ)


class SpectralSampling(NamedTuple):
    """The scene's spectra at S samples, as the ``shade_sampled`` kernel reads them.

    wavelengths (S,) nm; cmf_weights (S, 3) XYZ per unit radiance at each sample;
    diffuse O_d, f0, ior_n, ior_k (M, S) per material; light_spd I_p (P, S) times
    intensity; ambient_spd I_a (S,) times intensity; band_centres (B,) nm of the
    spectral output; bands (S,) int64 band of each sample (-1: none) and band_scale
    (B,) 1 / samples per band; texture_basis (T, K, S) each texture's basis spectra,
    sampled as the diffuse spectra are (zero past a texture's rank).
    """

    wavelengths: FloatArray
    cmf_weights: FloatArray
    diffuse: FloatArray
    f0: FloatArray
    ior_n: FloatArray
    ior_k: FloatArray
    light_spd: FloatArray
    ambient_spd: FloatArray
    band_centres: FloatArray
    bands: np.ndarray
    band_scale: FloatArray
    texture_basis: FloatArray


class EmittedSpectra(NamedTuple):
    """What recursion adds to a SpectralSampling, sampled as its lights are: emission E (M, S) per material
    times its intensity, and the background B (S,) times its (zero where none)."""

    emission: FloatArray
    background: FloatArray


def grid_for_step(step_nm: float) -> WavelengthGrid:
    """The uniform grid from 360 nm with ``step_nm`` that stays inside 360–830 nm."""
    count = int(np.floor((REFERENCE_GRID.stop_nm - REFERENCE_GRID.start_nm) / step_nm + 1e-9))
    return WavelengthGrid(REFERENCE_GRID.start_nm, REFERENCE_GRID.start_nm + count * step_nm, step_nm)


def output_bands(scene: Scene, wavelengths: FloatArray, keep: bool) -> tuple[FloatArray, np.ndarray, FloatArray]:
    """Spectral-output band centres, the band of each sample (-1: none) and each band's scale: 1/count,
    divided by the white's ȳ-weighted mean (Σ W ȳ Δλ / Σ ȳ Δλ), so that the spectral image is relative
    like XYZ: a white diffuser lit by the white has a ȳ-weighted mean of 1, its Y (render.units =
    "absolute": not divided, radiance in the units of the scene's spectra)."""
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
    if scene.render.units == "absolute":
        return centres, band, 1.0 / counts
    white_luminance = scene.white().on_grid(REFERENCE_GRID) @ integration_weights(REFERENCE_GRID, scene.render.observer)[:, 1]
    return centres, band, 1.0 / (counts * white_luminance)


def material_tables(scene: Scene, grid: WavelengthGrid) -> tuple[FloatArray, ...]:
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


def texture_basis(scene: Scene, sample: Callable[[Spectrum], FloatArray], n_samples: int) -> FloatArray:
    """(T, K, S) every texture's basis spectra through ``sample`` (a method's sampling of a spectrum)."""
    textures = scene.textures
    basis = np.zeros((len(textures), max((t.rank for t in textures), default=0), n_samples))
    for t, texture in enumerate(textures):
        for k, spectrum in enumerate(texture.basis):
            basis[t, k] = sample(spectrum)
    return basis


def grid_sampling(scene: Scene, grid: WavelengthGrid, keep_spectral: bool) -> tuple[SpectralSampling, EmittedSpectra]:
    """Every spectrum on a uniform grid; XYZ weights k c̄ Δλ, each channel balanced so that the scene
    white integrates to its 1 nm XYZ on every grid (on a coarse grid the white's own sampling error,
    not the reflectance's, dominates: under a line lamp most of all)."""
    diffuse, f0, n, k = material_tables(scene, grid)
    light_spd = np.array([light.spectrum.on_grid(grid) * (light.intensity * scene.light_scale)
                          for light in scene.lights]).reshape(-1, grid.size)
    white = scene.white().on_grid(grid)
    weights = integration_weights(grid, scene.render.observer, white)
    if grid != REFERENCE_GRID:
        weights = weights * (scene.white_xyz() / (white @ weights))
    centres, bands, scale = output_bands(scene, grid.wavelengths, keep_spectral)
    return (SpectralSampling(
        grid.wavelengths,
        weights,
        diffuse,
        f0,
        n,
        k,
        light_spd,
        scene.ambient.spectrum.on_grid(grid) * scene.ambient.intensity,
        centres,
        bands,
        scale,
        texture_basis(scene, lambda spectrum: spectrum.on_grid(grid), grid.size),
    ), emitted_spectra(scene, lambda spectrum: spectrum.on_grid(grid), grid.size))


def emitted_spectra(scene: Scene, sample: Callable[[Spectrum], FloatArray], n_samples: int) -> EmittedSpectra:
    """The EmittedSpectra of ``scene`` through ``sample`` (a method's sampling of a light's spectrum)."""
    emission = np.zeros((len(scene.materials), n_samples))
    for m, material in enumerate(scene.materials):
        if material.emits:
            emission[m] = sample(material.emission) * material.emission_intensity
    background = scene.background
    return EmittedSpectra(emission, sample(background.spectrum) * background.intensity if background.intensity > 0.0
                          else np.zeros(n_samples))


def emitter_spectra(scene: Scene) -> list[tuple[Spectrum, float]]:
    """Every spectrum that light comes from, with its intensity: the lights, the ambient, then the emitters'
    emission and the background (seen directly, in mirrors or through glass)."""
    emitters = [(light.spectrum, light.intensity * scene.light_scale) for light in scene.lights]
    emitters += [(scene.ambient.spectrum, scene.ambient.intensity)]
    emitters += [(m.emission, m.emission_intensity) for m in scene.materials if m.emits]
    if scene.background.intensity > 0.0:
        emitters.append((scene.background.spectrum, scene.background.intensity))
    return emitters


def rgb_sampling(scene: Scene, keep_spectral: bool) -> tuple[SpectralSampling, EmittedSpectra]:
    """The usual shortcut: lights as the linear sRGB of their XYZ, reflectances as their sRGB under D65."""
    grid = REFERENCE_GRID
    to_rgb = stored_array("srgb.matrix_XYZ_to_RGB")
    xyz_weights = integration_weights(grid, scene.render.observer, scene.white().on_grid(grid))
    d65_values = np.interp(grid.wavelengths, *stored_spectrum(ILLUMINANTS, "D65"), left=0.0, right=0.0)
    reflectance_weights = integration_weights(grid, scene.render.observer, d65_values) * d65_values[:, None]

    def light_rgb(spd):  # type: ignore[no-untyped-def]
        return (spd.on_grid(grid) @ xyz_weights) @ to_rgb.T

    light_spd = np.array([light_rgb(light.spectrum) * (light.intensity * scene.light_scale)
                          for light in scene.lights]).reshape(-1, 3)
    ambient = light_rgb(scene.ambient.spectrum) * scene.ambient.intensity
    def reflectance_rgb(spectrum):  # type: ignore[no-untyped-def]
        return (spectrum.on_grid(grid) @ reflectance_weights) @ to_rgb.T

    diffuse = np.array([reflectance_rgb(m.diffuse) for m in scene.materials]).reshape(-1, 3)
    wavelengths = np.array(RGB_WAVELENGTHS_NM)
    iors = [m.ior for m in scene.materials]
    n = np.array([np.interp(wavelengths, i.wavelengths, i.n) if i else np.zeros(3) for i in iors]).reshape(-1, 3)
    k = np.array([np.interp(wavelengths, i.wavelengths, i.k) if i else np.zeros(3) for i in iors]).reshape(-1, 3)
    weights = np.linalg.inv(to_rgb).T  # XYZ = RGB @ M⁻¹ᵀ
    centres, bands, scale = output_bands(scene, wavelengths, False)
    return SpectralSampling(
        wavelengths, weights, diffuse, normal_incidence_reflectance(n, k), n, k, light_spd, ambient, centres, bands, scale,
        texture_basis(scene, reflectance_rgb, 3),
    ), emitted_spectra(scene, light_rgb, 3)


def hero_pdf(wavelengths: FloatArray) -> FloatArray:
    """The pdf over the samples that hero draws its wavelengths from: pbrt-v4's visible-wavelength
    density ∝ 1 / cosh²(0.0072 (λ − 538 nm)) [Pharr2023] §4.6.4, normalised on the samples.

    Smooth and broad, it keeps the stratified rotation's advantage on smooth spectra, and puts the
    samples where the observer responds; densities weighted by the lamps did better under line
    lamps (which call for a grid or quadrature anyway) and worse under every smooth lamp, so are
    not used. reports/colour_accuracy.md charts hero's errors under each lamp.
    """
    density = 1.0 / np.cosh(0.0072 * (wavelengths - 538.0)) ** 2
    return density / density.sum()


def hero_cdf(wavelengths: FloatArray) -> FloatArray:
    """The cumulative hero_pdf over the samples, ending at exactly 1: what shade_hero inverts."""
    cdf = np.cumsum(hero_pdf(wavelengths))
    return cdf / cdf[-1]


def reference_sampling(scene: Scene, keep_spectral: bool) -> tuple[SpectralSampling, EmittedSpectra]:
    return grid_sampling(scene, REFERENCE_GRID, keep_spectral)


def disperses(scene: Scene) -> bool:
    """Whether a dielectric of ``scene`` has an n that varies with λ."""
    return any(m.dispersive for m in scene.materials)


def adaptive_nodes(scene: Scene) -> np.ndarray:
    """The 1 nm samples (indices into REFERENCE_GRID) that adaptive's shared paths are traced at: every
    render.step nm, rounded to whole nm, and the grid's last."""
    step = max(1, round(scene.render.step_nm))
    return np.unique(np.r_[np.arange(0, REFERENCE_GRID.size, step), REFERENCE_GRID.size - 1])


def adaptive_sampling(scene: Scene, keep_spectral: bool) -> tuple[SpectralSampling, EmittedSpectra]:
    """The reference grid's, where glass disperses (its coarse nodes and 1 nm paths index it); else grid's."""
    if disperses(scene):
        return reference_sampling(scene, keep_spectral)
    return grid_sampling(scene, grid_for_step(scene.render.step_nm), keep_spectral)
