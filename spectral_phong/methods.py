"""Evaluation methods: the one registry of how a scene's spectra are sampled and shaded.

Each entry of ``METHODS`` is a ``Method``: its spectral sampling (or set-up), the kernel
it runs, its cost model, whether and why it is exact on a scene, whether it yields a
spectral image, and the settings ``auto`` may try. Adding a method means adding one
entry. ``choose_method`` is ``auto``: the cheapest entry whose error bound for the scene
is under ``render.tolerance``.

| method | spectral samples | exact? |
| --- | --- | --- |
| reference | the 1 nm grid, 360–830 nm | ground truth |
| grid | a uniform grid of ``render.step`` nm (spectra hat/point-sampled onto it) | approximate |
| quadrature | per emitter ``render.samples`` nodes for X, Y, Z: Gauss for S·(x̄+ȳ+z̄), moments per channel | approximate |
| hero | ``render.samples`` points per pixel by the visible response, hero + rotations [Wilkie2014] | unbiased, noisy |
| rgb | the three linear-sRGB channels: every spectrum reduced to a triplet first | biased |
| factorized | XYZ (and spectral bands) of each spectral product precomputed on the 1 nm grid | exact (Fresnel: table error) |

Every sampled method (all but factorized) runs on a ``SpectralSampling``: the values of
every spectrum at S samples and an (S, 3) matrix with XYZ = Σ_s I_s M_s.
"""

from __future__ import annotations

import math
import threading
import weakref
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from functools import lru_cache
from types import MappingProxyType
from typing import TYPE_CHECKING, NamedTuple

import colour
import numpy as np
from scipy.linalg import eigh_tridiagonal

from ._jit import in_parallel, serially
from ._kernels import fresnel as _fresnel
from ._kernels import phong as _phong
from ._kernels import texture as _texture
from ._types import FloatArray
from .colorimetry import cmfs_at, delta_e_2000, integration_weights
from .fresnel import fresnel_reflectance, normal_incidence_reflectance, schlick_reflectance
from .geometry import GeometryBuffer, trace
from .grid import REFERENCE_GRID, WavelengthGrid
from .illumination import ShadingConstants

if TYPE_CHECKING:  # the scene is passed in; scene.py validates method names against METHOD_NAMES
    from .scene import Scene
    from .spectra import Spectrum
    from .texture import Texture

__all__ = [
    "FRESNEL_TABLE_ERROR",
    "METHODS",
    "METHOD_NAMES",
    "RGB_WAVELENGTHS_NM",
    "FactorizedTerms",
    "Illumination",
    "Method",
    "EmittedSpectra",
    "SpectralSampling",
    "TextureMaps",
    "choose_method",
    "factorized_terms",
    "emitter_rule",
    "gauss_rule",
    "grid_for_step",
    "hero_cdf",
    "output_functionals",
    "sampling_for",
    "scalar_path_weights",
    "spectra_for",
    "texture_maps",
    "texture_ranks",
]

# Largest interpolation error in F of the exact-Fresnel tables: a highlight of Y ≈ 1 moves by at
# most 1e-4, ΔE2000 ≈ 0.005, a twentieth of auto's default tolerance.
FRESNEL_TABLE_ERROR = 1e-4
_COARSE_TABLE_INTERVALS = 64  # the table whose error sets the interval count of the final one
RGB_WAVELENGTHS_NM = (612.0, 549.0, 465.0)  # where the rgb method reads an IOR (sRGB primaries' dominant λ)
_SRGB = colour.RGB_COLOURSPACES["sRGB"]
_PROBE_SIZE = 24  # pixels per side of the scene probe that auto measures errors on
_PROBE_COSINES = (1.0, 0.5, 0.05)  # angles of incidence at which auto checks Fresnel terms
_DISPERSION_ROWS = 4  # full-resolution image rows through dispersive glass that auto measures adaptive on
_EXACT_FRESNEL_COST = 12.0  # one complex Fresnel evaluation ≈ this many multiply-adds (measured)
_TYPICAL_TABLE_SIZE = 250  # cos θ samples of a table to FRESNEL_TABLE_ERROR (65 for metal:Ag to 281 for metal:Al)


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


class TextureMaps(NamedTuple):
    """Every texture's coefficients, as the kernels read them (_kernels/texture.py): layout (T,
    TEXTURE_COLUMNS) offset, width, height, basis functions used and nearest flag per texture;
    texels (N, K) the coefficients of all their texels, zero past a texture's rank."""

    layout: FloatArray
    texels: FloatArray


class FactorizedTerms(NamedTuple):
    """Precomputed output functionals (C = 3 XYZ + B bands) of each spectral product, as the
    ``shade_factorized`` kernel reads them.

    ambient (M, C) I_a O_d; diffuse (M, P, C) I_p O_d; diffuse_schlick (M, P, C)
    I_p O_d (1 − F0); specular (M, P, C) I_p (constant W) or I_p F0 (Schlick);
    specular_schlick (M, P, C) I_p (1 − F0); diffuse_fresnel_table and
    specular_fresnel_table (M, P, T, C) I_p O_d (1 − F) and I_p F at T uniform samples
    of cos θ in [0, 1] (exact Fresnel); band_centres (B,) nm; table_error the largest
    interpolation error in F of the tables; texture_ambient (T, K, C), texture_diffuse and
    texture_diffuse_schlick (T, K, P, C), texture_diffuse_fresnel_table (T, K, P, T', C) the
    same products with each texture's basis spectrum B_k in place of O_d.
    """

    ambient: FloatArray
    diffuse: FloatArray
    diffuse_schlick: FloatArray
    specular: FloatArray
    specular_schlick: FloatArray
    diffuse_fresnel_table: FloatArray
    specular_fresnel_table: FloatArray
    band_centres: FloatArray
    table_error: float
    texture_ambient: FloatArray
    texture_diffuse: FloatArray
    texture_diffuse_schlick: FloatArray
    texture_diffuse_fresnel_table: FloatArray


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


def _texture_basis(scene: Scene, sample: Callable[[Spectrum], FloatArray], n_samples: int) -> FloatArray:
    """(T, K, S) every texture's basis spectra through ``sample`` (a method's sampling of a spectrum)."""
    textures = scene.textures
    basis = np.zeros((len(textures), max((t.rank for t in textures), default=0), n_samples))
    for t, texture in enumerate(textures):
        for k, spectrum in enumerate(texture.basis):
            basis[t, k] = sample(spectrum)
    return basis


def texture_maps(scene: Scene, ranks: tuple[int, ...] | None = None) -> TextureMaps:
    """The TextureMaps of ``scene``'s textures, each with ``ranks`` basis functions (default: all of them)."""
    textures = scene.textures
    return _texture_maps(textures, ranks or tuple(t.rank for t in textures))


