"""Recursion beyond direct light: the set-up of the Whitted kernel (_kernels/transport.py) per method.

A scene with a mirror (``k_r``), a dielectric (``k_t``), an emitter or a background
(``Scene.recursive``) is rendered here: each pixel's path tree is traced per spectral sample
of the chosen method, sharing geometry between samples wherever it does not depend on λ.
What each method's result means then (docs/methods.md, "Recursion"):

| method | on a recursive scene |
| --- | --- |
| reference | exact on the 1 nm grid: every λ follows its own path through dispersive glass |
| grid, quadrature | one path per node, approximate; auto measures them, except where glass disperses |
| adaptive | shared paths at coarse nodes; a dispersive split's 1 nm paths traced every render.dispersion_step nm, bisected |
|  | where the path changes, interpolated where a midpoint check holds; auto measures it through the fringes |
| hero | unbiased: secondary wavelengths dropped only where a dispersive refraction is taken |
| rgb | three paths, refracted at the primaries' dominant wavelengths: biased |
| factorized | exact where every path weight is a scalar (methods.scalar_path_weights); refused elsewhere |

A path whose weight is one scalar over the samples adds each term's precomputed sum over them
(``methods.factorized_terms`` of the method's sampling) instead of sampling it: for reference,
grid, quadrature and rgb the same sum in another order, for adaptive exact on the 1 nm grid.

Every render states the bound of stopping at ``render.max_depth`` and ``render.min_weight``:
the truncated branches' weights times ``radiance_cap``, the largest radiance a ray can carry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .._jit import in_parallel, serially
from .._kernels import transport as _transport
from .._types import FloatArray
from ..geometry import GeometryBuffer, kernel_scene
from ..grid import REFERENCE_GRID
from ..illumination import PhongMaterial, ShadingConstants
from ..texture import texture_maps, texture_palette
from .emitters import Emitters, emitter_lights, emitter_rows, scene_emitters
from .factorized import FactorizedTerms, factorized_terms, output_functionals
from .sampling import EmittedSpectra, SpectralSampling, adaptive_nodes, hero_cdf, reference_sampling
from .shading import FactorizedIllumination, Illumination

if TYPE_CHECKING:
    from ..scene import Scene

__all__ = ["HERO_POLICIES", "FactorizedTransport", "PathConstants", "PathNodes", "TransportIllumination", "follow_refraction",
           "path_constants", "radiance_cap", "unbounded_causes"]

HERO_POLICIES = {"refraction": _transport.HERO_DROP_ON_REFRACTION, "hit": _transport.HERO_DROP_ON_HIT}


class PathConstants(NamedTuple):
    """The recursion's inputs beside a SpectralSampling, as transport_pixels reads them.

    materials (M, PATH_COLUMNS) k_r, k_t and flags per material; refraction_n (M, S) the
    dielectric's n_λ (1 where none); absorption (M, S) σ_λ per scene unit; emission (M, S) and
    background (S,) the method's EmittedSpectra; radiance_cap (S,)
    the largest radiance a ray can carry (``radiance_cap``); max_depth, min_weight the limits
    of ``render``; hero_policy where hero drops its secondary wavelengths (HERO_POLICIES);
    for adaptive (else 0 and empty): dispersion_stride the 1 nm samples between the paths a
    dispersive split traces first, coarse_sample (C,) int64 the samples its shared paths are
    traced at and coarse_cmf (C, 3) their XYZ weights (``adaptive_paths``); for the sampled methods but hero (else
    empty: every node is shaded sample by sample), emission_outputs (M, C) and background_outputs (C,) the emission
    and background as the sampling's C = 3 + B output functionals (methods.output_functionals), and cap_outputs (3,)
    Σ radiance_cap |c̄| per channel: what a path whose weight is one scalar over the samples adds and truncates,
    summed once (``scalar_outputs``); texel_palette (N,) int64 per texel of the TextureMaps its row of palette (P, S),
    the O_dλ of each distinct texel at the samples, for textures with few distinct texels (else -1, or both empty;
    ``texture_palette``); emitters the scene's emitters as lights (methods.emitters; none where the scene has none).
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
    dispersion_stride: int = 0
    coarse_sample: np.ndarray = np.empty(0, dtype=np.int64)
    coarse_cmf: FloatArray = np.empty((0, 3))
    emission_outputs: FloatArray = np.empty((0, 0))
    background_outputs: FloatArray = np.empty(0)
    cap_outputs: FloatArray = np.empty(0)
    texel_palette: np.ndarray = np.empty(0, dtype=np.int64)
    palette: FloatArray = np.empty((0, 0))
    emitters: Emitters = Emitters.none()


