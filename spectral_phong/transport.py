"""Recursion beyond direct light: the set-up of the Whitted kernel (_kernels/transport.py) per method.

A scene with a mirror (``k_r``), a dielectric (``k_t``), an emitter or a background
(``Scene.recursive``) is rendered here: each pixel's path tree is traced per spectral sample
of the chosen method, sharing geometry between samples wherever it does not depend on λ.
What each method's result means then (docs/methods.md, "Recursion"):

| method | on a recursive scene |
| --- | --- |
| reference | exact on the 1 nm grid: every λ follows its own path through dispersive glass |
| grid, quadrature | one path per node, approximate as on direct light (auto measures them) |
| hero | unbiased: secondary wavelengths dropped only where a dispersive refraction is taken |
| rgb | three paths, refracted at the primaries' dominant wavelengths: biased |
| factorized | refused: its precomputed products describe direct light, not spectral path weights |

Every render states the bound of stopping at ``render.max_depth`` and ``render.min_weight``:
the truncated branches' weights times ``radiance_cap``, the largest radiance a ray can carry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ._jit import in_parallel, serially
from ._kernels import transport as _transport
from ._types import FloatArray
from .geometry import _kernel_scene
from .illumination import ShadingConstants
from .methods import METHODS, EmittedSpectra, SampledIllumination, SpectralSampling, hero_pdf, spectra_for, texture_maps
from .schema import SceneError

if TYPE_CHECKING:
    from .scene import Scene

__all__ = ["HERO_POLICIES", "PathConstants", "TransportIllumination", "follow_refraction", "path_constants", "prepare_transport",
           "radiance_cap"]

HERO_POLICIES = {"refraction": _transport.HERO_DROP_ON_REFRACTION, "hit": _transport.HERO_DROP_ON_HIT}
_UNBOUNDED = 1e300  # radiance_cap where no finite bound exists (kept finite so that 0 × cap stays 0)


class PathConstants(NamedTuple):
    """The recursion's inputs beside a SpectralSampling, as transport_pixels reads them.

    materials (M, PATH_COLUMNS) k_r, k_t and flags per material; refraction_n (M, S) the
    dielectric's n_λ (1 where none); absorption (M, S) σ_λ per scene unit; emission (M, S) and
    background (S,) the method's EmittedSpectra; radiance_cap (S,)
    the largest radiance a ray can carry (``radiance_cap``); max_depth, min_weight the limits
    of ``render``; hero_policy where hero drops its secondary wavelengths (HERO_POLICIES).
    """

    materials: FloatArray
    refraction_n: FloatArray
    absorption: FloatArray
    emission: FloatArray
    background: FloatArray
    radiance_cap: FloatArray
    max_depth: int
    min_weight: float
    hero_policy: int


def radiance_cap(scene: Scene, sampling: SpectralSampling, emitted: EmittedSpectra) -> FloatArray:
    """(S,) an upper bound of the radiance along any ray, per sample: L* ≥ B and, per material m,
    L* ≥ a_m + r_m L*, with a_m its largest emission plus direct Phong radiance and r_m = k_r + k_t
    the most its two secondary rays weigh together (each W_r, F, e^(−σd) ≤ 1). By induction on the
    depth no path tree exceeds it. Unbounded (1e300) where a material with r_m = 1 has a_m > 0, or a
    light's f_att has no maximum (inverse square; offset with c = 0)."""
    attenuation_max = []
    for light in scene.lights:
        model, c1 = light.attenuation.model, light.attenuation.c1
        attenuation_max.append(math.inf if model == "inverse_square" or (model == "offset" and c1 == 0.0)
                               else 1.0 / c1 if model == "offset" else 1.0)
    texture_number = np.cumsum([m.texture is not None for m in scene.materials]) - 1
    cap = np.abs(emitted.background).copy()
    lights = np.abs(sampling.light_spd)
    for m, material in enumerate(scene.materials):
        if material.texture is not None:
            coefficients = material.texture.coefficients.reshape(-1, material.texture.rank)
            basis = sampling.texture_basis[texture_number[m], :material.texture.rank]
            reflectance = np.abs(coefficients).max(axis=0) @ np.abs(basis)
        else:
            reflectance = np.abs(sampling.diffuse[m])
        lobe = (material.shininess + 2.0) / 2.0 if material.model == "normalized" else 1.0
        local = np.abs(emitted.emission[m]) + material.k_a * np.abs(sampling.ambient_spd) * reflectance
        for p, largest in enumerate(attenuation_max):
            term = lights[p] * (material.k_d * reflectance + material.k_s * lobe)
            local = local + np.where(term > 0.0, term * largest, 0.0)
        weight = material.k_r + material.k_t
        if weight >= 1.0:
            cap = np.where(local > 0.0, np.inf, cap)
        else:
            cap = np.maximum(cap, local / (1.0 - weight))
    return np.where(np.isfinite(cap), cap, _UNBOUNDED)