@lru_cache(maxsize=4)
def _texture_maps(textures: tuple[Texture, ...], ranks: tuple[int, ...]) -> TextureMaps:
    """texture_maps, built once: auto's probes and the render share the copy of the texels."""
    layout = np.zeros((len(textures), _texture.TEXTURE_COLUMNS))
    texels = np.zeros((sum(t.shape[0] * t.shape[1] for t in textures), max((t.rank for t in textures), default=0)))
    offset = 0
    for row, texture, rank in zip(layout, textures, ranks, strict=True):
        height, width = texture.shape
        row[_texture.TEXTURE_OFFSET], row[_texture.TEXTURE_WIDTH], row[_texture.TEXTURE_HEIGHT] = offset, width, height
        row[_texture.TEXTURE_RANK], row[_texture.TEXTURE_NEAREST] = rank, float(texture.nearest)
        texels[offset:offset + width * height, :texture.rank] = texture.coefficients.reshape(-1, texture.rank)
        offset += width * height
    return TextureMaps(layout, texels)  # shared, not to be modified (writable: numba types read-only arrays apart)


def texture_ranks(scene: Scene) -> tuple[tuple[int, ...], float]:
    """Per texture the fewest basis functions whose projection error is within ``render.tolerance`` under
    every emitter of the scene (factorized's basis), and the largest of those errors (ΔE2000)."""
    if not scene.textures:
        return (), 0.0
    grid = REFERENCE_GRID
    weights = integration_weights(grid, scene.render.observer, scene.white().on_grid(grid))
    emitters = [(light.spectrum, light.intensity) for light in scene.lights] + [(scene.ambient.spectrum, scene.ambient.intensity)]
    functionals = tuple((spd.on_grid(grid) * intensity)[:, None] * weights for spd, intensity in emitters if intensity > 0.0)
    white = scene.white_xyz()
    key = (scene.render.tolerance, b"".join(f.tobytes() for f in functionals), white.tobytes())
    chosen = [_rank_for(texture, key, functionals, white) for texture in scene.textures]
    return tuple(rank for rank, _ in chosen), max(error for _, error in chosen)


_RANKS: weakref.WeakKeyDictionary[Texture, dict[tuple[float, bytes, bytes], tuple[int, float]]] = weakref.WeakKeyDictionary()


def _rank_for(texture: Texture, key: tuple[float, bytes, bytes], functionals: tuple[FloatArray, ...],
              white: FloatArray) -> tuple[int, float]:
    """Texture.rank_for, once per texture and scene lighting: auto's probes and the render share it."""
    known = _RANKS.setdefault(texture, {})
    if key not in known:
        known[key] = texture.rank_for(key[0], functionals, white)
    return known[key]


def _grid_sampling(scene: Scene, grid: WavelengthGrid, keep_spectral: bool) -> tuple[SpectralSampling, EmittedSpectra]:
    """Every spectrum on a uniform grid; XYZ weights k c̄ Δλ, each channel balanced so that the scene
    white integrates to its 1 nm XYZ on every grid (on a coarse grid the white's own sampling error,
    not the reflectance's, dominated: FL11 at 10 nm, mean ΔE2000 5.0 against 1.3 balanced)."""
    diffuse, f0, n, k = _material_tables(scene, grid)
    light_spd = np.array([light.spectrum.on_grid(grid) * light.intensity for light in scene.lights]).reshape(-1, grid.size)
    white = scene.white().on_grid(grid)
    weights = integration_weights(grid, scene.render.observer, white)
    if grid != REFERENCE_GRID:
        weights = weights * (scene.white_xyz() / (white @ weights))
    centres, bands, scale = _bands(scene, grid.wavelengths, keep_spectral)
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
        _texture_basis(scene, lambda spectrum: spectrum.on_grid(grid), grid.size),
    ), _emitted(scene, lambda spectrum: spectrum.on_grid(grid), grid.size))


def _emitted(scene: Scene, sample: Callable[[Spectrum], FloatArray], n_samples: int) -> EmittedSpectra:
    """The EmittedSpectra of ``scene`` through ``sample`` (a method's sampling of a light's spectrum)."""
    emission = np.zeros((len(scene.materials), n_samples))
    for m, material in enumerate(scene.materials):
        if material.emits:
            emission[m] = sample(material.emission) * material.emission_intensity
    background = scene.background
    return EmittedSpectra(emission, sample(background.spectrum) * background.intensity if background.intensity > 0.0
                          else np.zeros(n_samples))


def _emitters(scene: Scene) -> list[tuple[Spectrum, float]]:
    """Every spectrum that light comes from, with its intensity: the lights, the ambient, then the emitters'
    emission and the background (seen directly, in mirrors or through glass)."""
    emitters = [(light.spectrum, light.intensity) for light in scene.lights] + [(scene.ambient.spectrum, scene.ambient.intensity)]
    emitters += [(m.emission, m.emission_intensity) for m in scene.materials if m.emits]
    if scene.background.intensity > 0.0:
        emitters.append((scene.background.spectrum, scene.background.intensity))
    return emitters


_CENTRE_NM, _HALF_SPAN_NM = 595.0, 235.0  # the 1 nm grid mapped onto t in [-1, 1] for the recurrences


