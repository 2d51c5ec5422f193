"""Read triangle meshes (PLY, OBJ, STL, legacy VTK, VTP) with pyvista, once mesh_files has checked the file.

VTK's own messages stay off the terminal: its first error while reading is one MeshError.
Polygons are triangulated; shading normals come from the file's point normals or
are computed by pyvista (``smooth = false``: every face keeps its own normal, the
faceted look). Texture coordinates are the file's active ones, as pyvista reads them.
An optional transform scales (uniformly), rotates (degrees about x,
then y, then z) and translates, in that order.
"""

from __future__ import annotations

import logging
import re
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .geometry import Mesh
from .mesh_files import MeshError, check_mesh_file
from .schema import check_fields, rule

__all__ = ["MeshError", "Transform", "load_mesh"]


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
        from scipy.spatial.transform import Rotation  # half a second to import: only meshes read it

        rotation = Rotation.from_euler("xyz", self.rotate_deg, degrees=True)
        return rotation.apply(points * self.scale) + np.asarray(self.translate), rotation.apply(normals)


_VTK_PLACE = re.compile(r"^\w[\w ]*: In .*?, line \d+\s*(\w+ \(0x[0-9a-fA-F]+\): )?")  # "ERROR: In x.cxx, line 9\nvtkY (0x1): "


def _held_back(record: logging.LogRecord) -> bool:
    return False


@contextmanager
def _vtk_errors(path: Path, doing: str, warned: bool) -> Iterator[None]:
    """VTK's messages held back meanwhile (pyvista relays them to the root logger and as warnings); its first error
    (with ``warned``, also a warning that reports one, as the legacy reader's "Error reading binary data!" does), or
    the exception pyvista raised, becomes one MeshError line."""
    import pyvista

    root, failure = logging.getLogger(), None
    root.addFilter(_held_back)
    try:
        with pyvista.vtk_verbosity("off"), pyvista.VtkErrorCatcher(send_to_logging=False) as caught, warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                yield
            except Exception as error:  # pyvista raises many kinds (VTKExecutionError, ValueError, OSError)
                failure = str(error)
    finally:
        root.removeFilter(_held_back)
    events = caught.error_events + [event for event in caught.warning_events if warned and "error" in event.alert.lower()]
    if events or failure:
        text = _VTK_PLACE.sub("", (events[0].alert if events else failure).strip(), count=1).strip()
        raise MeshError(f"mesh {path}: VTK failed {doing} it: {text.splitlines()[0] if text else 'no reason given'}")


def _read(path: Path):  # type: ignore[no-untyped-def]
    import pyvista

    check_mesh_file(path)
    with _vtk_errors(path, "reading", warned=True):
        data = pyvista.get_reader(path).read()
    if isinstance(data, pyvista.MultiBlock):
        data = data.combine()
    if not hasattr(data, "extract_surface"):
        raise MeshError(f"mesh {path}: not a surface or volume mesh")
    _check_cells(data, path)
    with _vtk_errors(path, "extracting the surface of", warned=False):
        return data.extract_surface() if not isinstance(data, pyvista.PolyData) else data


def _check_cells(data, path: Path) -> None:  # type: ignore[no-untyped-def]
    """MeshError unless every cell's point ids, and the offsets into them, exist: VTK's filters read past the
    arrays otherwise."""
    import pyvista

    if isinstance(data, pyvista.PolyData):
        cells = [data.GetVerts(), data.GetLines(), data.GetPolys(), data.GetStrips()]
    elif isinstance(data, pyvista.UnstructuredGrid):
        cells = [data.GetCells()]
    else:
        return
    for array in cells:
        ids, offsets = pyvista.convert_array(array.GetConnectivityArray()), pyvista.convert_array(array.GetOffsetsArray())
        if offsets.size and (offsets[0] != 0 or offsets[-1] != ids.size or np.any(np.diff(offsets) < 0)):
            raise MeshError(f"mesh {path}: its cells' offsets do not run from 0 to the {ids.size} point ids they index")
        bad = (ids < 0) | (ids >= data.n_points)
        if np.any(bad):
            raise MeshError(f"mesh {path}: a cell refers to point {int(ids[np.argmax(bad)])} (counting from 0), but the mesh has "
                            f"{data.n_points} points")


def load_mesh(path: str | Path, material: int, shading: str = "phong", smooth: bool = True, transform: Transform | None = None) -> Mesh:
    """Read ``path`` into a world-space Mesh (see the module docstring)."""
    path = Path(path)
    surface = _read(path)
    if surface.n_points == 0 or surface.n_cells == 0:
        raise MeshError(f"mesh {path}: no points or no cells")
    if not np.all(np.isfinite(surface.points)):
        raise MeshError(f"mesh {path}: NaN or infinite vertex coordinates")
    with _vtk_errors(path, "triangulating", warned=False):
        triangulated = surface.triangulate()
    triangles = _triangles(triangulated)
    if triangles.size == 0:
        raise MeshError(f"mesh {path}: no faces (only points or lines)")
    uv = _texture_coordinates(triangulated, path)
    if smooth:
        has_normals = "Normals" in triangulated.point_data and np.all(np.isfinite(triangulated.point_data["Normals"]))
        with _vtk_errors(path, "computing the normals of", warned=False):
            with_normals = triangulated if has_normals else triangulated.compute_normals(
                point_normals=True, cell_normals=False, split_vertices=False, consistent_normals=False, auto_orient_normals=False)
        if "Normals" not in with_normals.point_data:  # a file whose own normals' name is not text
            raise MeshError(f"mesh {path}: VTK computed no normals for it")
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


def _triangles(triangulated) -> np.ndarray:  # type: ignore[no-untyped-def]
    """(T, 3) the point ids of the triangles; a file's faces of fewer than three points, which triangulating leaves
    as they are, have no area and are left out."""
    import pyvista

    polys = triangulated.GetPolys()
    offsets, ids = pyvista.convert_array(polys.GetOffsetsArray()), pyvista.convert_array(polys.GetConnectivityArray())
    starts = offsets[:-1][np.diff(offsets) == 3]
    return ids[starts[:, None] + np.arange(3)].astype(np.int64)


def _texture_coordinates(surface, path: Path) -> np.ndarray:  # type: ignore[no-untyped-def]
    """(V, 2) the surface's active texture coordinates, or (0, 2) where it has none."""
    uv = surface.active_texture_coordinates
    if uv is None:
        return np.zeros((0, 2))
    uv = np.asarray(uv, dtype=np.float64)
    if uv.shape != (surface.n_points, 2) or not np.all(np.isfinite(uv)):
        raise MeshError(f"mesh {path}: texture coordinates of shape {uv.shape} or with NaN; expected finite (u, v) per vertex")
    return uv