def radiance_cap(scene: Scene, sampling: SpectralSampling, emitted: EmittedSpectra) -> FloatArray:
    """(S,) an upper bound of the radiance along any ray, per sample: L* ≥ B and, per material m,
    L* ≥ a_m + r_m L*, with a_m its largest emission plus direct Phong radiance and r_m = k_r + k_t
    the most its two secondary rays weigh together (each W_r, F, e^(−σd) ≤ 1). By induction on the
    depth no path tree exceeds it. An emitter lights a point with at most its E (it fills at most the hemisphere):
    there the bound holds for the expected radiance, which the emitter draws estimate. Infinite where a material
    with r_m = 1 has a_m > 0, or a light's
    f_att has no maximum (inverse square; offset with c = 0): the kernel multiplies it only by a
    truncated weight > 0 and skips CMF weights of 0, so no 0 × inf reaches a pixel."""
    attenuation_max = _attenuation_max(scene)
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
            local = local + _lit(term, largest)
        for p in _drawn(scene, lights.shape[0]):
            local = local + lights[p] * (material.k_d * reflectance + material.k_s * _emitter_lobe(material))
        cap = _capped(cap, local, material.k_r + material.k_t)
    return cap


def _drawn(scene: Scene, n_rows: int) -> range:
    """The first row of each emitter's draws where the n_rows light rows carry them (path mode's do not)."""
    return emitter_rows(scene) if n_rows > len(scene.lights) else range(0)


def _emitter_lobe(material: PhongMaterial) -> float:
    """The most an emitter's light reaches a viewer by the lobe, per unit of E and k_s: (1/π) ∫ (R·V)^n dω over the
    hemisphere for the classic lobe (no cos θ: it is a point light's), at most 2/(n + 1) since reflection keeps
    solid angle, and for the normalised lobe (1/π) ∫ (n + 2)/2 cos^n α cos θ dω ≤ (n + 2)/(n + 1)."""
    n = material.shininess
    return (n + 2.0) / (n + 1.0) if material.model == "normalized" else 2.0 / (n + 1.0)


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
    texel_palette, palette = texture_palette(scene.textures, sampling.texture_basis)
    return PathConstants(materials, refraction_n, absorption, emitted.emission, emitted.background,
                         radiance_cap(scene, sampling, emitted), scene.render.max_depth, scene.render.min_weight,
                         HERO_POLICIES[hero_policy], texel_palette=texel_palette, palette=palette,
                         emitters=scene_emitters(scene))