def _orthonormal_polynomials(measure: FloatArray, count: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The recurrence √β_(k+1) q_(k+1) = (t − α_k) q_k − √β_k q_(k−1) of the polynomials orthonormal
    under the discrete measure μ on the 1 nm grid (discretised Stieltjes procedure, [Gautschi2004]
    §2.2.3): (α (count,), √β (count,), q_k at the grid points (L, count))."""
    t = (REFERENCE_GRID.wavelengths - _CENTRE_NM) / _HALF_SPAN_NM
    alphas, roots = np.empty(count), np.empty(count)
    polynomials = np.empty((t.size, count))
    previous, current = np.zeros_like(t), np.full_like(t, 1.0 / np.sqrt(float(measure.sum())))
    for k in range(count):
        polynomials[:, k] = current
        alphas[k] = float(measure @ (t * current**2))
        following = (t - alphas[k]) * current - (roots[k - 1] if k else 0.0) * previous
        roots[k] = np.sqrt(float(measure @ following**2))
        if k + 1 < count:  # the last root is 0 where count is the support's size; its quotient is unused
            previous, current = current, following / roots[k]
    return alphas, roots, polynomials


def gauss_rule(measure: FloatArray, count: int) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Gauss rule of the discrete measure Σ_j μ_j δ(λ − λ_j) on the 1 nm grid: (nodes nm, weights w,
    V with V[k, i] = q_k(λ_i) √w_i, q_k at the grid points (L, count)).

    Golub–Welsch [GolubWelsch1969]: the nodes are the eigenvalues of the Jacobi matrix of μ's
    recurrence, V its eigenvectors (signed so that q_0 > 0), w = μ(total) V[0]². Exact for
    polynomials of degree ≤ 2 count − 1 against μ; ``count`` at most the points where μ > 0.
    """
    alphas, roots, polynomials = _orthonormal_polynomials(measure, count)
    nodes, vectors = eigh_tridiagonal(alphas, roots[:-1])
    vectors = vectors * np.sign(vectors[0])
    return _CENTRE_NM + _HALF_SPAN_NM * nodes, float(measure.sum()) * vectors[0] ** 2, vectors, polynomials


def emitter_rule(emitter: FloatArray, channel_weights: FloatArray, count: int) -> tuple[FloatArray, FloatArray]:
    """One emitter's quadrature: up to ``count`` nodes (nm) shared by X, Y and Z, and their (n, 3) weights.

    The nodes are the Gauss rule of the measure S(λ) (x̄ + ȳ + z̄)(λ) (``emitter``: S on the 1 nm
    grid; ``channel_weights``: its (L, 3) k c̄ Δλ). Each channel's weights solve the moment
    conditions Σ_i w_ci q_k(λ_i) = Σ_j S(λ_j) k c̄_c(λ_j) Δλ q_k(λ_j), k < n, so that every
    channel integrates S c̄_c R exactly for each R of degree < n — a constant R, the white's,
    among them. The Gauss rule's discrete orthogonality Σ_i w_i q_k(λ_i) q_l(λ_i) = δ_kl
    makes the solution w_c = w ⊙ (Q m_c), Q[i, k] = q_k(λ_i) [Gautschi2004, §1.4]: with
    gauss_rule's V, w_c = √w ⊙ (Vᵀ m_c).
    """
    channel_measures = emitter[:, None] * channel_weights
    measure = channel_measures.sum(axis=1)
    count = min(count, int(np.count_nonzero(measure > 0.0)))
    if count == 0:
        return np.empty(0), np.empty((0, 3))
    nodes, weights, vectors, polynomials = gauss_rule(measure, count)
    moments = polynomials.T @ channel_measures  # (n, 3): Σ_j μ_c(λ_j) q_k(λ_j)
    return nodes, np.sqrt(weights)[:, None] * (vectors.T @ moments)


def composite_rule(emitter: FloatArray, channel_weights: FloatArray, count: int,
                   breakpoints: tuple[float, ...] = ()) -> tuple[FloatArray, FloatArray]:
    """emitter_rule on each interval between ``breakpoints`` (nm, where a reflectance's data ends and
    it drops to 0), ``count`` nodes dealt by each interval's share of the measure, at least one to
    each interval it reaches: a polynomial rule across such a jump errs at every node count (D65
    on the ColorChecker, which ends at 380 and 780 nm: largest ΔE2000 0.19 at 32 nodes, 0.10 split)."""
    wavelengths = REFERENCE_GRID.wavelengths
    edges = [wavelengths[0] - 1.0, *sorted(breakpoints), wavelengths[-1] + 1.0]  # intervals [low, high)
    intervals = [(wavelengths >= low) & (wavelengths < high) for low, high in zip(edges, edges[1:], strict=False)]
    masses = np.array([float((emitter * channel_weights.sum(axis=1))[inside].sum()) for inside in intervals])
    if not masses.sum() > 0.0:
        return np.empty(0), np.empty((0, 3))
    counts = np.where(masses > 0.0, np.maximum(1, np.round(count * masses / masses.sum())), 0).astype(int)
    rules = [emitter_rule(emitter * inside, channel_weights, int(n)) for inside, n in zip(intervals, counts, strict=True) if n]
    return np.concatenate([nodes for nodes, _ in rules]), np.concatenate([weights for _, weights in rules])


def _reflectance_breakpoints(scene: Scene) -> tuple[float, ...]:
    """Where a material's tabulated reflectance ends inside the 1 nm grid (beyond it, it is 0): half
    a step outside its first and last samples, so that each interval holds whole data."""
    half = REFERENCE_GRID.step_nm / 2.0
    inner = {float(end) for m in scene.materials for reflectance in m.reflectances if reflectance.wavelengths.size
             for end in (reflectance.wavelengths[0] - half, reflectance.wavelengths[-1] + half)}
    return tuple(sorted(end for end in inner if REFERENCE_GRID.start_nm < end < REFERENCE_GRID.stop_nm))


def _quadrature_sampling(scene: Scene, keep_spectral: bool) -> tuple[SpectralSampling, EmittedSpectra]:
    """Per emitter (each light, the ambient) about ``render.samples`` nodes of composite_rule, plus a
    node at every emission line; white-balanced so that the scene white is exact in X, Y and Z."""
    grid, observer, count = REFERENCE_GRID, scene.render.observer, scene.render.samples
    channel_weights = integration_weights(grid, observer, scene.white().on_grid(grid))
    emitters = _emitters(scene)
    breakpoints = _reflectance_breakpoints(scene)
    blocks = [composite_rule(spd.at(grid.wavelengths) * (intensity > 0.0), channel_weights, count, breakpoints)
              for spd, intensity in emitters]
    line_nm = np.unique(np.concatenate([spd.lines_nm for spd, _ in emitters] + [np.empty(0)]))
    # A line of power P at λ: P k c̄(λ), k the weights' normalisation (their ȳ over the CMF's ȳ Δλ).
    k = channel_weights[:, 1].sum() / (cmfs_at(grid.wavelengths, observer)[:, 1] * grid.step_nm).sum()
    wavelengths = np.concatenate([nodes for nodes, _ in blocks] + [line_nm])
    weights = np.concatenate([block for _, block in blocks] + [k * cmfs_at(line_nm, observer)])
    first = np.cumsum([0] + [nodes.size for nodes, _ in blocks])

    def emitter_values(index: int, spd: Spectrum, intensity: float) -> FloatArray:
        """The emitter's row: its intensity on its own nodes (S is in their weights), its lines' powers."""
        values = np.zeros(wavelengths.size)
        values[first[index]:first[index + 1]] = intensity
        for position, power in zip(spd.lines_nm, spd.line_powers, strict=True):
            values[first[-1] + int(np.searchsorted(line_nm, position))] += power * intensity
        return values

    n_lights = len(scene.lights)
    light_spd = np.array([emitter_values(p, s, i) for p, (s, i) in enumerate(emitters[:n_lights])]).reshape(-1, wavelengths.size)
    ambient_spd = emitter_values(n_lights, *emitters[n_lights])
    emission = np.zeros((len(scene.materials), wavelengths.size))
    emitter = n_lights + 1
    for m, material in enumerate(scene.materials):
        if material.emits:
            emission[m] = emitter_values(emitter, material.emission, material.emission_intensity)
            emitter += 1
    background = emitter_values(emitter, *emitters[emitter]) if emitter < len(emitters) else np.zeros(wavelengths.size)
    # The white's own nodes integrate it exactly; balancing X, Y, Z removes what lines and a white
    # that is not an emitter (render.white) leave.
    white = scene.white()
    white_rule = composite_rule(white.at(grid.wavelengths), channel_weights, count, breakpoints)
    white_lines = k * cmfs_at(white.lines_nm, observer).T @ white.line_powers
    weights = weights * (scene.white_xyz() / (white_rule[1].sum(axis=0) + white_lines))
    diffuse = np.array([m.diffuse.at(wavelengths) for m in scene.materials]).reshape(-1, wavelengths.size)
    iors = [m.ior for m in scene.materials]
    n = np.array([np.interp(wavelengths, i.wavelengths, i.n) if i else np.zeros(wavelengths.size) for i in iors]).reshape(
        -1, wavelengths.size
    )
    k_ext = np.array([np.interp(wavelengths, i.wavelengths, i.k) if i else np.zeros(wavelengths.size) for i in iors]).reshape(
        -1, wavelengths.size
    )
    centres, bands, scale = _bands(scene, wavelengths, False)
    return SpectralSampling(
        wavelengths, weights, diffuse, normal_incidence_reflectance(n, k_ext), n, k_ext, light_spd, ambient_spd, centres, bands, scale,
        _texture_basis(scene, lambda spectrum: spectrum.at(wavelengths), wavelengths.size),
    ), EmittedSpectra(emission, background)


def quadrature_samples(scene: Scene) -> int:
    """Spectral samples of the quadrature method on ``scene``: its nodes of every emitter and its lines."""
    return sampling_for(scene, "quadrature").wavelengths.size


def _rgb_sampling(scene: Scene, keep_spectral: bool) -> tuple[SpectralSampling, EmittedSpectra]:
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
    def reflectance_rgb(spectrum):  # type: ignore[no-untyped-def]
        return (spectrum.on_grid(grid) @ reflectance_weights) @ to_rgb.T

    diffuse = np.array([reflectance_rgb(m.diffuse) for m in scene.materials]).reshape(-1, 3)
    wavelengths = np.array(RGB_WAVELENGTHS_NM)
    iors = [m.ior for m in scene.materials]
    n = np.array([np.interp(wavelengths, i.wavelengths, i.n) if i else np.zeros(3) for i in iors]).reshape(-1, 3)
    k = np.array([np.interp(wavelengths, i.wavelengths, i.k) if i else np.zeros(3) for i in iors]).reshape(-1, 3)
    weights = np.linalg.inv(to_rgb).T  # XYZ = RGB @ M⁻¹ᵀ
    centres, bands, scale = _bands(scene, wavelengths, False)
    return SpectralSampling(
        wavelengths, weights, diffuse, normal_incidence_reflectance(n, k), n, k, light_spd, ambient, centres, bands, scale,
        _texture_basis(scene, reflectance_rgb, 3),
    ), _emitted(scene, light_rgb, 3)


@lru_cache(maxsize=64)
def _fresnel_table(n_bytes: bytes, k_bytes: bytes, intervals: int) -> tuple[FloatArray, float]:
    """(T, L) exact Fresnel reflectance at T = intervals + 1 uniform cos θ in [0, 1] for the IOR n + ik
    given by its bytes (cached: auto's probes and the render share it), and the table's error bound.

    Linear interpolation errs by h² F''/8 between samples, which the second differences give:
    max |Δ²F| / 8 undershoots the error at the midpoints (measured densely on every library IOR)
    by at most 6% at 64 intervals and 2% from 256, hence the margin of 1.1.
    """
    n, k = np.frombuffer(n_bytes), np.frombuffer(k_bytes)
    shape = (intervals + 1, n.size)
    table = np.empty(shape)
    cosines = np.linspace(0.0, 1.0, intervals + 1)[:, None]
    c, nn, kk = (np.ascontiguousarray(np.broadcast_to(a, shape)).ravel() for a in (cosines, n, k))
    in_parallel(_fresnel.fresnel_exact_array, c, nn, kk, table.reshape(-1))
    error = 1.1 * float(np.max(np.abs(table[2:] - 2.0 * table[1:-1] + table[:-2]))) / 8.0
    table.setflags(write=False)
    return table, error


def fresnel_table_intervals(ior_n: FloatArray, ior_k: FloatArray) -> int:
    """Uniform cos θ intervals for an exact-Fresnel table of every (n, k) row to FRESNEL_TABLE_ERROR:
    the error falls as 1/intervals², from that of a coarse table, checked on the table chosen."""
    intervals, worst = _COARSE_TABLE_INTERVALS, 0
    while True:
        errors = [_fresnel_table(n.tobytes(), k.tobytes(), intervals)[1] for n, k in zip(ior_n, ior_k, strict=True)]
        worst = int(np.argmax(errors))
        if errors[worst] <= FRESNEL_TABLE_ERROR:
            return intervals
        intervals = math.ceil(intervals * 1.02 * math.sqrt(errors[worst] / FRESNEL_TABLE_ERROR))
        ior_n, ior_k = ior_n[worst:worst + 1], ior_k[worst:worst + 1]  # the others' errors only fall


def output_functionals(base: SpectralSampling) -> FloatArray:
    """(S, C) factorized's C = 3 + B outputs as weights on ``base``'s samples: its XYZ weights, then each band's average."""
    bands = np.zeros((base.wavelengths.size, base.band_centres.size))
    inside = base.bands >= 0
    bands[np.flatnonzero(inside), base.bands[inside]] = base.band_scale[base.bands[inside]]
    return np.concatenate([base.cmf_weights, bands], axis=1)


def scalar_path_weights(scene: Scene) -> str:
    """Why some path of ``scene`` carries a weight that varies with λ, so that factorized's products cannot describe
    it ("" where every weight is a scalar: mirrors of constant W, glass of constant n without absorption)."""
    for material in scene.materials:
        if material.k_r > 0.0 and material.specular != "constant":
            return f"the mirror '{material.name}' is weighted by F(θ, λ)"
        if material.dispersive:
            return f"the dielectric '{material.name}' disperses"
        if material.k_t > 0.0 and material.absorption is not None:
            return f"the dielectric '{material.name}' absorbs by wavelength"
    return ""


def factorized_terms(scene: Scene, keep_spectral: bool = True, base: SpectralSampling | None = None,
                     fresnel_tables: bool = True) -> FactorizedTerms:
    """Every spectral product's XYZ and band values on the 1 nm grid, or summed over the samples of
    ``base`` with its weights (the equation is linear in the spectra). Without ``fresnel_tables`` the exact-Fresnel
    tables are left zero (for a caller that samples exact Fresnel itself)."""
    if base is None:
        base, _ = _grid_sampling(scene, REFERENCE_GRID, keep_spectral)
    functionals = output_functionals(base)
    n_materials, n_lights, n_outputs = base.diffuse.shape[0], base.light_spd.shape[0], functionals.shape[1]
    exact = [m.exact_fresnel and fresnel_tables for m in scene.materials]
    intervals = fresnel_table_intervals(base.ior_n[exact], base.ior_k[exact]) if any(exact) else 1
    tables = np.zeros((2, n_materials, n_lights, intervals + 1, n_outputs))
    table_error = 0.0
    for m, is_exact in enumerate(exact):
        if not is_exact:
            continue
        fresnel, error = _fresnel_table(base.ior_n[m].tobytes(), base.ior_k[m].tobytes(), intervals)
        table_error = max(table_error, error)
        for p in range(n_lights):
            light = base.light_spd[p]
            tables[1, m, p] = (fresnel * light) @ functionals
            tables[0, m, p] = ((1.0 - fresnel) * light * base.diffuse[m]) @ functionals
    schlick = np.array([m.specular == "schlick" for m in scene.materials])[:, None]
    specular_spd = np.where(schlick, base.f0, 1.0)
    products = base.light_spd[None, :, :]
    textured = [m for m, material in enumerate(scene.materials) if material.texture is not None]
    basis = base.texture_basis  # (T, K, S)
    body = (1.0 - base.f0[textured])[:, None, :] * basis  # B_k (1 − F0) of each texture's material
    texture_tables = np.zeros((*basis.shape[:2], n_lights, tables.shape[3] if any(exact) else 1, n_outputs))
    for t, m in enumerate(textured):
        if exact[m] and scene.materials[m].diffuse_fresnel:
            fresnel, _ = _fresnel_table(base.ior_n[m].tobytes(), base.ior_k[m].tobytes(), intervals)
            for p in range(n_lights):
                texture_tables[t, :, p] = np.einsum("ts,ks,sc->ktc", 1.0 - fresnel, basis[t] * base.light_spd[p], functionals)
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
        texture_ambient=(base.ambient_spd * basis) @ functionals,
        texture_diffuse=(products[None] * basis[:, :, None, :]) @ functionals,
        texture_diffuse_schlick=(products[None] * body[:, :, None, :]) @ functionals,
        texture_diffuse_fresnel_table=texture_tables,
    )


