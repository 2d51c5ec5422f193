"""Cameras, shapes and the geometry pass (rays → per-pixel N, L_p, V, U_p, S_p, material).

Pixel (row j, column i) of a W×H image is sampled through its centre:
x = (2(i+½)/W − 1)·h·W/H, y = (1 − 2(j+½)/H)·h along the camera's right and up
axes, with h = tan(fov/2) (perspective) or height/2 (orthographic, parallel rays).
Row 0 is the top of the image. Lengths are in scene units, angles in degrees.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from ._jit import in_parallel, serially
from ._kernels import bvh as _bvh
from ._kernels import geometry as _geometry
from ._types import FloatArray
from .illumination import DirectionalLight, PointLight
from .schema import SCENE_EXTENT, RuleError, check_fields, rule

__all__ = [
    "MISS",
    "SHADING_MODELS",
    "TILE",
    "Camera",
    "GeometryBuffer",
    "Mesh",
    "MeshArrays",
    "Plane",
    "Sphere",
    "TraceScene",
    "TriangleSoup",
    "trace",
    "trace_bands",
    "trace_rows",
    "sphere_texture_frame",
    "texture_coordinates",
    "trace_points",
    "triangle_soup",
]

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

    position: Vector = rule("position", "vector", (0.0, 0.0, 6.0), "the eye point")
    look_at: Vector = rule("look_at", "vector", (0.0, 0.0, 0.0), "the point at the image centre")
    up: Vector = rule("up", "vector", (0.0, 1.0, 0.0), "the direction that is up in the image", nonzero=True)
    type: str = rule("type", "choice", "perspective", "pinhole or parallel projection", choices=("perspective", "orthographic"))
    fov_deg: float = rule(
        "fov", "number", 40.0, "vertical field of view in degrees (perspective)", low=0.0, high=180.0, low_open=True, high_open=True
    )
    height: float = rule("height", "number", 2.0, "height of the view in scene units (orthographic)", low=0.0, low_open=True,
                          high=SCENE_EXTENT)

    def __post_init__(self) -> None:
        check_fields(self)
        self.basis()

    def basis(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Unit forward, right and up vectors (right = forward × up)."""
        forward = _unit(np.subtract(self.look_at, self.position), "look_at − position")
        right = np.cross(forward, _unit(np.asarray(self.up, dtype=np.float64), "up"))
        right = _unit(right, "forward × up (up must not be parallel to the view direction)")
        return forward, right, np.cross(right, forward)

    @lru_cache(maxsize=16)  # noqa: B019 (frozen and small: a render's bands share one array)
    def as_array(self, width: int, height: int) -> FloatArray:
        """The kernels' camera row (columns CAMERA_* of _kernels/geometry.py); shared, not to be modified."""
        forward, right, up = self.basis()
        row = np.zeros(_geometry.CAMERA_COLUMNS)
        for column, vector in (
            (_geometry.CAMERA_ORIGIN, self.position),
            (_geometry.CAMERA_FORWARD, forward),
            (_geometry.CAMERA_RIGHT, right),
            (_geometry.CAMERA_UP, up),
        ):
            row[column : column + 3] = vector
        perspective = self.type == "perspective"
        row[_geometry.CAMERA_HALF_HEIGHT] = math.tan(math.radians(self.fov_deg) / 2) if perspective else self.height / 2
        row[_geometry.CAMERA_ASPECT] = width / height
        row[_geometry.CAMERA_ORTHOGRAPHIC] = 0.0 if perspective else 1.0
        return row


_SMALLEST_RADIUS = 1e-5  # × (1 + |centre|): a hundred of the kernels' surface lifts


