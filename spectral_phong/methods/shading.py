"""Illuminations: one render's set-up of a method, and the kernel call that shades a geometry buffer with it."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from .._jit import in_parallel, serially
from .._kernels import phong as _phong
from .._types import FloatArray
from ..geometry import GeometryBuffer, TriangleSoup, kernel_scene, trace_points, trace_rows
from ..illumination import ShadingConstants
from ..texture import TextureMaps
from .factorized import FactorizedTerms
from .sampling import SpectralSampling

if TYPE_CHECKING:
    from ..scene import Scene

__all__ = ["DirectIllumination", "FactorizedIllumination", "Illumination", "SampledIllumination"]

@dataclass
class Illumination:
    """One render's set-up of a method: its kernel inputs, and the call that renders rows with them.

    band_centres (B,) nm of the spectral image it yields; n_wavelengths the spectral samples
    it evaluates per pixel; maps the textures' coefficients, with texture_error (ΔE2000) the
    largest error of their projection on the basis functions used (0: all of them). Kernels get
    the named tuples as plain tuples (numba types a plain tuple in C, a named one in Python: a
    microsecond each, per band) and unpack them under the field names, which tests/test_layers.py
    checks.
    """

    constants: ShadingConstants
    band_centres: FloatArray
    n_wavelengths: int
    maps: TextureMaps = field(kw_only=True)
    texture_error: float = field(kw_only=True, default=0.0)
    estimates_error: ClassVar[bool] = False  # a Monte Carlo estimate: render_rows also takes error_out (N, 3)

    def render_rows(self, scene: Scene, width: int, height: int, row_start: int, row_stop: int, xyz_out: FloatArray,
                    spectral_out: np.ndarray, bound_out: FloatArray, parallel: bool = True) -> float:
        """XYZ (N, 3), float32 spectral bands (N, B) and truncation bounds (N,; left as given where nothing is
        truncated: the caller's zeros) of image rows [row_start, row_stop) of a ``width`` × ``height`` image
        (supersampled: the sample grid's), row-major, on every worker thread or (``parallel`` False) on this one:
        safe to call from several threads at once. Returns the seconds of it that the geometry pass took apart from
        the shading (0 where the shading traces its own rays)."""
        raise NotImplementedError

    def shading_vertices(self, scene: Scene, pixels: int) -> float:
        """Shades the scene's Gouraud vertices, which its Gouraud pixels then interpolate (``pixels``: the image's,
        after which they are numbered for per-pixel random numbers); returns the seconds it took (0: none)."""
        return 0.0

    def __post_init__(self) -> None:
        self._local = threading.local()

    def __getstate__(self) -> dict[str, object]:  # sent to a cluster's workers: the per-thread scratch stays
        return {name: value for name, value in self.__dict__.items() if name != "_local"}

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._local = threading.local()


@dataclass
class DirectIllumination(Illumination):
    """Direct light: each band's geometry pass (one ray per pixel and a shadow ray per light, into a buffer reused
    per thread), then ``illuminate``; no recursion, so no truncation. vertex_xyz (V, 3) and vertex_spectral (V, B):
    the Gouraud vertices' shading (``shading_vertices``; empty without Gouraud meshes). It writes no bound."""

    vertex_xyz: FloatArray = field(kw_only=True, default_factory=lambda: np.empty((0, 3)))
    vertex_spectral: np.ndarray = field(kw_only=True, default_factory=lambda: np.empty((0, 0), np.float32))

    def render_rows(self, scene: Scene, width: int, height: int, row_start: int, row_stop: int, xyz_out: FloatArray,
                    spectral_out: np.ndarray, bound_out: FloatArray, parallel: bool = True) -> float:
        tick = time.perf_counter()
        n_band = (row_stop - row_start) * width
        buffer = getattr(self._local, "geometry", None)  # reused per thread: fresh pages cost more than the tracing
        if buffer is None or buffer.material_id.shape[0] < n_band or buffer.to_light.shape[1] != len(scene.lights):
            buffer = self._local.geometry = GeometryBuffer.empty(n_band, len(scene.lights))
        packed = getattr(self._local, "scene", None)  # the kernels' scene, packed once per thread and image size
        if packed is None or packed[0] != (id(scene), width, height):
            packed = self._local.scene = ((id(scene), width, height), kernel_scene(
                scene.camera, scene.objects, scene.lights, width, height, scene.triangle_soup, scene.uv_repeat))
        geometry = trace_rows(packed[1], row_start, row_stop, buffer, parallel)
        traced = time.perf_counter() - tick
        self.illuminate(geometry, row_start * width, xyz_out, spectral_out, parallel)
        if self.vertex_xyz.shape[0]:
            _interpolate_gouraud(geometry, scene.triangle_soup, self.vertex_xyz, self.vertex_spectral, xyz_out, spectral_out)
        return traced

    def shading_vertices(self, scene: Scene, pixels: int) -> float:
        """The illumination model at the Gouraud vertices (interpolated across each face by render_rows)."""
        soup = scene.triangle_soup
        vertices = soup.gouraud_vertices
        if not vertices.size:
            return 0.0
        tick = time.perf_counter()
        at_vertices = trace_points(scene.camera, scene.objects, scene.lights, soup.vertices[vertices], soup.normals[vertices],
                                   soup)  # a textured mesh is never Gouraud-shaded
        at_vertices = at_vertices._replace(material_id=soup.vertex_material[vertices])
        xyz_part = np.empty((vertices.size, 3))
        spectral_part = np.empty((vertices.size, self.band_centres.size), dtype=np.float32)
        self.illuminate(at_vertices, pixels, xyz_part, spectral_part)
        self.vertex_xyz = np.zeros((soup.vertices.shape[0], 3))
        self.vertex_spectral = np.zeros((soup.vertices.shape[0], self.band_centres.size), dtype=np.float32)
        self.vertex_xyz[vertices], self.vertex_spectral[vertices] = xyz_part, spectral_part
        return time.perf_counter() - tick

    def illuminate(self, geometry: GeometryBuffer, pixel_offset: int, xyz_out: FloatArray, spectral_out: np.ndarray,
                   parallel: bool = True) -> None:
        """XYZ (N, 3) and float32 spectral bands (N, B) of the N points of ``geometry``; ``pixel_offset``
        is the index of its first point in the image (it seeds per-pixel random numbers). On every worker
        thread, or (``parallel`` False) on this one: safe to call from several threads at once."""
        raise NotImplementedError