@dataclass
class TransportIllumination(Illumination):
    """transport_pixels on a SpectralSampling (hero's where hero_samples > 0, that many per pixel, drawn by
    hero_cdf from ``seed``): traces its own rays, band by band."""

    sampling: SpectralSampling = field(kw_only=True)
    paths: PathConstants = field(kw_only=True)
    terms: FactorizedTerms = field(kw_only=True)
    hero_samples: int = field(kw_only=True, default=0)
    hero_cdf: FloatArray = field(kw_only=True, default_factory=lambda: np.empty(0))
    seed: int = field(kw_only=True, default=0)

    @classmethod
    def of(cls, scene: Scene, spectra: tuple[SpectralSampling, EmittedSpectra], keep_spectral: bool, *, hero_samples: int = 0,
           hero_policy: str = "refraction", scalar_paths: bool = True, refine_dispersion: bool = False) -> TransportIllumination:
        """The recursion of ``scene`` on a method's ``spectra``: hero_samples per pixel drawn from them (0: all of
        them), with the hero policy at dispersive glass; scalar_paths: a path whose weight is one scalar sums its
        nodes through the products precomputed on the sampling (``scalar_outputs``); refine_dispersion: adaptive's
        1 nm paths at a dispersive refraction (``adaptive_paths``)."""
        spectra, constants = emitter_lights(scene, spectra, ShadingConstants.of(scene.materials, scene.lights))
        sampling, emitted = spectra
        paths = path_constants(scene, spectra, hero_policy)
        if scalar_paths:
            paths = scalar_outputs(sampling, emitted, paths)
        if refine_dispersion:
            paths = adaptive_paths(scene, sampling, paths)
        return cls(constants, sampling.band_centres,
                   2 * hero_samples or paths.coarse_sample.size or sampling.wavelengths.size, maps=texture_maps(scene.textures),
                   sampling=sampling, paths=paths, terms=factorized_terms(scene, keep_spectral, sampling, fresnel_tables=False),
                   hero_samples=hero_samples, hero_cdf=hero_cdf(sampling.wavelengths) if hero_samples else np.empty(0),
                   seed=scene.render.seed)

    def render_rows(self, scene: Scene, width: int, height: int, row_start: int, row_stop: int, xyz_out: FloatArray,
                    spectral_out: np.ndarray, bound_out: FloatArray, parallel: bool = True) -> float:
        shapes, mesh, _ = kernel_scene(scene.camera, scene.objects, scene.lights, width, height, scene.triangle_soup,
                                       scene.uv_repeat)
        (in_parallel if parallel else serially)(
            _transport.transport_pixels, _kernel_tuple(shapes), _kernel_tuple(mesh), self._constants, self._sampling, self._maps,
            self._paths, self._terms, self.hero_samples, self._cdf, self.seed, row_start * width, row_start, row_stop, xyz_out,
            spectral_out, bound_out)
        return 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self._constants, self._sampling = _kernel_tuple(self.constants), _kernel_tuple(self.sampling)
        self._maps, self._paths = _kernel_tuple(self.maps), _kernel_tuple(self.paths)
        self._terms = _kernel_tuple(self.terms)
        self._cdf = np.require(self.hero_cdf, np.float64, ["C", "W"])


class PathNodes(NamedTuple):
    """The path nodes with a direct term that transport_nodes writes for the factorized kernel: pixel (N,) int64
    in the band, weight (N,) the path's (a scalar), then the GeometryBuffer fields material_id … visibility, uv and
    footprint of each node (visibility: the filtered shadow's transmittance; footprint: its path's ray cone's)."""

    pixel: np.ndarray
    weight: FloatArray
    material_id: np.ndarray
    normal: FloatArray
    to_viewer: FloatArray
    to_light: FloatArray
    light_distance: FloatArray
    visibility: FloatArray
    uv: FloatArray
    footprint: FloatArray

    @classmethod
    def empty(cls, capacity: int, n_lights: int) -> PathNodes:
        return cls(np.empty(capacity, np.int64), np.empty(capacity), np.empty(capacity, np.int32), np.empty((capacity, 3)),
                   np.empty((capacity, 3)), np.empty((capacity, n_lights, 3)), np.empty((capacity, n_lights)),
                   np.empty((capacity, n_lights)), np.empty((capacity, 2)), np.empty(capacity))

    def geometry(self, count: int) -> GeometryBuffer:
        """The first ``count`` nodes as a GeometryBuffer (no Gouraud triangles)."""
        return GeometryBuffer(self.material_id[:count], self.normal[:count], self.to_viewer[:count], self.to_light[:count],
                              self.light_distance[:count], self.visibility[:count], np.full(count, -1, np.int64),
                              np.zeros((count, 2)), self.uv[:count], self.footprint[:count])