@dataclass(frozen=True)
class Sphere:
    """A sphere; ``material`` indexes the scene's materials."""

    center: Vector = rule("center", "vector", help="centre")
    radius: float = rule("radius", "number", help="radius in scene units", low=0.0,
                         low_open=True, high=SCENE_EXTENT)
    material: int = 0
    up: Vector = rule("up", "vector", (0.0, 1.0, 0.0), "textures: the pole at v = 1 (docs/scene.md, \"Texture coordinates\")",
                      nonzero=True)

    def __post_init__(self) -> None:
        check_fields(self)
        # Secondary rays start 1e-7 × (1 + |p|) off the surface: a sphere must be many such lifts across.
        smallest = _SMALLEST_RADIUS * (1.0 + math.hypot(*self.center))
        if self.radius < smallest:
            raise RuleError("radius", f"expected at least {smallest:.3g} for a sphere centred {math.hypot(*self.center):g} "
                                      f"from the origin (the ray tests' resolution there), got {self.radius:g}")


@dataclass(frozen=True)
class Plane:
    """The infinite plane through ``point`` with normal ``normal`` (shaded two-sided)."""

    point: Vector = rule("point", "vector", help="a point on the plane")
    normal: Vector = rule("normal", "vector", help="its normal (any length)", nonzero=True)
    material: int = 0
    u_axis: Vector | None = rule("u_axis", "vector", None, "textures: the direction of u in the plane (default: the world "
                                 "axis most nearly in it)", field_default=None, nonzero=True)
    texture_scale: float = rule("texture_scale", "number", 1.0, "textures: scene units per unit of u and v",
                                low=1.0 / SCENE_EXTENT, high=SCENE_EXTENT)

    def __post_init__(self) -> None:
        check_fields(self)
        self.texture_axes()

    def texture_axes(self) -> tuple[FloatArray, FloatArray]:
        """Unit u and v axes: u_axis made perpendicular to the normal, v = normal × u."""
        normal = _unit(np.asarray(self.normal, dtype=np.float64), "plane normal")
        if self.u_axis is None:
            axis = _least_aligned_axis(normal)
        else:
            axis = np.asarray(self.u_axis, dtype=np.float64)
        u = axis - (axis @ normal) * normal
        if not np.linalg.norm(u) > 1e-9 * np.linalg.norm(axis):
            raise RuleError("u_axis", f"must not be parallel to the normal, got {tuple(axis)}")
        u = _unit(u, "u_axis")
        return u, np.cross(normal, u)


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh in world space: vertices (V, 3), unit shading normals (V, 3),
    triangles (T, 3) vertex indices; ``shading`` one of SHADING_MODELS."""

    vertices: FloatArray
    normals: FloatArray
    triangles: np.ndarray
    material: int
    shading: str = rule(
        "shading", "choice", "phong", "flat, gouraud or phong shading (the lecture's shading models)", choices=tuple(SHADING_MODELS)
    )
    name: str = ""
    uv: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))

    def __post_init__(self) -> None:
        check_fields(self)


class MeshArrays(NamedTuple):
    """Every mesh triangle of a scene with its BVH, as the kernels read them (see _kernels/bvh.py).

    vertices (V, 3) world space; triangles (T, 3) vertex indices; order (T,) triangle
    indices in leaf order; node_min, node_max (K, 3) node bounds; child (K, 2) the
    children of an inner node; leaf (K, 2) the first entry of ``order`` and count of a leaf;
    edges (T, 9) each triangle's vertex a and edges b − a, c − a in leaf order (what the
    intersection test reads).
    """

    vertices: FloatArray
    triangles: np.ndarray
    order: np.ndarray
    node_min: FloatArray
    node_max: FloatArray
    child: np.ndarray
    leaf: np.ndarray
    edges: FloatArray


@dataclass(frozen=True, eq=False)
class TriangleSoup:
    """Every mesh of a scene in one array set, with its BVH (see _kernels/bvh.py)."""

    vertices: FloatArray
    normals: FloatArray
    triangles: np.ndarray
    material: np.ndarray
    shading: np.ndarray
    vertex_material: np.ndarray
    vertex_mesh: np.ndarray
    uv: FloatArray
    bvh: tuple[np.ndarray, ...]

    @classmethod
    def from_objects(cls, objects: tuple[Sphere | Plane | Mesh, ...]) -> TriangleSoup:
        meshes = [o for o in objects if isinstance(o, Mesh)]
        offsets = np.cumsum([0] + [m.vertices.shape[0] for m in meshes])
        vertices = np.concatenate([m.vertices for m in meshes] + [np.zeros((0, 3))])
        normals = np.concatenate([m.normals for m in meshes] + [np.zeros((0, 3))])
        triangles = np.concatenate([m.triangles + o for m, o in zip(meshes, offsets, strict=False)] + [np.zeros((0, 3), np.int64)]).astype(
            np.int64
        )
        material = np.concatenate([np.full(len(m.triangles), m.material) for m in meshes] + [np.zeros(0)]).astype(np.int32)
        shading = np.concatenate([np.full(len(m.triangles), SHADING_MODELS[m.shading]) for m in meshes] + [np.zeros(0)]).astype(np.int8)
        vertex_material = np.concatenate([np.full(len(m.vertices), m.material) for m in meshes] + [np.zeros(0)]).astype(np.int32)
        vertex_mesh = np.concatenate([np.full(len(m.vertices), i) for i, m in enumerate(meshes)] + [np.zeros(0)]).astype(np.int64)
        uv = np.concatenate([m.uv if len(m.uv) else np.zeros((len(m.vertices), 2)) for m in meshes] + [np.zeros((0, 2))])
        if len(triangles):
            bvh = _bvh.build_bvh(np.ascontiguousarray(vertices), np.ascontiguousarray(triangles))
        else:
            bvh = (np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2), np.int64), np.zeros((0, 2), np.int64),
                   np.zeros((0, 9)))
        return cls(vertices, normals, triangles, material, shading, vertex_material, vertex_mesh, uv, bvh)

    def kernel_mesh(self) -> MeshArrays:
        return MeshArrays(self.vertices, self.triangles, *self.bvh)

    def scaled_uv(self, mesh_repeat: tuple[float, ...]) -> FloatArray:
        """The vertices' texture coordinates times the texture repeat of their mesh (``mesh_repeat``, in mesh order)."""
        if not any(mesh_repeat):
            return np.zeros_like(self.uv)
        return self.uv * np.asarray(mesh_repeat, dtype=np.float64)[self.vertex_mesh][:, None]

    @property
    def gouraud_vertices(self) -> np.ndarray:
        """Indices of the vertices of Gouraud-shaded triangles."""
        return np.unique(self.triangles[self.shading == SHADING_MODELS["gouraud"]])


