"""Factorized: the equation is linear in the spectra, so each spectral product's XYZ (and bands) is precomputed once
per material and light, and a pixel combines them with its scalar weights."""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .._types import FloatArray
from ..colorimetry import integration_weights
from ..fresnel import fresnel_table, fresnel_table_intervals
from ..grid import REFERENCE_GRID
from ..texture import cached_rank
from .sampling import SpectralSampling, grid_sampling

if TYPE_CHECKING:
    from ..scene import Scene

__all__ = ["FactorizedTerms", "factorized_terms", "output_functionals", "scalar_path_weights", "texture_ranks"]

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
        base, _ = grid_sampling(scene, REFERENCE_GRID, keep_spectral)
    functionals = output_functionals(base)
    n_materials, n_lights, n_outputs = base.diffuse.shape[0], base.light_spd.shape[0], functionals.shape[1]
    exact = [m.exact_fresnel and fresnel_tables for m in scene.materials]
    intervals = fresnel_table_intervals(base.ior_n[exact], base.ior_k[exact]) if any(exact) else 1
    tables = np.zeros((2, n_materials, n_lights, intervals + 1, n_outputs))
    table_error = 0.0
    for m, is_exact in enumerate(exact):
        if not is_exact:
            continue
        fresnel, error = fresnel_table(base.ior_n[m].tobytes(), base.ior_k[m].tobytes(), intervals)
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
            fresnel, _ = fresnel_table(base.ior_n[m].tobytes(), base.ior_k[m].tobytes(), intervals)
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


def texture_ranks(scene: Scene) -> tuple[tuple[int, ...], float]:
    """Per texture the fewest basis functions whose projection error is within ``render.tolerance`` under
    every emitter of the scene (factorized's basis), and the largest of those errors (ΔE2000)."""
    if not scene.textures:
        return (), 0.0
    grid = REFERENCE_GRID
    weights = integration_weights(grid, scene.render.observer, scene.white().on_grid(grid))
    emitters = [(light.spectrum, light.intensity * scene.light_scale) for light in scene.lights]
    emitters += [(scene.ambient.spectrum, scene.ambient.intensity)]
    if scene.render.light_samples:  # the emitters light the textures too (methods.emitters)
        emitters += [(m.emission, m.emission_intensity) for m in scene.materials if m.emits]
    functionals = tuple((spd.on_grid(grid) * intensity)[:, None] * weights for spd, intensity in emitters if intensity > 0.0)
    white = scene.white_xyz()
    key = (scene.render.tolerance, b"".join(f.tobytes() for f in functionals), white.tobytes())
    chosen = [cached_rank(texture, key, functionals, white) for texture in scene.textures]
    return tuple(rank for rank, _ in chosen), max(error for _, error in chosen)
