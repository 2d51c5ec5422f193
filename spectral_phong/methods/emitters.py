"""Emitters as lights: the tables the kernels draw points on an emitter from (``Emitters``), and, for the local and
Whitted modes, each of an emitter's render.light_samples draws as a light of its own.

An emitting sphere is one emitter, drawn by the cone it subtends; an emitting mesh is one, drawn by area, each
triangle by its share. In the local and Whitted modes a hit draws render.light_samples points on every emitter, and
each draw j of emitter e is light n_lights + e L + j: its spectrum E_λ (the emission times its intensity, at the
method's samples) a row after the point lights', its f_att 1 (``emitter_lights``). The kernel puts the draw's weight
1/(π p L), p its density per solid angle, where the point lights' f_att goes, so every light loop — sampled,
factorized, adaptive's interpolation — shades it as one more light: the spectral part stays exact wherever a point
light's does, and only the geometric factor is estimated.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .._kernels import phong as _phong
from .._types import FloatArray
from ..geometry import Mesh, Sphere
from ..illumination import ShadingConstants
from .sampling import EmittedSpectra, SpectralSampling

if TYPE_CHECKING:
    from ..scene import Scene

__all__ = ["Emitters", "emitter_lights", "emitter_rows", "lit_by_emitters", "scene_emitters"]


class Emitters(NamedTuple):
    """The emitters as _kernels/emitters.py reads them. Per emitter e < E: emitter_sphere (E,) its sphere (-1: a
    mesh), emitter_first, emitter_stop (E,) its triangles' range in emitter_triangles (T_e,) with emitter_cdf (T_e,)
    their cumulative area share, emitter_area (E,) its area, emitter_material (E,) its material; sphere_emitter (S,)
    and triangle_emitter (T,) the emitter of each sphere and triangle (-1: none); light_samples the draws per emitter
    at a shading point (render.light_samples; 0: the emitters are seen but light nothing)."""

    emitter_sphere: np.ndarray
    emitter_first: np.ndarray
    emitter_stop: np.ndarray
    emitter_triangles: np.ndarray
    emitter_cdf: FloatArray
    emitter_area: FloatArray
    sphere_emitter: np.ndarray
    triangle_emitter: np.ndarray
    emitter_material: np.ndarray
    light_samples: int

    @classmethod
    def none(cls) -> Emitters:
        empty = np.empty(0, np.int64)
        return cls(empty, empty, empty, empty, np.empty(0), np.empty(0), empty, empty, empty, 0)


def scene_emitters(scene: Scene) -> Emitters:
    """The Emitters of ``scene``: its emitting spheres and meshes (an emitting plane, which has no area to draw from,
    the parser allows only where render.light_samples is 0 in the local model)."""
    soup = scene.triangle_soup
    spheres = [o for o in scene.objects if isinstance(o, Sphere)]
    meshes = [o for o in scene.objects if isinstance(o, Mesh)]
    sphere_emitter = np.full(len(spheres), -1, np.int64)
    triangle_emitter = np.full(soup.triangles.shape[0], -1, np.int64)
    emitter_sphere, first, stop, triangles, cdf, area, material = [], [], [], [], [], [], []
    for s, sphere in enumerate(spheres):
        if scene.materials[sphere.material].emits:
            sphere_emitter[s] = len(emitter_sphere)
            emitter_sphere.append(s)
            first.append(len(triangles))
            stop.append(len(triangles))
            area.append(4.0 * np.pi * sphere.radius**2)
            material.append(sphere.material)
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
        material.append(mesh.material)
    return Emitters(np.array(emitter_sphere, np.int64), np.array(first, np.int64), np.array(stop, np.int64),
                    np.array(triangles, np.int64), np.array(cdf, np.float64), np.array(area, np.float64), sphere_emitter,
                    triangle_emitter, np.array(material, np.int64), scene.render.light_samples)


def lit_by_emitters(scene: Scene) -> int:
    """How many lights the emitters add in the local and Whitted modes: E × render.light_samples."""
    if not scene.render.light_samples:
        return 0
    return scene.render.light_samples * sum(scene.materials[o.material].emits for o in scene.objects
                                            if isinstance(o, (Sphere, Mesh)))


def emitter_rows(scene: Scene) -> range:
    """The light row of each emitter's first draw (``emitter_lights``' layout: draw j of emitter e is row
    n_lights + e L + j)."""
    return range(len(scene.lights), len(scene.lights) + lit_by_emitters(scene), max(scene.render.light_samples, 1))


def emitter_lights(scene: Scene, spectra: tuple[SpectralSampling, EmittedSpectra], constants: ShadingConstants
                   ) -> tuple[tuple[SpectralSampling, EmittedSpectra], ShadingConstants]:
    """``spectra`` and ``constants`` with each emitter draw a light after the point lights: its spectrum E_λ (the
    method's EmittedSpectra row of the emitter's material) and f_att 1."""
    count = lit_by_emitters(scene)
    if not count:
        return spectra, constants
    sampling, emitted = spectra
    emitters = scene_emitters(scene)
    rows = np.repeat(emitted.emission[emitters.emitter_material], emitters.light_samples, axis=0)
    none = np.zeros((count, _phong.ATTENUATION_COLUMNS))
    none[:, _phong.ATTENUATION_MODEL] = _phong.ATTENUATION_NONE
    return ((sampling._replace(light_spd=np.vstack([sampling.light_spd, rows])), emitted),
            constants._replace(attenuation=np.vstack([constants.attenuation, none])))