@dataclass
class FactorizedTransport(Illumination):
    """factorized on a scene whose path weights are scalars (methods.scalar_path_weights): transport_nodes traces
    the paths with the C output functionals as its samples, adding emission and background, and the factorized
    kernel shades the path nodes it finds, each times its weight."""

    factorized: FactorizedIllumination = field(kw_only=True)
    sampling: SpectralSampling = field(kw_only=True)
    paths: PathConstants = field(kw_only=True)

    @classmethod
    def of(cls, scene: Scene, factorized: FactorizedIllumination, spectra: tuple[SpectralSampling, EmittedSpectra]
           ) -> FactorizedTransport:
        """The recursion of ``scene`` through ``factorized``'s products, whose outputs are functionals on the 1 nm
        ``spectra`` (the reference sampling)."""
        terms = factorized.terms
        base, emitted = spectra
        functionals = output_functionals(base)
        n_outputs, n_materials = functionals.shape[1], len(scene.materials)
        zeros = np.zeros((n_materials, n_outputs))
        sampling = SpectralSampling(
            np.arange(n_outputs, dtype=np.float64), np.eye(n_outputs, 3), zeros, zeros, zeros, zeros,
            np.zeros((terms.diffuse.shape[1], n_outputs)), np.zeros(n_outputs), terms.band_centres,
            np.arange(n_outputs, dtype=np.int64) - 3, np.ones(terms.band_centres.size),
            np.zeros((len(scene.textures), 0, n_outputs)))
        materials = np.zeros((n_materials, _transport.PATH_COLUMNS))
        refraction_n = np.ones((n_materials, n_outputs))
        for m, material in enumerate(scene.materials):
            materials[m, _transport.PATH_K_R], materials[m, _transport.PATH_K_T] = material.k_r, material.k_t
            materials[m, _transport.PATH_EMISSIVE] = float(material.emits)
            materials[m, _transport.PATH_LOCAL] = float(material.k_a > 0.0 or material.k_d > 0.0 or material.k_s > 0.0)
            if material.refraction_ior is not None:
                refraction_n[m] = material.refraction_ior.n[0]  # constant: scalar_path_weights holds
        emission, background = emitted.emission @ functionals, emitted.background @ functionals
        paths = PathConstants(materials, refraction_n, np.zeros((n_materials, n_outputs)), emission, background,
                              _functional_cap(scene, terms, emission, background), scene.render.max_depth,
                              scene.render.min_weight, _transport.HERO_DROP_ON_REFRACTION, emitters=scene_emitters(scene))
        return cls(factorized.constants, terms.band_centres, factorized.n_wavelengths, maps=factorized.maps,
                   texture_error=factorized.texture_error, factorized=factorized, sampling=sampling, paths=paths)

    def render_rows(self, scene: Scene, width: int, height: int, row_start: int, row_stop: int, xyz_out: FloatArray,
                    spectral_out: np.ndarray, bound_out: FloatArray, parallel: bool = True) -> float:
        """On this thread whatever ``parallel`` says: the nodes are numbered in the order they are met."""
        shapes, mesh, _ = kernel_scene(scene.camera, scene.objects, scene.lights, width, height, scene.triangle_soup,
                                       scene.uv_repeat)
        nodes = getattr(self._local, "nodes", None)  # reused per thread: fresh pages cost more than the nodes' shading
        n_lights = self.factorized.terms.diffuse.shape[1]  # the point lights, then each emitter draw
        if nodes is None or nodes.pixel.shape[0] < 2 * (row_stop - row_start) * width or nodes.visibility.shape[1] != n_lights:
            nodes = PathNodes.empty(2 * (row_stop - row_start) * width, n_lights)
        while True:
            capacity = nodes.pixel.shape[0]
            count = _transport.transport_nodes(_kernel_tuple(shapes), _kernel_tuple(mesh), self._constants, self._sampling,
                                               self._maps, self._paths, self._terms, scene.render.seed, row_start * width,
                                               row_start, row_stop, xyz_out, spectral_out, bound_out, tuple(nodes), 0, 1)
            if count <= capacity:
                break
            nodes = PathNodes.empty(count, n_lights)
        self._local.nodes = nodes
        node_xyz, node_bands = np.empty((count, 3)), np.empty((count, spectral_out.shape[1]), np.float32)
        self.factorized.illuminate(nodes.geometry(count), 0, node_xyz, node_bands, parallel=False)
        weight = nodes.weight[:count, None]
        np.add.at(xyz_out, nodes.pixel[:count], node_xyz * weight)
        np.add.at(spectral_out, nodes.pixel[:count], (node_bands * weight).astype(np.float32))
        return 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self._constants, self._sampling = _kernel_tuple(self.constants), _kernel_tuple(self.sampling)
        self._maps, self._paths = _kernel_tuple(self.maps), _kernel_tuple(self.paths)
        self._terms = _kernel_tuple(self.factorized.terms)


