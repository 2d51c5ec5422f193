"""Global illumination (render.indirect = "path"): the set-up of the path-tracing kernel (_kernels/path.py).

A method's strategy gives its spectral samples; here they become the channels every path carries (all of them for
reference, grid, quadrature and rgb; hero's k wavelengths drawn per path); the scene's emitters are lights drawn
from the PathConstants' ``emitters`` (methods.emitters).
What path mode refuses, and why, is ``scene.path_refusal``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar, NamedTuple

import numpy as np

from .._jit import in_parallel, serially
from .._kernels import path as _path
from .._types import FloatArray
from ..geometry import kernel_scene
from ..illumination import ShadingConstants
from ..texture import texture_maps
from .sampling import EmittedSpectra, SpectralSampling, hero_cdf
from .shading import Illumination
from .transport import PathConstants, _kernel_tuple, path_constants

if TYPE_CHECKING:
    from ..scene import Scene

__all__ = ["PathIllumination", "PathTracing", "path_tracing"]


class PathTracing(NamedTuple):
    """What trace_paths reads beside the recursion's PathConstants (whose ``emitters`` it draws lights from).

    lobes (M, LOBE_COLUMNS) the probability of continuing a path by each lobe of a material (``lobe_probabilities``);
    min_bounces, max_bounces, paths_per_pixel, seed from ``render``; hero_samples the wavelengths a path carries (0:
    all of the sampling's).
    """

    lobes: FloatArray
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
    """The PathTracing of ``scene``."""
    settings = scene.render
    return PathTracing(lobe_probabilities(scene, sampling), settings.min_bounces, settings.max_bounces,
                       settings.samples_per_pixel, settings.seed, hero_samples)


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