@lru_cache(maxsize=8)
def triangle_soup(objects: tuple[Sphere | Plane | Mesh, ...]) -> TriangleSoup:
    """The TriangleSoup of ``objects``, built once: scenes that share their objects
    (auto's probes, a render at another size) share one BVH."""
    return TriangleSoup.from_objects(objects)


class GeometryBuffer(NamedTuple):
    """Per-pixel output of the geometry pass (and input of the shading kernels), flattened.

    material_id (N,) int32, MISS where the ray escapes; normal, to_viewer (N, 3)
    unit vectors; to_light (N, P, 3) unit vectors; light_distance (N, P) scene
    units (inf for directional lights); visibility (N, P) shadow factor S ∈ {0, 1};
    triangle (N,) the Gouraud triangle hit (-1: none) and barycentric (N, 2) its (u, v);
    uv (N, 2) the texture coordinates, in repeats of the material's texture, and footprint (N,) the width of the
    pixel's ray cone there in the same units (both defined on textured surfaces; a footprint of 0 reads the
    texture unfiltered). Entries of missed pixels (material_id MISS) are undefined.
    """

    material_id: np.ndarray
    normal: FloatArray
    to_viewer: FloatArray
    to_light: FloatArray
    light_distance: FloatArray
    visibility: FloatArray
    triangle: np.ndarray
    barycentric: FloatArray
    uv: FloatArray
    footprint: FloatArray

    @classmethod
    def empty(cls, n_pixels: int, n_lights: int) -> GeometryBuffer:
        return cls(
            material_id=np.empty(n_pixels, dtype=np.int32),
            normal=np.empty((n_pixels, 3)),
            to_viewer=np.empty((n_pixels, 3)),
            to_light=np.empty((n_pixels, n_lights, 3)),
            light_distance=np.empty((n_pixels, n_lights)),
            visibility=np.empty((n_pixels, n_lights)),
            triangle=np.empty(n_pixels, dtype=np.int64),
            barycentric=np.empty((n_pixels, 2)),
            uv=np.empty((n_pixels, 2)),
            footprint=np.empty(n_pixels),
        )

    def head(self, n_pixels: int) -> GeometryBuffer:
        """Views of the first ``n_pixels`` entries."""
        return GeometryBuffer(*(array[:n_pixels] for array in self))