# ------------------------------------------------------------ illumination ---


@dataclass
class Illumination:
    """One render's set-up of a method: its kernel inputs, and the call that shades a geometry buffer.

    band_centres (B,) nm of the spectral image it yields; n_wavelengths the spectral samples
    it evaluates per pixel; maps the textures' coefficients, with texture_error (ΔE2000) the
    largest error of their projection on the basis functions used (0: all of them). Kernels
    get the named tuples as plain tuples (numba types a plain
    tuple in C, a named one in Python: a microsecond each, per band) and unpack them under the
    field names, which tests/test_layers.py checks.
    """

    constants: ShadingConstants
    band_centres: FloatArray
    n_wavelengths: int
    maps: TextureMaps = field(kw_only=True)
    texture_error: float = field(kw_only=True, default=0.0)

    def illuminate(self, geometry: GeometryBuffer, pixel_offset: int, xyz_out: FloatArray, spectral_out: np.ndarray,
                   parallel: bool = True) -> None:
        """XYZ (N, 3) and float32 spectral bands (N, B) of the N points of ``geometry``; ``pixel_offset``
        is the index of its first point in the image (it seeds per-pixel random numbers). On every worker
        thread, or (``parallel`` False) on this one: safe to call from several threads at once."""
        raise NotImplementedError