def path_constants(scene: Scene, spectra: tuple[SpectralSampling, EmittedSpectra], hero_policy: str = "refraction"
                   ) -> PathConstants:
    """The PathConstants of ``scene`` on a method's ``spectra`` (IOR and absorption read at its wavelengths)."""
    sampling, emitted = spectra
    wavelengths = sampling.wavelengths
    n_materials = len(scene.materials)
    materials = np.zeros((n_materials, _transport.PATH_COLUMNS))
    refraction_n = np.ones((n_materials, wavelengths.size))
    absorption = np.zeros((n_materials, wavelengths.size))
    for m, material in enumerate(scene.materials):
        row = materials[m]
        row[_transport.PATH_K_R], row[_transport.PATH_K_T] = material.k_r, material.k_t
        if material.refraction_ior is not None:
            ior = material.refraction_ior
            refraction_n[m] = np.interp(wavelengths, ior.wavelengths, ior.n)
            row[_transport.PATH_DISPERSIVE] = float(material.dispersive)
        if material.absorption is not None:
            absorption[m] = np.maximum(material.absorption.at(wavelengths), 0.0)
            row[_transport.PATH_ABSORBING] = float(np.any(absorption[m] > 0.0))
        row[_transport.PATH_EMISSIVE] = float(material.emits)
        row[_transport.PATH_LOCAL] = float(material.k_a > 0.0 or material.k_d > 0.0 or material.k_s > 0.0)
    return PathConstants(materials, refraction_n, absorption, emitted.emission, emitted.background,
                         radiance_cap(scene, sampling, emitted), scene.render.max_depth, scene.render.min_weight,
                         HERO_POLICIES[hero_policy])


@dataclass
class TransportIllumination(SampledIllumination):
    """transport_pixels on a SpectralSampling (hero's where hero_samples > 0): traces its own rays, band by
    band (``render_rows``)."""

    scene: Scene = field(kw_only=True)
    paths: PathConstants = field(kw_only=True)

    def illuminate(self, geometry: object, pixel_offset: int, xyz_out: FloatArray, spectral_out: np.ndarray,
                   parallel: bool = True) -> None:
        raise TypeError("a recursive render traces its own rays: use render_rows")

    def render_rows(self, width: int, height: int, row_start: int, row_stop: int, xyz_out: FloatArray, spectral_out: np.ndarray,
                    bound_out: FloatArray, parallel: bool = True) -> None:
        """XYZ (N, 3), spectral bands (N, B) and truncation bounds (N,) of image rows [row_start, row_stop)
        of a ``width`` × ``height`` image (supersampled: the sample grid's), row-major."""
        shapes, mesh, _ = _kernel_scene(self.scene.camera, self.scene.objects, self.scene.lights, width, height,
                                        self.scene.triangle_soup, self.scene.uv_repeat)
        (in_parallel if parallel else serially)(
            _transport.transport_pixels, _kernel_tuple(shapes), _kernel_tuple(mesh), self._constants, self._sampling, self._maps,
            self._paths, self.hero_samples, self._cdf, self.seed, row_start * width, row_start, row_stop, xyz_out, spectral_out,
            bound_out)

    def __post_init__(self) -> None:
        super().__post_init__()
        self._constants, self._sampling = _kernel_tuple(self.constants), _kernel_tuple(self.sampling)
        self._maps, self._paths = _kernel_tuple(self.maps), _kernel_tuple(self.paths)
        self._cdf = np.require(self.hero_cdf, np.float64, ["C", "W"])


def _kernel_tuple(values: tuple[object, ...]) -> tuple[object, ...]:
    """``values`` as a plain tuple with every array C-contiguous and writable: numba compiles a kernel once per
    array layout and flag, so this keeps every method on one compiled transport_pixels (10 s each, cold)."""
    return tuple(np.require(v, requirements=["C", "W"]) if isinstance(v, np.ndarray) else v for v in values)


def prepare_transport(scene: Scene, method: str, spectral: bool, hero_policy: str = "refraction") -> TransportIllumination:
    """The set-up of a recursive render of ``scene`` with ``method`` (a sampled one)."""
    chosen = METHODS[method]
    if chosen.sampling is None:
        raise SceneError(scene.source, "render.method", f"'{method}' precomputes products of spectra for direct light, which "
                                                        f"cannot describe a path's spectral weights through mirrors, glass and "
                                                        f"emitters: use reference, grid, quadrature or hero")
    keep = spectral and chosen.spectral_image
    spectra = chosen.sampling(scene, keep)
    sampling = spectra[0]
    hero_samples, cdf = 0, np.empty(0)
    if chosen.hero:
        hero_samples = scene.render.samples
        cdf = np.cumsum(hero_pdf(sampling.wavelengths))
        cdf /= cdf[-1]
    return TransportIllumination(
        ShadingConstants.of(scene.materials, scene.lights),
        sampling.band_centres,
        2 * hero_samples or sampling.wavelengths.size,
        maps=texture_maps(scene),
        scene=scene,
        sampling=sampling,
        paths=path_constants(scene, spectra, hero_policy),
        hero_samples=hero_samples,
        hero_cdf=cdf,
        seed=scene.render.seed,
    )


def follow_refraction(scene: Scene, origin: FloatArray, direction: FloatArray, sample: int, most_surfaces: int = 8) -> FloatArray:
    """(K, 6) hit point and direction after it of the refracted branch alone of the ray from ``origin`` along unit
    ``direction``, at sample ``sample`` of the reference grid, through the K ≤ most_surfaces dielectric surfaces it
    passes (as transport_pixels refracts them): the path that validation measures deviations on."""
    shapes, mesh, _ = _kernel_scene(scene.camera, scene.objects, scene.lights, 1, 1, scene.triangle_soup, scene.uv_repeat)
    paths = path_constants(scene, spectra_for(scene, "reference", False))
    out = np.zeros((most_surfaces, 6))
    count = _transport.follow_refraction(_kernel_tuple(shapes), _kernel_tuple(mesh), _kernel_tuple(paths),
                                         np.concatenate([origin, direction]).astype(np.float64), sample, most_surfaces, out)
    return out[:count]