class TraceScene(NamedTuple):
    """The scene as the geometry kernels read it, built once per render (``kernel_scene``).

    camera (CAMERA_COLUMNS,) the camera row; width, height image size in pixels;
    spheres (S, SPHERE_COLUMNS) centre, radius and texture frame, sphere_material (S,) int32;
    planes (Q, PLANE_COLUMNS) point, unit normal and texture axes, plane_material (Q,) int32;
    mesh_normals (V, 3) unit shading normals of the mesh vertices, mesh_material (T,)
    int32 and mesh_shading (T,) int8 (SHADING_MODELS) per triangle (the triangles
    themselves are the MeshArrays passed beside it: numba cannot nest them in here),
    mesh_uv (V, 2) texture coordinates of the vertices in repeats of their texture;
    light_vectors (P, 3) a point light's position or the unit direction towards a
    directional one, light_directional and light_shadows (P,) int8 flags.
    """

    camera: FloatArray
    width: int
    height: int
    spheres: FloatArray
    sphere_material: np.ndarray
    planes: FloatArray
    plane_material: np.ndarray
    mesh_normals: FloatArray
    mesh_material: np.ndarray
    mesh_shading: np.ndarray
    mesh_uv: FloatArray
    light_vectors: FloatArray
    light_directional: np.ndarray
    light_shadows: np.ndarray


def _least_aligned_axis(direction: FloatArray) -> FloatArray:
    """The world axis most nearly perpendicular to the unit ``direction`` (the first of x, y, z on a tie)."""
    return np.eye(3)[int(np.argmin(np.abs(direction)))]


def sphere_texture_frame(sphere: Sphere) -> tuple[FloatArray, FloatArray]:
    """A sphere's unit pole w (its ``up``) and seam direction s ⟂ w: −z made perpendicular to w (the side
    away from a camera on +z), or −x where w is along z."""
    pole = _unit(np.asarray(sphere.up, dtype=np.float64), "sphere up")
    away = np.array([0.0, 0.0, -1.0]) if abs(pole[2]) < 1.0 - 1e-9 else np.array([-1.0, 0.0, 0.0])
    return pole, _unit(away - (away @ pole) * pole, "seam")


def texture_coordinates(shape: Sphere | Plane | Mesh, points: FloatArray, repeat: float = 1.0) -> FloatArray:
    """(N, 2) texture coordinates (u, v) of ``points`` on ``shape`` (a mesh: its vertices, the file's),
    in repeats of a texture (docs/scene.md, "Texture coordinates"); the ray caster computes the same."""
    if isinstance(shape, Mesh):
        return (shape.uv if len(shape.uv) else np.zeros((len(shape.vertices), 2))) * repeat
    if isinstance(shape, Plane):
        u_axis, v_axis = shape.texture_axes()
        offsets = np.asarray(points, dtype=np.float64) - np.asarray(shape.point)
        return np.stack([offsets @ u_axis, offsets @ v_axis], axis=1) * (repeat / shape.texture_scale)
    pole, seam = sphere_texture_frame(shape)
    normals = (np.asarray(points, dtype=np.float64) - np.asarray(shape.center)) / shape.radius
    turn = np.arctan2(normals @ np.cross(pole, seam), normals @ seam) / (2.0 * np.pi) % 1.0
    return np.stack([turn, 1.0 - np.arccos(np.clip(normals @ pole, -1.0, 1.0)) / np.pi], axis=1) * repeat


