"""Cameras, shapes and the geometry pass (rays → per-pixel N, L_p, V, U_p, S_p, material).

Pixel (row j, column i) of a W×H image is sampled through its centre:
x = (2(i+½)/W − 1)·h·W/H, y = (1 − 2(j+½)/H)·h along the camera's right and up
axes, with h = tan(fov/2) (perspective) or height/2 (orthographic, parallel rays).
Row 0 is the top of the image. Lengths are in scene units, angles in degrees.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, fields
from functools import lru_cache
from typing import Any

import numpy as np

from ._kernels import bvh as _bvh
from ._kernels import geometry as _geometry
from ._types import FloatArray
from .illumination import DirectionalLight, PointLight

__all__ = ["MISS", "SHADING_MODELS", "TILE", "Camera", "GeometryBuffer", "Mesh", "Plane", "Sphere", "TriangleSoup", "trace",
           "trace_bands", "trace_points", "triangle_soup"]

MISS = _geometry.MISS
TILE = _geometry._TILE  # rows and columns of a culling tile: bands of whole tiles waste no rays
SHADING_MODELS = {
    "flat": _geometry.SHADING_FLAT,  # one normal per face
    "gouraud": _geometry.SHADING_GOURAUD,  # illumination at the vertices, interpolated across the face
    "phong": _geometry.SHADING_PHONG,  # normals interpolated, illumination per pixel
}
Vector = tuple[float, float, float]


def _unit(vector: np.ndarray, what: str) -> FloatArray:
    length = float(np.linalg.norm(vector))
    if not (math.isfinite(length) and length > 0.0):
        raise ValueError(f"{what} must be a finite non-zero vector, got {tuple(vector)}")
    return np.asarray(vector, dtype=np.float64) / length


@dataclass(frozen=True)
class Camera:
    """A pinhole (``perspective``, vertical ``fov_deg``) or ``orthographic`` (``height``) camera."""

    position: Vector = (0.0, 0.0, 6.0)
    look_at: Vector = (0.0, 0.0, 0.0)
    up: Vector = (0.0, 1.0, 0.0)
    type: str = "perspective"
    fov_deg: float = 40.0
    height: float = 2.0

    def __post_init__(self) -> None:
        if self.type not in ("perspective", "orthographic"):
            raise ValueError(f"camera type must be 'perspective' or 'orthographic', got '{self.type}'")
        if self.type == "perspective" and not 0.0 < self.fov_deg < 180.0:
            raise ValueError(f"fov must lie in (0, 180) degrees, got {self.fov_deg}")
        if self.type == "orthographic" and not self.height > 0.0:
            raise ValueError(f"orthographic height must be > 0, got {self.height}")
        self.basis()

    def basis(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Unit forward, right and up vectors (right = forward × up)."""
        forward = _unit(np.subtract(self.look_at, self.position), "look_at − position")
        right = np.cross(forward, _unit(np.asarray(self.up, dtype=np.float64), "up"))
        right = _unit(right, "forward × up (up must not be parallel to the view direction)")
        return forward, right, np.cross(right, forward)

    @lru_cache(maxsize=16)  # noqa: B019 (frozen and small: a render's bands share one array)
    def as_array(self, width: int, height: int) -> FloatArray:
        """The kernels' camera row (_kernels/geometry.py, trace_pixels); shared, not to be modified."""
        forward, right, up = self.basis()
        half = math.tan(math.radians(self.fov_deg) / 2) if self.type == "perspective" else self.height / 2
        orthographic = 1.0 if self.type == "orthographic" else 0.0
        return np.concatenate([self.position, forward, right, up, [half, width / height, orthographic, 0.0]])


@dataclass(frozen=True)
class Sphere:
    center: Vector
    radius: float
    material: int