@dataclass
class SampledIllumination(Illumination):
    """shade_sampled on a SpectralSampling, or shade_hero where hero_samples > 0 (that many per pixel)."""

    sampling: SpectralSampling = field(kw_only=True)
    hero_samples: int = field(kw_only=True, default=0)
    hero_cdf: FloatArray = field(kw_only=True, default_factory=lambda: np.empty(0))
    seed: int = field(kw_only=True, default=0)

    def illuminate(self, geometry: GeometryBuffer, pixel_offset: int, xyz_out: FloatArray, spectral_out: np.ndarray,
                   parallel: bool = True) -> None:
        run = in_parallel if parallel else serially
        textured = self.maps.layout.shape[0] > 0
        if self.hero_samples:
            run(_phong.shade_hero_textured if textured else _phong.shade_hero, tuple(geometry), self._constants, self._sampling,
                self._maps, self.hero_samples, self.hero_cdf, self.seed, pixel_offset, xyz_out)
        else:
            run(_phong.shade_sampled_textured if textured else _phong.shade_sampled, tuple(geometry), self._constants,
                self._sampling, self._maps, xyz_out, spectral_out)

    def __post_init__(self) -> None:
        self._constants, self._sampling, self._maps = tuple(self.constants), tuple(self.sampling), tuple(self.maps)


@dataclass
class FactorizedIllumination(Illumination):
    """shade_factorized on FactorizedTerms: one output row of C = 3 + B functionals per point."""

    terms: FactorizedTerms = field(kw_only=True)

    def illuminate(self, geometry: GeometryBuffer, pixel_offset: int, xyz_out: FloatArray, spectral_out: np.ndarray,
                   parallel: bool = True) -> None:
        n_points, n_bands = geometry.material_id.shape[0], self.band_centres.size
        run = in_parallel if parallel else serially
        textured = self.maps.layout.shape[0] > 0
        if n_bands == 0:
            run(_phong.shade_factorized, tuple(geometry), self._constants, self._terms, self._maps, xyz_out)
            if textured:
                run(_phong.shade_factorized_textures, tuple(geometry), self._constants, self._terms, self._maps, xyz_out)
            return
        scratch = getattr(self._scratch, "rows", np.empty((0, 0)))  # reused per thread: fresh pages cost more than shading
        if scratch.shape[0] < n_points:
            scratch = self._scratch.rows = np.empty((n_points, 3 + n_bands))
        out = scratch[:n_points]
        run(_phong.shade_factorized, tuple(geometry), self._constants, self._terms, self._maps, out)
        if textured:
            run(_phong.shade_factorized_textures, tuple(geometry), self._constants, self._terms, self._maps, out)
        xyz_out[:], spectral_out[:] = out[:, :3], out[:, 3:]

    def __post_init__(self) -> None:
        self._constants, self._terms, self._maps = tuple(self.constants), tuple(self.terms), tuple(self.maps)
        self._scratch = threading.local()

    def __getstate__(self) -> dict[str, object]:  # sent to a cluster's workers: the per-thread scratch stays
        return {name: value for name, value in self.__dict__.items() if name != "_scratch"}

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._scratch = threading.local()