@lru_cache(maxsize=8)
def _shape_arrays(objects: tuple[Sphere | Plane | Mesh, ...], uv_repeat: tuple[float, ...]
                  ) -> tuple[FloatArray, np.ndarray, FloatArray, np.ndarray]:
    """Sphere rows, plane rows (columns SPHERE_*, PLANE_* of _kernels/geometry.py) and their materials, with
    ``uv_repeat`` the texture repeats per unit of each object's texture coordinates (0: untextured);
    shared, not to be modified."""
    spheres = [(o, r) for o, r in zip(objects, uv_repeat, strict=True) if isinstance(o, Sphere)]
    planes = [(o, r) for o, r in zip(objects, uv_repeat, strict=True) if isinstance(o, Plane)]
    sphere_rows = np.zeros((len(spheres), _geometry.SPHERE_COLUMNS))
    for row, (sphere, repeat) in zip(sphere_rows, spheres, strict=True):
        row[_geometry.SPHERE_CENTRE : _geometry.SPHERE_CENTRE + 3], row[_geometry.SPHERE_RADIUS] = sphere.center, sphere.radius
        pole, seam = sphere_texture_frame(sphere)
        row[_geometry.SPHERE_POLE : _geometry.SPHERE_POLE + 3], row[_geometry.SPHERE_SEAM : _geometry.SPHERE_SEAM + 3] = pole, seam
        row[_geometry.SPHERE_REPEAT] = repeat
    plane_rows = np.zeros((len(planes), _geometry.PLANE_COLUMNS))
    for row, (plane, repeat) in zip(plane_rows, planes, strict=True):
        row[_geometry.PLANE_POINT : _geometry.PLANE_POINT + 3] = plane.point
        row[_geometry.PLANE_NORMAL : _geometry.PLANE_NORMAL + 3] = _unit(np.asarray(plane.normal, dtype=np.float64), "plane normal")
        u_axis, v_axis = plane.texture_axes()
        row[_geometry.PLANE_U : _geometry.PLANE_U + 3] = u_axis * (repeat / plane.texture_scale)
        row[_geometry.PLANE_V : _geometry.PLANE_V + 3] = v_axis * (repeat / plane.texture_scale)
    return (
        sphere_rows,
        np.array([s.material for s, _ in spheres], dtype=np.int32),
        plane_rows,
        np.array([p.material for p, _ in planes], dtype=np.int32),
    )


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
    uv_repeat: tuple[float, ...] | None = None,
    parallel: bool = True,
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
    uv_repeat : per object, the texture repeats per unit of its texture coordinates (0 or None:
        untextured; ``Scene.uv_repeat``).
    parallel : on every worker thread, or (False) on this one, for a caller that is one of several.

    Returns
    -------
    GeometryBuffer for (stop − start)·width pixels, row-major (views into ``out`` if given).
    """
    scene = kernel_scene(camera, objects, lights, width, height, soup, uv_repeat)
    row_start, row_stop = rows if rows is not None else (0, height)
    if not 0 <= row_start < row_stop <= height:
        raise ValueError(f"rows must satisfy 0 ≤ start < stop ≤ {height}, got {rows}")
    n_pixels, n_lights = (row_stop - row_start) * width, len(lights)
    if out is None:
        out = GeometryBuffer.empty(n_pixels, n_lights)
    elif out.material_id.shape[0] < n_pixels or out.to_light.shape[1] != n_lights:
        raise ValueError(f"out holds {out.material_id.shape[0]} pixels × {out.to_light.shape[1]} lights, need {n_pixels} × {n_lights}")
    return trace_rows(scene, row_start, row_stop, out, parallel)


# The geometry kernel by (has a mesh, has textures): each compiles only the code it runs.
_TRACE_KERNELS = {(False, False): _geometry.trace_pixels, (True, False): _geometry.trace_mesh_pixels,
                  (False, True): _geometry.trace_textured_pixels, (True, True): _geometry.trace_textured_mesh_pixels}


def kernel_scene(
    camera: Camera,
    objects: tuple[Sphere | Plane | Mesh, ...],
    lights: tuple[PointLight | DirectionalLight, ...],
    width: int,
    height: int,
    soup: TriangleSoup | None,
    uv_repeat: tuple[float, ...] | None = None,
) -> tuple[TraceScene, MeshArrays, object]:
    """The TraceScene and MeshArrays of a render (the BVH built here when ``soup`` is None) and the
    geometry kernel for it (_TRACE_KERNELS): build it once per render and thread, not per band."""
    if width < 1 or height < 1:
        raise ValueError(f"image size must be at least 1×1, got {width}×{height}")
    soup = soup if soup is not None else triangle_soup(objects)
    uv_repeat = uv_repeat or (0.0,) * len(objects)
    spheres, sphere_material, planes, plane_material = _shape_arrays(objects, uv_repeat)
    mesh_repeat = tuple(r for o, r in zip(objects, uv_repeat, strict=True) if isinstance(o, Mesh))
    return (
        TraceScene(
            camera.as_array(width, height),
            width,
            height,
            spheres,
            sphere_material,
            planes,
            plane_material,
            soup.normals,
            soup.material,
            soup.shading,
            soup.scaled_uv(mesh_repeat),
            *_light_arrays(lights),
        ),
        soup.kernel_mesh(),
        _TRACE_KERNELS[len(soup.triangles) > 0, any(r > 0.0 for r in uv_repeat)],
    )


def trace_rows(scene: tuple[TraceScene, MeshArrays, object], row_start: int, row_stop: int, out: GeometryBuffer,
                parallel: bool = True) -> GeometryBuffer:
    """trace_pixels for rows [row_start, row_stop) into the head of ``out`` (the whole of it when it fits exactly),
    on every worker thread or on this one. The named tuples go in as plain ones, see ``methods.Illumination``."""
    shapes, mesh, kernel = scene
    n_pixels = (row_stop - row_start) * shapes.width
    buffer = out if out.material_id.shape[0] == n_pixels else out.head(n_pixels)
    (in_parallel if parallel else serially)(kernel, tuple(shapes), tuple(mesh), row_start, row_stop, tuple(buffer))
    return buffer


def trace_bands(
    camera: Camera,
    objects: tuple[Sphere | Plane | Mesh, ...],
    lights: tuple[PointLight | DirectionalLight, ...],
    width: int,
    height: int,
    band_rows: int,
    soup: TriangleSoup | None = None,
    starts: Iterable[int] | None = None,
    stop: int | None = None,
    uv_repeat: tuple[float, ...] | None = None,
) -> Iterator[tuple[int, int, GeometryBuffer]]:
    """``trace`` band by band of ``band_rows`` rows into one reused buffer (fresh pages would cost
    more than the tracing): yields (row_start, row_stop, geometry), each overwritten by the next band.

    By default every band, each traced on all worker threads; given ``starts`` (first rows of
    bands, e.g. an iterator that several threads share), those bands, each on this thread alone,
    ending at row ``stop`` at the latest (default: the image's last).
    """
    scene = kernel_scene(camera, objects, lights, width, height, soup, uv_repeat)
    buffer = GeometryBuffer.empty(min(band_rows, height) * width, len(lights))
    for row_start in range(0, height, band_rows) if starts is None else starts:
        row_stop = min(row_start + band_rows, height if stop is None else stop)
        yield row_start, row_stop, trace_rows(scene, row_start, row_stop, buffer, parallel=starts is None)


def trace_points(
    camera: Camera,
    objects: tuple[Sphere | Plane | Mesh, ...],
    lights: tuple[PointLight | DirectionalLight, ...],
    points: FloatArray,
    normals: FloatArray,
    soup: TriangleSoup,
) -> GeometryBuffer:
    """The geometry pass at given surface points with given normals (Gouraud vertices); material_id unset (0)."""
    count = points.shape[0]
    buffer = GeometryBuffer.empty(count, len(lights))
    buffer.material_id[:], buffer.triangle[:], buffer.barycentric[:], buffer.uv[:], buffer.footprint[:] = 0, -1, 0.0, 0.0, 0.0
    shapes, mesh, _ = kernel_scene(camera, objects, lights, 1, 1, soup)
    in_parallel(_geometry.trace_points, tuple(shapes), tuple(mesh), np.ascontiguousarray(points), np.ascontiguousarray(normals),
                tuple(buffer))
    return buffer