def _functional_cap(scene: Scene, terms: FactorizedTerms, emission: FloatArray, background: FloatArray) -> FloatArray:
    """radiance_cap in factorized's outputs: per output, the largest |value| of a ray's emission plus direct terms,
    each term's product bounded over the Fresnel tables and, for a texture, by its coefficients' largest |c_k|."""
    attenuation_max = _attenuation_max(scene)
    texture_number = np.cumsum([m.texture is not None for m in scene.materials]) - 1
    cap = np.abs(background).copy()
    for m, material in enumerate(scene.materials):
        ambient = np.abs(terms.ambient[m])
        body = np.maximum.reduce([np.abs(terms.diffuse[m]), np.abs(terms.diffuse_schlick[m]),
                                  np.abs(terms.diffuse_fresnel_table[m]).max(axis=1)])
        lobe = np.maximum(np.abs(terms.specular[m]) + np.abs(terms.specular_schlick[m]),
                          np.abs(terms.specular_fresnel_table[m]).max(axis=1))
        if material.texture is not None:
            t, largest = texture_number[m], np.abs(material.texture.coefficients.reshape(-1, material.texture.rank)).max(axis=0)
            rank = material.texture.rank
            ambient = ambient + largest @ np.abs(terms.texture_ambient[t, :rank])
            body = body + np.einsum("k,kpc->pc", largest, np.maximum.reduce([
                np.abs(terms.texture_diffuse[t, :rank]), np.abs(terms.texture_diffuse_schlick[t, :rank]),
                np.abs(terms.texture_diffuse_fresnel_table[t, :rank]).max(axis=2)]))
        shininess = (material.shininess + 2.0) / 2.0 if material.model == "normalized" else 1.0
        local = np.abs(emission[m]) + material.k_a * ambient
        for p, largest_attenuation in enumerate(attenuation_max):
            term = material.k_d * body[p] + material.k_s * shininess * lobe[p]
            local = local + _lit(term, largest_attenuation)
        for p in _drawn(scene, terms.diffuse.shape[1]):
            local = local + material.k_d * body[p] + material.k_s * _emitter_lobe(material) * lobe[p]
        cap = _capped(cap, local, material.k_r + material.k_t)
    return cap


def unbounded_causes(scene: Scene) -> list[str]:
    """Why ``radiance_cap`` is infinite on ``scene``: its lights whose f_att has no maximum, and its
    lossless materials (k_r + k_t = 1) that add light of their own."""
    causes = [f"light {p} has {scene.lights[p].attenuation.model} attenuation with no largest value (close to the light)"
              for p, largest in enumerate(_attenuation_max(scene)) if math.isinf(largest)]
    lit = scene.ambient.intensity > 0.0 or any(light.intensity > 0.0 for light in scene.lights)
    for material in scene.materials:
        own_light = material.emission is not None or (lit and (material.k_d + material.k_s + material.k_a) > 0.0)
        if material.k_r + material.k_t >= 1.0 and own_light:
            causes.append(f"material '{material.name}' passes on all it receives (k_r + k_t = 1) and adds light of its own")
    return causes


def _attenuation_max(scene: Scene) -> list[float]:
    """Per light the largest f_att over distance (inf where there is none: inverse square, offset 0)."""
    largest = []
    for light in scene.lights:
        model, c1 = light.attenuation.model, light.attenuation.c1
        largest.append(math.inf if model == "inverse_square" or (model == "offset" and c1 == 0.0)
                       else 1.0 / c1 if model == "offset" else 1.0)
    return largest