# ---------------------------------------------------------------- registry ---


@dataclass(frozen=True)
class Method:
    """One evaluation method.

    name, summary : its name and one line on what it does.
    spectral_image : whether it can yield a spectral image.
    samples : spectral samples per pixel it evaluates on a scene.
    label_of : its name with the settings it runs at on a scene (None: the name alone).
    cost : estimated operations of its illumination pass (and set-up) on a scene.
    exact_on : why it is exact on a scene, or None where its error must be measured.
    auto_settings : the render settings ``auto`` may try it at; empty: never a candidate.
    sampling : its SpectralSampling of a scene (keep_spectral: with spectral bands) and the
        EmittedSpectra that recursion adds, for the sampled methods; None for factorized.
    hero : whether the sampling is drawn per pixel, ``render.samples`` hero wavelengths.
    tuned_by : the RenderSettings field that sets its accuracy (grid: step_nm; quadrature, hero:
        samples), or "" where none does.
    refines_dispersion : whether it follows a dispersive refraction's wavelengths on the 1 nm grid
        (adaptive): auto's only approximate candidate where a dielectric disperses, and no
        candidate elsewhere (there it is grid).
    """

    name: str
    summary: str
    spectral_image: bool
    samples: Callable[[Scene], int]
    auto_settings: tuple[Mapping[str, float], ...]
    label_of: Callable[[Scene], str] | None = None
    sampling: Callable[[Scene, bool], tuple[SpectralSampling, EmittedSpectra]] | None = None
    hero: bool = False
    exact_on: Callable[[Scene], str | None] = lambda scene: None
    tuned_by: str = ""
    refines_dispersion: bool = False

    def label(self, scene: Scene) -> str:
        """The method and its settings on ``scene``, e.g. "grid (step 10 nm)"."""
        return self.label_of(scene) if self.label_of is not None else self.name

    def cost(self, scene: Scene) -> float:
        """Operations of the illumination pass: pixels × samples × (4 + 2 per light, × the exact-Fresnel
        cost where one is used); factorized: pixels × outputs × (1 + 2 per light) plus its set-up."""
        settings = scene.render
        pixels = settings.width * settings.height * settings.samples_per_pixel
        lights = len(scene.lights)
        exact = _has_exact_fresnel(scene)
        if self.sampling is None:
            outputs = 3 + _band_count(scene)
            table = _TYPICAL_TABLE_SIZE * (_EXACT_FRESNEL_COST + outputs) if exact else 0
            setup = max(1, len(scene.materials)) * max(1, lights) * REFERENCE_GRID.size * (5 * outputs + table)
            return pixels * outputs * (1 + 2 * lights) + setup
        fresnel = _EXACT_FRESNEL_COST if exact else 1.0
        return pixels * self.samples(scene) * (4 + 2 * lights * fresnel)

    def prepare_probe(self, scene: Scene) -> Illumination:
        """The set-up of one of auto's probe renders, to XYZ. Where factorized is exact on ``scene``, a
        sampled method's sum is evaluated through the factorized terms of its own sampling: the same
        sum in another order (equal to float rounding), and no sampled kernel is compiled just to be
        ruled out."""
        if self.sampling is None or self.hero or _factorized_exactness(scene) is None:
            return self.prepare(scene, False)
        sampling, _ = self.sampling(scene, False)
        terms = factorized_terms(scene, False, sampling)
        return FactorizedIllumination(ShadingConstants.of(scene.materials, scene.lights), terms.band_centres,
                                      sampling.wavelengths.size, terms=terms, maps=texture_maps(scene))

    def prepare(self, scene: Scene, keep_spectral: bool) -> Illumination:
        """The set-up of one render of ``scene`` (keep_spectral: with its spectral image, where it has one)."""
        constants = ShadingConstants.of(scene.materials, scene.lights)
        keep = keep_spectral and self.spectral_image
        if self.sampling is None:
            terms = factorized_terms(scene, keep)
            ranks, error = texture_ranks(scene)
            return FactorizedIllumination(constants, terms.band_centres, self.samples(scene), terms=terms,
                                          maps=texture_maps(scene, ranks), texture_error=error)
        sampling, _ = self.sampling(scene, keep)
        hero_samples = scene.render.samples if self.hero else 0
        cdf = hero_cdf(sampling.wavelengths) if self.hero else np.empty(0)
        return SampledIllumination(
            constants,
            sampling.band_centres,
            2 * hero_samples or sampling.wavelengths.size,  # hero blends two neighbouring samples per point
            sampling=sampling,
            hero_samples=hero_samples,
            hero_cdf=cdf,
            seed=scene.render.seed,
            maps=texture_maps(scene),
        )


def hero_pdf(wavelengths: FloatArray) -> FloatArray:
    """The pdf over the samples that hero draws its wavelengths from: pbrt-v4's visible-wavelength
    density ∝ 1 / cosh²(0.0072 (λ − 538 nm)) [Pharr2023] §4.6.4, normalised on the samples.

    Smooth and broad, it keeps the stratified rotation's advantage on smooth spectra: mean
    ΔE2000 of the ColorChecker at 16 samples, uniform → this density (→ with shade_hero's
    interpolation between samples): D65 0.42 → 0.29 (→ 0.16), FL11 21.7 → 9.5 (→ 8.4; its
    lines call for a grid or quadrature). Densities weighted by the lamps did better under FL11
    and worse under every smooth lamp, so are not used.
    """
    density = 1.0 / np.cosh(0.0072 * (wavelengths - 538.0)) ** 2
    return density / density.sum()


def hero_cdf(wavelengths: FloatArray) -> FloatArray:
    """The cumulative hero_pdf over the samples, ending at exactly 1: what shade_hero inverts."""
    cdf = np.cumsum(hero_pdf(wavelengths))
    return cdf / cdf[-1]


def _has_exact_fresnel(scene: Scene) -> bool:
    return any(m.exact_fresnel for m in scene.materials)


def _band_count(scene: Scene) -> int:
    settings = scene.render
    span = settings.spectral_range_nm[1] - settings.spectral_range_nm[0]
    return int(span / settings.spectral_step_nm + 1) if settings.spectral_step_nm else 0


def _reference_sampling(scene: Scene, keep_spectral: bool) -> tuple[SpectralSampling, EmittedSpectra]:
    return _grid_sampling(scene, REFERENCE_GRID, keep_spectral)


