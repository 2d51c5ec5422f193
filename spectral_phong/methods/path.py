"""Global illumination (render.indirect = "path"): the set-up of the path-tracing kernel (_kernels/path.py).

A method's strategy gives its spectral samples; here they become the channels every path carries (all of them for
reference, grid, quadrature and rgb; hero's k wavelengths drawn per path), and the scene's emitters become lights:
each emitting sphere one emitter sampled by the cone it subtends, each emitting mesh one emitter sampled by area.
What path mode refuses, and why, is ``scene.path_refusal``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar, NamedTuple

import numpy as np

from .._jit import in_parallel, serially
from .._kernels import path as _path
from .._types import FloatArray
from ..geometry import Mesh, Sphere, kernel_scene
from ..illumination import ShadingConstants
from ..texture import texture_maps
from .sampling import EmittedSpectra, SpectralSampling, hero_cdf
from .shading import Illumination
from .transport import PathConstants, _kernel_tuple, path_constants

if TYPE_CHECKING:
    from ..scene import Scene

__all__ = ["PathIllumination", "PathTracing", "path_tracing"]


class PathTracing(NamedTuple):
    """What trace_paths reads beside the recursion's PathConstants.

    lobes (M, LOBE_COLUMNS) the probability of continuing a path by each lobe of a material (``lobe_probabilities``);
    per emitter e < E: emitter_sphere (E,) its sphere (-1: a mesh), emitter_first, emitter_stop (E,) its triangles'
    range in emitter_triangles (T_e,) with emitter_cdf (T_e,) their cumulative area share, emitter_area (E,) its
    area; sphere_emitter (S,) and triangle_emitter (T,) the emitter of each sphere and triangle (-1: none);
    light_samples, min_bounces, max_bounces, paths_per_pixel, seed from ``render``; hero_samples the wavelengths a
    path carries (0: all of the sampling's).
    """

    lobes: FloatArray
    emitter_sphere: np.ndarray
    emitter_first: np.ndarray
    emitter_stop: np.ndarray
    emitter_triangles: np.ndarray
    emitter_cdf: FloatArray
    emitter_area: FloatArray
    sphere_emitter: np.ndarray
    triangle_emitter: np.ndarray
    light_samples: int
    min_bounces: int
    max_bounces: int
    paths_per_pixel: int
    seed: int
    hero_samples: int


def lobe_probabilities(scene: Scene, sampling: SpectralSampling) -> FloatArray:
    """(M, LOBE_COLUMNS) per material the chance of continuing by diffuse, specular, mirror and dielectric lobes, in
    proportion to k_d × mean O_dλ, k_s, k_r and k_t (all 0 for a material that reflects nothing)."""
    lobes = np.zeros((len(scene.materials), _path.LOBE_COLUMNS))
    for m, material in enumerate(scene.materials):
        row = lobes[m]
        row[_path.LOBE_DIFFUSE] = material.k_d * float(np.mean(np.abs(sampling.diffuse[m])))
        row[_path.LOBE_SPECULAR] = material.k_s
        row[_path.LOBE_MIRROR] = material.k_r
        row[_path.LOBE_TRANSMIT] = material.k_t
        total = row.sum()
        if total > 0.0:
            row /= total
    return lobes


def path_tracing(scene: Scene, sampling: SpectralSampling, hero_samples: int = 0) -> PathTracing:
    """The PathTracing of ``scene``: its emitting spheres and meshes as emitters (an emitting plane is refused by the
    parser in path mode: it has no area to sample)."""
    soup = scene.triangle_soup
    spheres = [o for o in scene.objects if isinstance(o, Sphere)]
    meshes = [o for o in scene.objects if isinstance(o, Mesh)]
    sphere_emitter = np.full(len(spheres), -1, np.int64)
    triangle_emitter = np.full(soup.triangles.shape[0], -1, np.int64)
    emitter_sphere, first, stop, triangles, cdf, area = [], [], [], [], [], []
    for s, sphere in enumerate(spheres):
        if scene.materials[sphere.material].emits:
            sphere_emitter[s] = len(emitter_sphere)
            emitter_sphere.append(s)
            first.append(len(triangles))
            stop.append(len(triangles))
            area.append(4.0 * np.pi * sphere.radius**2)
    triangle_mesh = soup.vertex_mesh[soup.triangles[:, 0]] if soup.triangles.size else np.zeros(0, np.int64)
    for i, mesh in enumerate(meshes):
        if not scene.materials[mesh.material].emits:
            continue
        own = np.flatnonzero(triangle_mesh == i)
        corners = soup.vertices[soup.triangles[own]]
        areas = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
        triangle_emitter[own] = len(emitter_sphere)
        emitter_sphere.append(-1)
        first.append(len(triangles))
        triangles.extend(own.tolist())
        stop.append(len(triangles))
        shares = np.cumsum(areas) / areas.sum()
        shares[-1] = 1.0
        cdf.extend(shares.tolist())
        area.append(float(areas.sum()))
    settings = scene.render
    return PathTracing(lobe_probabilities(scene, sampling), np.array(emitter_sphere, np.int64), np.array(first, np.int64),
                       np.array(stop, np.int64), np.array(triangles, np.int64), np.array(cdf, np.float64),
                       np.array(area, np.float64), sphere_emitter, triangle_emitter, settings.light_samples,
                       settings.min_bounces, settings.max_bounces, settings.samples_per_pixel, settings.seed, hero_samples)


@dataclass
class PathIllumination(Illumination):
    """trace_paths on a method's SpectralSampling (hero: hero_samples wavelengths drawn per path by hero_cdf): traces
    its own rays, band by band, and states every pixel's standard error."""

    sampling: SpectralSampling = field(kw_only=True)
    paths: PathConstants = field(kw_only=True)
    tracing: PathTracing = field(kw_only=True)
    hero_cdf: FloatArray = field(kw_only=True, default_factory=lambda: np.empty(0))
    estimates_error: ClassVar[bool] = True

    @classmethod
    def of(cls, scene: Scene, spectra: tuple[SpectralSampling, EmittedSpectra], hero_samples: int = 0) -> PathIllumination:
        sampling, _ = spectra
        band_centres = sampling.band_centres if not hero_samples else np.empty(0)
        return cls(ShadingConstants.of(scene.materials, scene.lights), band_centres, hero_samples or sampling.wavelengths.size,
                   maps=texture_maps(scene.textures), sampling=sampling, paths=path_constants(scene, spectra),
                   tracing=path_tracing(scene, sampling, hero_samples),
                   hero_cdf=hero_cdf(sampling.wavelengths) if hero_samples else np.empty(0))

    def render_rows(self, scene: Scene, width: int, height: int, row_start: int, row_stop: int, xyz_out: FloatArray,
                    spectral_out: np.ndarray, bound_out: FloatArray, parallel: bool = True,
                    error_out: FloatArray | None = None) -> float:
        """As Illumination.render_rows, and error_out (N, 3) the standard error of each pixel's XYZ."""
        shapes, mesh, _ = kernel_scene(scene.camera, scene.objects, scene.lights, width, height, scene.triangle_soup,
                                       scene.uv_repeat)
        error = error_out if error_out is not None else np.empty_like(xyz_out)
        (in_parallel if parallel else serially)(
            _path.trace_paths, _kernel_tuple(shapes), _kernel_tuple(mesh), self._constants, self._sampling, self._paths,
            self._tracing, self._cdf, row_start * width, row_start, row_stop, xyz_out, error, spectral_out)
        return 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self._constants, self._sampling = _kernel_tuple(self.constants), _kernel_tuple(self.sampling)
        self._paths, self._tracing = _kernel_tuple(self.paths), _kernel_tuple(self.tracing)
        self._cdf = np.require(self.hero_cdf, np.float64, ["C", "W"])