def _lit(term: FloatArray, attenuation: float) -> FloatArray:
    """term × the light's largest attenuation where the term is lit (> 0), else 0: an unbounded attenuation (inf) times
    a term of 0 adds nothing, not NaN."""
    return np.multiply(term, attenuation, out=np.zeros_like(term), where=term > 0.0)


def _capped(cap: FloatArray, local: FloatArray, weight: float) -> FloatArray:
    """cap raised to L* ≥ local + weight L* (radiance_cap's induction step): local / (1 − weight), unbounded at weight 1."""
    if weight >= 1.0:
        return np.where(local > 0.0, np.inf, cap)
    return np.maximum(cap, local / (1.0 - weight))


def adaptive_paths(scene: Scene, sampling: SpectralSampling, paths: PathConstants) -> PathConstants:
    """``paths`` for adaptive on the reference grid's ``sampling``: the shared paths' radiance at the coarse
    nodes (methods.adaptive_nodes) stands for its linear interpolation onto the 1 nm grid, so their XYZ weights are
    the 1 nm weights summed through those hats, each channel balanced so that the scene white integrates to its
    1 nm XYZ (as grid's are)."""
    nodes = adaptive_nodes(scene)
    samples = np.arange(sampling.wavelengths.size)
    hats = np.stack([np.interp(samples, nodes, row) for row in np.eye(nodes.size)], axis=1)
    weights = hats.T @ sampling.cmf_weights
    white = scene.white().on_grid(REFERENCE_GRID)
    weights = weights * ((white @ sampling.cmf_weights) / (white[nodes] @ weights))
    return paths._replace(dispersion_stride=scene.render.dispersion_step_nm, coarse_sample=nodes.astype(np.int64),
                          coarse_cmf=weights)


def scalar_outputs(sampling: SpectralSampling, emitted: EmittedSpectra, paths: PathConstants) -> PathConstants:
    """``paths`` with what a path whose weight is one scalar adds at an emitter or a miss, and bounds where it is
    truncated, as the C output functionals of ``sampling`` (PathConstants)."""
    functionals = output_functionals(sampling)
    return paths._replace(emission_outputs=emitted.emission @ functionals, background_outputs=emitted.background @ functionals,
                          cap_outputs=_bound_weights(paths.radiance_cap, np.abs(sampling.cmf_weights)))


def _bound_weights(cap: FloatArray, weights: FloatArray) -> FloatArray:
    """(3,) Σ_s cap_s w_s per channel over the samples whose weight w_s is not 0 (an infinite cap times 0 adds nothing)."""
    return np.multiply(cap[:, None], weights, out=np.zeros_like(weights), where=weights != 0.0).sum(axis=0)


def _kernel_tuple(values: tuple[object, ...]) -> tuple[object, ...]:
    """``values`` as a plain tuple with every array C-contiguous and writable: numba compiles a kernel once per
    array layout and flag, so this keeps every method on one compiled transport_pixels (10 s each, cold)."""
    return tuple(np.require(v, requirements=["C", "W"]) if isinstance(v, np.ndarray) else _kernel_tuple(v) if isinstance(v, tuple)
                 else v for v in values)


def follow_refraction(scene: Scene, origin: FloatArray, direction: FloatArray, sample: int, most_surfaces: int = 8) -> FloatArray:
    """(K, 6) hit point and direction after it of the refracted branch alone of the ray from ``origin`` along unit
    ``direction``, at sample ``sample`` of the reference grid, through the K ≤ most_surfaces dielectric surfaces it
    passes (as transport_pixels refracts them): the path that validation measures deviations on."""
    shapes, mesh, _ = kernel_scene(scene.camera, scene.objects, scene.lights, 1, 1, scene.triangle_soup, scene.uv_repeat)
    paths = path_constants(scene, reference_sampling(scene, False))
    out = np.zeros((most_surfaces, 6))
    count = _transport.follow_refraction(_kernel_tuple(shapes), _kernel_tuple(mesh), _kernel_tuple(paths),
                                         np.concatenate([origin, direction]).astype(np.float64), sample, most_surfaces, out)
    return out[:count]
