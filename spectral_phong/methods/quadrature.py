"""The quadrature method's rules: per emitter a Gauss rule of S·(x̄ + ȳ + z̄) on the 1 nm grid (Golub–Welsch),
with each channel's weights from its moments, split where a reflectance's data ends."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .._types import FloatArray
from ..colorimetry import cmfs_at, integration_weights
from ..fresnel import normal_incidence_reflectance
from ..grid import REFERENCE_GRID
from .sampling import EmittedSpectra, SpectralSampling, emitter_spectra, output_bands, texture_basis

if TYPE_CHECKING:
    from ..scene import Scene
    from ..spectra import Spectrum

__all__ = ["composite_rule", "emitter_rule", "gauss_rule", "quadrature_sampling", "quadrature_samples"]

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
    from scipy.linalg import eigh_tridiagonal  # scipy.linalg takes a fifth of a second to import: only here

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
    each interval it reaches: a polynomial rule across such a jump errs at every node count (the
    ColorChecker's data ends at 380 and 780 nm)."""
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
    """Where a material's reflectance drops to 0 on the 1 nm grid (its data ends, or its values reach
    0): half a step beyond its last non-zero sample, so that each interval holds whole data. Read off
    the values on the grid alone, so the same function tabulated on any grid gets the same rule."""
    wavelengths, half = REFERENCE_GRID.wavelengths, REFERENCE_GRID.step_nm / 2.0
    inner = set()
    for material in scene.materials:
        for reflectance in material.reflectances:
            support = reflectance.on_grid(REFERENCE_GRID) != 0.0
            inner.update(float(wavelengths[i]) + half for i in np.flatnonzero(support[1:] != support[:-1]))
    return tuple(sorted(inner))


def quadrature_sampling(scene: Scene, keep_spectral: bool) -> tuple[SpectralSampling, EmittedSpectra]:
    """Per emitter (each light, the ambient) about ``render.samples`` nodes of composite_rule, plus a
    node at every emission line; white-balanced so that the scene white is exact in X, Y and Z."""
    grid, observer, count = REFERENCE_GRID, scene.render.observer, scene.render.samples
    channel_weights = integration_weights(grid, observer, scene.white().on_grid(grid))
    emitters = emitter_spectra(scene)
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
    centres, bands, scale = output_bands(scene, wavelengths, False)
    return SpectralSampling(
        wavelengths, weights, diffuse, normal_incidence_reflectance(n, k_ext), n, k_ext, light_spd, ambient_spd, centres, bands, scale,
        texture_basis(scene, lambda spectrum: spectrum.at(wavelengths), wavelengths.size),
    ), EmittedSpectra(emission, background)


def quadrature_samples(scene: Scene) -> int:
    """Spectral samples of the quadrature method on ``scene``: its nodes of every emitter and its lines."""
    return quadrature_sampling(scene, False)[0].wavelengths.size