def _interpolate_gouraud(g: GeometryBuffer, soup: TriangleSoup, vertex_xyz: FloatArray, vertex_spectral: np.ndarray,
                         xyz_band: FloatArray, spectral_band: np.ndarray) -> None:
    """Gouraud shading: each Gouraud pixel of the band gets its triangle's vertex values, blended barycentrically."""
    gouraud = np.flatnonzero(g.triangle >= 0)
    u, v = g.barycentric[gouraud, 0:1], g.barycentric[gouraud, 1:2]
    corners = soup.triangles[g.triangle[gouraud]]
    for image, at_corner in ((xyz_band, vertex_xyz), (spectral_band, vertex_spectral)):
        image[gouraud] = (1.0 - u - v) * at_corner[corners[:, 0]] + u * at_corner[corners[:, 1]] + v * at_corner[corners[:, 2]]


@dataclass
class SampledIllumination(DirectIllumination):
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
        super().__post_init__()
        self._constants, self._sampling, self._maps = tuple(self.constants), tuple(self.sampling), tuple(self.maps)


@dataclass
class FactorizedIllumination(DirectIllumination):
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
        scratch = getattr(self._local, "rows", np.empty((0, 0)))  # reused per thread: fresh pages cost more than shading
        if scratch.shape[0] < n_points or scratch.shape[1] != 3 + n_bands:
            scratch = self._local.rows = np.empty((max(n_points, scratch.shape[0]), 3 + n_bands))
        out = scratch[:n_points]
        run(_phong.shade_factorized, tuple(geometry), self._constants, self._terms, self._maps, out)
        if textured:
            run(_phong.shade_factorized_textures, tuple(geometry), self._constants, self._terms, self._maps, out)
        xyz_out[:], spectral_out[:] = out[:, :3], out[:, 3:]

    def __post_init__(self) -> None:
        super().__post_init__()
        self._constants, self._terms, self._maps = tuple(self.constants), tuple(self.terms), tuple(self.maps)