@dataclass(frozen=True)
class Plane:
    """The infinite plane through ``point`` with normal ``normal`` (shaded two-sided)."""

    point: Vector
    normal: Vector
    material: int


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh in world space: vertices (V, 3), unit shading normals (V, 3),
    triangles (T, 3) vertex indices; ``shading`` one of SHADING_MODELS."""

    vertices: FloatArray
    normals: FloatArray
    triangles: np.ndarray
    material: int
    shading: str = "phong"
    name: str = ""


@dataclass(frozen=True, eq=False)
class TriangleSoup:
    """Every mesh of a scene in one array set, with its BVH (see _kernels/bvh.py)."""

    vertices: FloatArray
    normals: FloatArray
    triangles: np.ndarray
    material: np.ndarray
    shading: np.ndarray
    vertex_material: np.ndarray
    bvh: tuple[np.ndarray, ...]
    build_seconds: float

    @classmethod
    def from_objects(cls, objects: tuple[Sphere | Plane | Mesh, ...]) -> TriangleSoup:
        meshes = [o for o in objects if isinstance(o, Mesh)]
        offsets = np.cumsum([0] + [m.vertices.shape[0] for m in meshes])
        vertices = np.concatenate([m.vertices for m in meshes] + [np.zeros((0, 3))])
        normals = np.concatenate([m.normals for m in meshes] + [np.zeros((0, 3))])
        triangles = np.concatenate([m.triangles + o for m, o in zip(meshes, offsets, strict=False)] + [np.zeros((0, 3), np.int64)]).astype(np.int64)
        material = np.concatenate([np.full(len(m.triangles), m.material) for m in meshes] + [np.zeros(0)]).astype(np.int32)
        shading = np.concatenate([np.full(len(m.triangles), SHADING_MODELS[m.shading]) for m in meshes] + [np.zeros(0)]).astype(np.int8)
        vertex_material = np.concatenate([np.full(len(m.vertices), m.material) for m in meshes] + [np.zeros(0)]).astype(np.int32)
        started = time.perf_counter()
        if len(triangles):
            bvh = _bvh.build_bvh(np.ascontiguousarray(vertices), np.ascontiguousarray(triangles))
        else:
            bvh = (np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2), np.int64), np.zeros((0, 2), np.int64))
        return cls(vertices, normals, triangles, material, shading, vertex_material, bvh, time.perf_counter() - started)

    def kernel_mesh(self) -> tuple[np.ndarray, ...]:
        return (self.vertices, self.triangles, *self.bvh)

    @property
    def gouraud_vertices(self) -> np.ndarray:
        """Indices of the vertices of Gouraud-shaded triangles."""
        return np.unique(self.triangles[self.shading == SHADING_MODELS["gouraud"]])


@lru_cache(maxsize=8)
def triangle_soup(objects: tuple[Sphere | Plane | Mesh, ...]) -> TriangleSoup:
    """The TriangleSoup of ``objects``, built once: scenes that share their objects
    (auto's probes, a render at another size) share one BVH."""
    return TriangleSoup.from_objects(objects)


@dataclass(frozen=True)
class GeometryBuffer:
    """Per-pixel output of the geometry pass for rows [row_start, row_stop), flattened.

    material_id (N,) int32, MISS where the ray escapes; normal, to_viewer (N, 3)
    unit vectors; to_light (N, P, 3) unit vectors; light_distance (N, P) scene
    units (inf for directional lights); visibility (N, P) shadow factor S ∈ {0, 1};
    triangle (N,) the Gouraud triangle hit (-1: none) and barycentric (N, 2) its (u, v).
    Entries of missed pixels (material_id MISS) are undefined.
    """

    material_id: np.ndarray
    normal: FloatArray
    to_viewer: FloatArray
    to_light: FloatArray
    light_distance: FloatArray
    visibility: FloatArray
    triangle: np.ndarray
    barycentric: FloatArray

    @classmethod
    def empty(cls, n_pixels: int, n_lights: int) -> GeometryBuffer:
        return cls(
            material_id=np.empty(n_pixels, dtype=np.int32), normal=np.empty((n_pixels, 3)),
            to_viewer=np.empty((n_pixels, 3)), to_light=np.empty((n_pixels, n_lights, 3)),
            light_distance=np.empty((n_pixels, n_lights)), visibility=np.empty((n_pixels, n_lights)),
            triangle=np.empty(n_pixels, dtype=np.int64), barycentric=np.empty((n_pixels, 2)),
        )

    def head(self, n_pixels: int) -> GeometryBuffer:
        """Views of the first ``n_pixels`` entries."""
        return GeometryBuffer(*(getattr(self, f.name)[:n_pixels] for f in fields(self)))


@lru_cache(maxsize=8)
def _shape_arrays(objects: tuple[Sphere | Plane | Mesh, ...]) -> tuple[FloatArray, np.ndarray, FloatArray, np.ndarray]:
    """Sphere rows (centre, radius), plane rows (point, unit normal) and their materials; shared, not to be modified."""
    spheres = [o for o in objects if isinstance(o, Sphere)]
    planes = [o for o in objects if isinstance(o, Plane)]
    sphere_rows = np.array([[*s.center, s.radius] for s in spheres], dtype=np.float64).reshape(-1, 4)
    plane_rows = np.array(
        [[*p.point, *_unit(np.asarray(p.normal, dtype=np.float64), "plane normal")] for p in planes],
        dtype=np.float64,
    ).reshape(-1, 6)
    return (sphere_rows, np.array([s.material for s in spheres], dtype=np.int32),
            plane_rows, np.array([p.material for p in planes], dtype=np.int32))


def _light_arrays(lights: tuple[PointLight | DirectionalLight, ...]) -> tuple[FloatArray, np.ndarray, np.ndarray]:
    vectors = np.array(
        [
            light.position if isinstance(light, PointLight) else _unit(np.asarray(light.direction, dtype=np.float64), "light direction")
            for light in lights
        ],
        dtype=np.float64,
    ).reshape(-1, 3)
    directional = np.array([isinstance(light, DirectionalLight) for light in lights], dtype=np.int8)
    shadows = np.array([light.shadows for light in lights], dtype=np.int8)
    return vectors, directional, shadows


def trace(
    camera: Camera,
    objects: tuple[Sphere | Plane | Mesh, ...],
    lights: tuple[PointLight | DirectionalLight, ...],
    width: int,
    height: int,
    rows: tuple[int, int] | None = None,
    soup: TriangleSoup | None = None,
    out: GeometryBuffer | None = None,
) -> GeometryBuffer:
    """Cast one ray through each pixel centre of rows ``rows`` (default: all) and one shadow ray per light.

    Parameters
    ----------
    camera, objects, lights : the scene (object ``material`` is an index).
    width, height : image size in pixels.
    rows : (start, stop) row range, for banded rendering.
    soup : the objects' meshes with their BVH (built here when not given).
    out : a buffer of at least that many pixels to write into (a band loop reuses one:
        fresh pages cost more than the tracing itself).

    Returns
    -------
    GeometryBuffer for (stop − start)·width pixels, row-major (views into ``out`` if given).
    """
    scene = _kernel_scene(camera, objects, lights, width, height, soup)
    row_start, row_stop = rows if rows is not None else (0, height)
    if not 0 <= row_start < row_stop <= height:
        raise ValueError(f"rows must satisfy 0 ≤ start < stop ≤ {height}, got {rows}")
    n_pixels, n_lights = (row_stop - row_start) * width, len(lights)
    if out is None:
        out = GeometryBuffer.empty(n_pixels, n_lights)
    elif out.material_id.shape[0] < n_pixels or out.to_light.shape[1] != n_lights:
        raise ValueError(f"out holds {out.material_id.shape[0]} pixels × {out.to_light.shape[1]} lights, "
                         f"need {n_pixels} × {n_lights}")
    return _trace_rows(scene, row_start, row_stop, out)


def _kernel_scene(camera: Camera, objects: tuple[Sphere | Plane | Mesh, ...],
                  lights: tuple[PointLight | DirectionalLight, ...], width: int, height: int,
                  soup: TriangleSoup | None) -> tuple[Any, ...]:
    """The scene arguments of _geometry.trace_pixels (the BVH built here when ``soup`` is None),
    built once per render rather than per band."""
    if width < 1 or height < 1:
        raise ValueError(f"image size must be at least 1×1, got {width}×{height}")
    soup = soup if soup is not None else triangle_soup(objects)
    spheres, sphere_material, planes, plane_material = _shape_arrays(objects)
    return (camera.as_array(width, height), width, height, spheres, sphere_material, planes, plane_material,
            soup.kernel_mesh(), soup.normals, soup.material, soup.shading, *_light_arrays(lights))


def _trace_rows(scene: tuple[Any, ...], row_start: int, row_stop: int, out: GeometryBuffer) -> GeometryBuffer:
    """trace_pixels for rows [row_start, row_stop) into the head of ``out`` (the whole of it when it fits exactly)."""
    camera, width, height, *shapes = scene
    n_pixels = (row_stop - row_start) * width
    buffer = out if out.material_id.shape[0] == n_pixels else out.head(n_pixels)
    _geometry.trace_pixels(
        camera, width, height, row_start, row_stop, *shapes,
        buffer.material_id, buffer.normal, buffer.to_viewer,
        buffer.to_light, buffer.light_distance, buffer.visibility, buffer.triangle, buffer.barycentric,
    )
    return buffer


def trace_bands(
    camera: Camera,
    objects: tuple[Sphere | Plane | Mesh, ...],
    lights: tuple[PointLight | DirectionalLight, ...],
    width: int,
    height: int,
    band_rows: int,
    soup: TriangleSoup | None = None,
) -> Iterator[tuple[int, int, GeometryBuffer]]:
    """``trace`` band by band of ``band_rows`` rows into one reused buffer (fresh pages would cost
    more than the tracing): yields (row_start, row_stop, geometry), each overwritten by the next band."""
    scene = _kernel_scene(camera, objects, lights, width, height, soup)
    buffer = GeometryBuffer.empty(min(band_rows, height) * width, len(lights))
    for row_start in range(0, height, band_rows):
        row_stop = min(row_start + band_rows, height)
        yield row_start, row_stop, _trace_rows(scene, row_start, row_stop, buffer)


def trace_points(
    camera: Camera,
    objects: tuple[Sphere | Plane | Mesh, ...],
    lights: tuple[PointLight | DirectionalLight, ...],
    points: FloatArray,
    normals: FloatArray,
    soup: TriangleSoup,
) -> GeometryBuffer:
    """The geometry pass at given surface points with given normals (Gouraud vertices); material_id unset (0)."""
    count, n_lights = points.shape[0], len(lights)
    spheres, _, planes, _ = _shape_arrays(objects)
    light_vectors, directional, shadows = _light_arrays(lights)
    buffer = GeometryBuffer.empty(count, n_lights)
    buffer.material_id[:], buffer.triangle[:], buffer.barycentric[:] = 0, -1, 0.0
    _geometry.trace_points(
        camera.as_array(1, 1), np.ascontiguousarray(points), np.ascontiguousarray(normals), spheres, planes,
        soup.kernel_mesh(), light_vectors, directional, shadows,
        buffer.normal, buffer.to_viewer, buffer.to_light, buffer.light_distance, buffer.visibility,
    )
    return buffer
