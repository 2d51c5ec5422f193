"""Read triangle meshes with pyvista (every format ``pyvista.read`` reads: PLY, OBJ, STL, VTK/VTP, …).

Polygons are triangulated; shading normals come from the file's point normals or
are computed by pyvista (``smooth = false``: every face keeps its own normal, the
faceted look). Texture coordinates are the file's active ones, as pyvista reads them.
An optional transform scales (uniformly), rotates (degrees about x,
then y, then z) and translates, in that order.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from .geometry import Mesh
from .schema import check_fields, rule

__all__ = ["MeshError", "Transform", "load_mesh"]


class MeshError(ValueError):
    """A mesh file that cannot be used, with the reason."""


@dataclass(frozen=True)
class Transform:
    """Scale (uniform), then rotate (degrees about x, then y, then z), then translate."""

    translate: tuple[float, float, float] = rule("translate", "vector", (0.0, 0.0, 0.0), "offset, applied last")
    rotate_deg: tuple[float, float, float] = rule(
        "rotate", "vector", (0.0, 0.0, 0.0), "degrees about x, then y, then z, applied after the scale"
    )
    scale: float = rule("scale", "number", 1.0, "uniform scale, applied first", low=0.0, low_open=True)

    def __post_init__(self) -> None:
        check_fields(self)

    def apply(self, points: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rotation = Rotation.from_euler("xyz", self.rotate_deg, degrees=True)
        return rotation.apply(points * self.scale) + np.asarray(self.translate), rotation.apply(normals)


def _read(path: Path):  # type: ignore[no-untyped-def]
    import pyvista

    if not path.is_file():
        raise MeshError(f"mesh file {path} not found")
    pyvista.vtk_verbosity("off")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            data = pyvista.read(path)
        except Exception as error:  # pyvista raises many kinds for unknown or broken files
            raise MeshError(f"cannot read mesh {path}: {error}") from None
    if isinstance(data, pyvista.MultiBlock):
        data = data.combine()
    if not hasattr(data, "extract_surface"):
        raise MeshError(f"cannot read mesh {path}: not a surface or volume mesh")
    surface = data.extract_surface() if not isinstance(data, pyvista.PolyData) else data
    return surface


def load_mesh(path: str | Path, material: int, shading: str = "phong", smooth: bool = True, transform: Transform | None = None) -> Mesh:
    """Read ``path`` into a world-space Mesh (see the module docstring)."""
    path = Path(path)
    surface = _read(path)
    if surface.n_points == 0 or surface.n_cells == 0:
        raise MeshError(f"mesh {path} is empty or unreadable: no points or faces")
    if not np.all(np.isfinite(surface.points)):
        raise MeshError(f"mesh {path} has NaN or infinite vertex coordinates")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        triangulated = surface.triangulate()
    faces = np.asarray(triangulated.faces)
    if faces.size == 0:
        raise MeshError(f"mesh {path} has no faces (only points or lines)")
    triangles = faces.reshape(-1, 4)[:, 1:].astype(np.int64)
    uv = _texture_coordinates(triangulated, path)
    if smooth:
        has_normals = "Normals" in triangulated.point_data and np.all(np.isfinite(triangulated.point_data["Normals"]))
        with_normals = (
            triangulated
            if has_normals
            else triangulated.compute_normals(
                point_normals=True, cell_normals=False, split_vertices=False, consistent_normals=False, auto_orient_normals=False
            )
        )
        points, normals = (
            np.asarray(with_normals.points, dtype=np.float64),
            np.asarray(with_normals.point_data["Normals"], dtype=np.float64),
        )
    else:
        # Faceted: every triangle gets its own three vertices with the face normal.
        corners = np.asarray(triangulated.points, dtype=np.float64)[triangles]
        face_normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        points = corners.reshape(-1, 3)
        normals = np.repeat(face_normals, 3, axis=0)
        uv = uv[triangles].reshape(-1, 2) if len(uv) else uv
        triangles = np.arange(points.shape[0], dtype=np.int64).reshape(-1, 3)
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, lengths, out=np.zeros_like(normals), where=lengths > 0)
    if transform is not None:
        points, normals = transform.apply(points, normals)
    return Mesh(np.ascontiguousarray(points), np.ascontiguousarray(normals), np.ascontiguousarray(triangles), material, shading, str(path),
                np.ascontiguousarray(uv))


def _texture_coordinates(surface, path: Path) -> np.ndarray:  # type: ignore[no-untyped-def]
    """(V, 2) the surface's active texture coordinates, or (0, 2) where it has none."""
    uv = surface.active_texture_coordinates
    if uv is None:
        return np.zeros((0, 2))
    uv = np.asarray(uv, dtype=np.float64)
    if uv.shape != (surface.n_points, 2) or not np.all(np.isfinite(uv)):
        raise MeshError(f"mesh {path} has texture coordinates of shape {uv.shape} or with NaN; expected finite (u, v) per vertex")
    return uv