def disperses(scene: Scene) -> bool:
    """Whether a dielectric of ``scene`` has an n that varies with λ."""
    return any(m.dispersive for m in scene.materials)


def adaptive_nodes(scene: Scene) -> np.ndarray:
    """The 1 nm samples (indices into REFERENCE_GRID) that adaptive's shared paths are traced at: every
    render.step nm, rounded to whole nm, and the grid's last."""
    step = max(1, round(scene.render.step_nm))
    return np.unique(np.r_[np.arange(0, REFERENCE_GRID.size, step), REFERENCE_GRID.size - 1])


def _adaptive_samples(scene: Scene) -> int:
    """Samples a pixel of adaptive evaluates: its coarse nodes, and where glass disperses the 1 nm paths of one split
    (every render.dispersion_step nm, and a third as many again for the bisections)."""
    if not disperses(scene):
        return grid_for_step(scene.render.step_nm).size
    return adaptive_nodes(scene).size + (4 * REFERENCE_GRID.size) // (3 * scene.render.dispersion_step_nm)


def _adaptive_sampling(scene: Scene, keep_spectral: bool) -> tuple[SpectralSampling, EmittedSpectra]:
    """The reference grid's, where glass disperses (its coarse nodes and 1 nm paths index it); else grid's."""
    if disperses(scene):
        return _reference_sampling(scene, keep_spectral)
    return _grid_sampling(scene, grid_for_step(scene.render.step_nm), keep_spectral)


def _factorized_exactness(scene: Scene) -> str | None:
    if _has_exact_fresnel(scene) or (scene.recursive and scalar_path_weights(scene)):
        return None
    if scene.recursive and not scene.textures:
        return "exact: every path weight is a scalar, so each path node's XYZ of spectral products is summed with it"
    if not scene.textures:
        return "exact: XYZ of each spectral product precomputed"
    ranks, error = texture_ranks(scene)
    return (f"exact but for the textures' projection on {', '.join(map(str, ranks))} basis spectra "
            f"(ΔE2000 ≤ {error:.2g} on their texels, within the tolerance)")


_METHOD_LIST = (
    Method(
        "reference",
        "per-pixel, per-λ Phong on the 1 nm grid, then CMF contraction",
        True,
        samples=lambda scene: REFERENCE_GRID.size,
        auto_settings=({},),
        sampling=_reference_sampling,
        exact_on=lambda scene: "exact on the 1 nm grid",
    ),
    Method(
        "grid",
        "the same on a uniform render.step nm grid from 360 nm (lines kept as hats)",
        True,
        samples=lambda scene: grid_for_step(scene.render.step_nm).size,
        label_of=lambda scene: f"grid (step {scene.render.step_nm:g} nm)",
        auto_settings=tuple({"step_nm": step} for step in (40.0, 20.0, 10.0, 5.0, 2.0)),
        sampling=lambda scene, keep: _grid_sampling(scene, grid_for_step(scene.render.step_nm), keep),
        tuned_by="step_nm",
    ),
    Method(
        "adaptive",
        "grid at render.step on the shared paths; a dispersive refraction's 1 nm paths traced every "
        "render.dispersion_step nm, bisected where their path changes, interpolated where it does not",
        True,
        samples=_adaptive_samples,
        label_of=lambda scene: f"adaptive (step {max(1, round(scene.render.step_nm))} nm, dispersion every "
                               f"{scene.render.dispersion_step_nm} nm)" if disperses(scene) else
                               f"adaptive (grid, step {scene.render.step_nm:g} nm)",
        auto_settings=tuple({"step_nm": step, "dispersion_step_nm": stride} for step in (10.0, 5.0, 2.0)
                            for stride in (32, 16, 8, 4)),
        sampling=_adaptive_sampling,
        tuned_by="dispersion_step_nm",
        refines_dispersion=True,
    ),
    Method(
        "quadrature",
        "per emitter render.samples nodes shared by X, Y, Z (Gauss for S·(x̄+ȳ+z̄), moments per channel), plus every line",
        False,
        samples=quadrature_samples,
        label_of=lambda scene: f"quadrature ({scene.render.samples} nodes per emitter)",
        auto_settings=tuple({"samples": count} for count in (2, 3, 4, 6, 8, 12, 16, 24, 32)),
        sampling=_quadrature_sampling,
        tuned_by="samples",
    ),
    # hero is never a candidate of auto: its per-pixel error is random, and its maximum over
    # an image grows with the pixel count, so no bound measured on a probe holds.
    Method(
        "hero",
        "render.samples points per pixel by the visible response (hero and rotations), each blending two 1 nm samples",
        False,
        samples=lambda scene: 2 * scene.render.samples,
        label_of=lambda scene: f"hero ({scene.render.samples} samples)",
        auto_settings=(),
        sampling=lambda scene, keep: _reference_sampling(scene, False),
        hero=True,
        tuned_by="samples",
    ),
    Method(
        "rgb",
        "every spectrum reduced to linear sRGB first, triplets multiplied",
        False,
        samples=lambda scene: 3,
        auto_settings=({},),
        sampling=_rgb_sampling,
    ),
    Method(
        "factorized",
        "XYZ and bands of each spectral product precomputed, combined per pixel with scalar weights",
        True,
        samples=lambda scene: REFERENCE_GRID.size,
        auto_settings=({},),
        exact_on=_factorized_exactness,
    ),
)
METHODS: Mapping[str, Method] = MappingProxyType({method.name: method for method in _METHOD_LIST})
METHOD_NAMES = ("auto", *METHODS)  # what render.method and --method accept


def sampling_for(scene: Scene, method: str, keep_spectral: bool = True) -> SpectralSampling:
    """The SpectralSampling of a sampled method on ``scene`` (hero: the reference grid's, without bands)."""
    return spectra_for(scene, method, keep_spectral)[0]


def spectra_for(scene: Scene, method: str, keep_spectral: bool = True) -> tuple[SpectralSampling, EmittedSpectra]:
    """sampling_for with the EmittedSpectra that recursion adds, sampled alike."""
    sampling = METHODS[method].sampling
    if sampling is None:
        raise ValueError(f"method '{method}' has no spectral sampling")
    return sampling(scene, keep_spectral and METHODS[method].spectral_image)


# -------------------------------------------------------------------- auto ---


def _with_render(scene: Scene, **changes: float) -> Scene:
    return replace(scene, render=replace(scene.render, **changes))


def _probe_scene(scene: Scene) -> Scene:
    return _with_render(scene, width=_PROBE_SIZE, height=_PROBE_SIZE, samples_per_pixel=1)


def _single_ray(scene: Scene) -> Scene:
    return _with_render(scene, samples_per_pixel=1)


def dispersion_rows(scene: Scene, count: int = _DISPERSION_ROWS) -> tuple[int, ...]:
    """Up to ``count`` image rows, spread evenly over those (of every 64th of the height) where a camera ray meets
    a dispersive dielectric first: where a dispersive refraction's fringes are, at the image's own resolution."""
    settings = scene.render
    glass = [m for m, material in enumerate(scene.materials) if material.dispersive]
    hit = [row for row in range(0, settings.height, max(1, settings.height // 64))
           if np.isin(trace(scene.camera, scene.objects, scene.lights, settings.width, settings.height, (row, row + 1),
                            scene.triangle_soup, uv_repeat=scene.uv_repeat).material_id, glass).any()]
    if not hit:
        return ()
    return tuple(int(hit[i]) for i in np.unique(np.linspace(0, len(hit) - 1, count).round().astype(int)))


def _term_xyz(scene: Scene, spectra: tuple[SpectralSampling, EmittedSpectra]) -> FloatArray:
    """XYZ of each pure term at full weight: ambient, per light the diffuse and the specular lobe at a few θ,
    each emission and the background."""
    sampling, emitted = spectra
    terms = []
    for m, material in enumerate(scene.materials):
        terms.append(material.k_a * (sampling.ambient_spd * sampling.diffuse[m]) @ sampling.cmf_weights)
        for p in range(sampling.light_spd.shape[0]):
            light = sampling.light_spd[p]
            terms.append(material.k_d * (light * sampling.diffuse[m]) @ sampling.cmf_weights)
            for cosine in _PROBE_COSINES:
                if material.specular == "constant":
                    fresnel = np.ones_like(light)
                elif material.specular == "schlick":
                    fresnel = schlick_reflectance(cosine, sampling.ior_n[m], sampling.ior_k[m])
                else:
                    fresnel = fresnel_reflectance(cosine, sampling.ior_n[m], sampling.ior_k[m])
                terms.append(material.k_s * (light * fresnel) @ sampling.cmf_weights)
        if material.emits:
            terms.append(emitted.emission[m] @ sampling.cmf_weights)
    if scene.background.intensity > 0.0:
        terms.append(emitted.background @ sampling.cmf_weights)
    return np.array(terms).reshape(-1, 3)


def choose_method(scene: Scene, spectral: bool, probe: Callable[[Scene, str, tuple[int, ...]], FloatArray]
                  ) -> tuple[Scene, str, str]:
    """``auto``: the cheapest method whose error bound for ``scene`` is under ``render.tolerance``.

    Exact methods (``Method.exact_on``) have bound 0; every other bound is measured: the
    largest ΔE2000 against reference over a 24×24 render of the scene (``probe(scene,
    method, ())`` renders one to XYZ) and, for the sampled methods, over each pure term
    (ambient, each light's diffuse, its lobe at three angles) at full weight. Where a
    dielectric disperses, adaptive is the only approximate candidate, and where it passes the
    probe it is measured on ``dispersion_rows`` of the image too (``probe(scene, method, rows)``). Methods without
    a spectral image are skipped when one is asked for.

    Returns the scene with the chosen method's settings, the method, and why.
    """
    tolerance = scene.render.tolerance
    needs_spectral = spectral and scene.render.spectral_step_nm > 0
    # Where costs tie (rgb and quadrature at 3 samples, quadrature at 12 and a 40 nm grid), the
    # later registry entry is tried first: the sort is stable over the reversed registry.
    # Factorized's products describe a path only where its weights are scalars (scalar_path_weights). A
    # dispersive refraction images fringes as fine as a pixel at every resolution, which the 24×24 probe
    # misses (the glass scene: grid 2 nm measured 0.197 on it and 7.4 at 1 MP), so there the candidates are
    # the exact methods and adaptive, which is measured on full rows through the fringes as well.
    dispersive = disperses(scene)
    options = [
        (method, _with_render(scene, **settings))
        for method in reversed(METHODS.values())
        if (method.spectral_image or not needs_spectral) and (method.sampling is not None or not scalar_path_weights(scene))
        and ((method.refines_dispersion or method.exact_on(scene) is not None) if dispersive else not method.refines_dispersion)
        for settings in method.auto_settings
    ]
    options.sort(key=lambda option: option[0].cost(option[1]))
    reference = METHODS["reference"]
    reference_cost = reference.cost(scene)
    white = scene.white_xyz()
    rejected: list[str] = []
    measured: tuple[FloatArray, FloatArray] | None = None
    rows: tuple[int, ...] = ()
    measured_rows: FloatArray | None = None
    for method, candidate in options:
        label = method.label(candidate)
        cost = method.cost(candidate) / reference_cost
        exact = method.exact_on(candidate)
        if exact is not None:
            reason = _auto_reason(label, exact, cost, rejected)
            if dispersive:
                glass = ", ".join(f"'{m.name}'" for m in scene.materials if m.dispersive)
                reason += f"; of the approximate methods only adaptive is a candidate: the dispersive dielectric {glass} " \
                          f"images fringes finer than the probe"
            return candidate, method.name, reason
        if measured is None:
            measured = (probe(_probe_scene(scene), reference.name, ()),
                        _term_xyz(scene, spectra_for(scene, reference.name, False)))
        errors = [float(np.max(delta_e_2000(probe(_probe_scene(candidate), method.name, ()), measured[0], white)))]
        if method.sampling is not None:
            # factorized's only error is its Fresnel table's, which the probe render checks.
            errors.append(float(np.max(delta_e_2000(_term_xyz(candidate, method.sampling(candidate, False)), measured[1], white))))
        where = "on this scene"
        if method.refines_dispersion and dispersive and max(errors) <= tolerance:  # the rows only where it can still pass
            if measured_rows is None:
                rows = dispersion_rows(scene)
                measured_rows = probe(_single_ray(scene), reference.name, rows) if rows else np.empty((0, 0, 3))
            if rows:
                errors.append(float(np.max(delta_e_2000(probe(_single_ray(candidate), method.name, rows), measured_rows, white))))
                where += f" (and on {len(rows)} full rows through its dispersive glass)"
        error = max(errors)
        if error <= tolerance:
            return candidate, method.name, _auto_reason(label, f"measured ΔE2000 ≤ {error:.3g} {where}", cost, rejected)
        rejected.append(f"{label} ΔE2000 {error:.3g}")
    raise AssertionError("reference is always a candidate")  # pragma: no cover


def _auto_reason(label: str, why: str, cost: float, rejected: list[str]) -> str:
    reason = f"auto: {label}, {why}; est. cost {cost:.3g}× reference"
    if rejected:
        reason += f"; cheaper but over tolerance: {', '.join(rejected)}"
    return reason
