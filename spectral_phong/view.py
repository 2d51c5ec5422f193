"""3D views with pyvista: a scene coloured by its spectral render, and the Phong lobe.

``view_scene`` shows every object as a mesh whose vertices carry the sRGB of the
illumination model evaluated there (the render's method on the scene's spectra,
seen from the scene camera). ``draw_lobe`` shows the lobe (R·V)^n as a polar
surface over the hemisphere for light incident at θ, beside its Fresnel-weighted
variant F(θ) (R·V)^n for a chosen IOR. Both render off screen when given a PNG.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from .colorimetry import xyz_to_srgb
from .fresnel import fresnel_reflectance, refractive_index
from .geometry import Mesh, Plane, Sphere, texture_coordinates, trace_points
from .methods import METHODS
from .scene import Scene

__all__ = ["draw_lobe", "view_scene"]

_PLANE_EXTENT = 6.0  # half-size of the quad that stands for an infinite plane


def _pyvista():  # type: ignore[no-untyped-def]
    import pyvista

    pyvista.vtk_verbosity("off")
    return pyvista


def _object_meshes(scene: Scene) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, int, np.ndarray]]:
    """(points, normals, triangles, material, texture coordinates) of every object, spheres and planes tessellated."""
    pv = _pyvista()
    meshes = []
    for shape, repeat in zip(scene.objects, scene.uv_repeat, strict=True):
        if isinstance(shape, Mesh):
            meshes.append((shape.vertices, shape.normals, shape.triangles, shape.material,
                           texture_coordinates(shape, shape.vertices, repeat)))
            continue
        if isinstance(shape, Sphere):
            surface = pv.Sphere(radius=shape.radius, center=shape.center, theta_resolution=96, phi_resolution=48)
        else:
            assert isinstance(shape, Plane)
            surface = pv.Plane(center=shape.point, direction=shape.normal, i_size=2 * _PLANE_EXTENT,
                               j_size=2 * _PLANE_EXTENT, i_resolution=80, j_resolution=80).triangulate()
        surface = surface.compute_normals(point_normals=True, cell_normals=False, auto_orient_normals=False)
        triangles = np.asarray(surface.faces).reshape(-1, 4)[:, 1:]
        points = np.asarray(surface.points, float)
        meshes.append((points, np.asarray(surface.point_data["Normals"], float), triangles, shape.material,
                       texture_coordinates(shape, points, repeat)))
    return meshes


def vertex_srgb(scene: Scene, points: np.ndarray, normals: np.ndarray, material: int, uv: np.ndarray) -> np.ndarray:
    """(V, 3) encoded sRGB of the illumination at each vertex (factorized), at texture coordinates ``uv``, clipped to [0, 1]."""
    illumination = METHODS["factorized"].prepare_direct(scene)
    g = trace_points(scene.camera, scene.objects, scene.lights, points, normals, scene.triangle_soup)
    g.uv[:] = uv
    out, no_bands = np.empty((points.shape[0], 3)), np.empty((points.shape[0], 0), dtype=np.float32)
    illumination.illuminate(g._replace(material_id=np.full(points.shape[0], material, dtype=np.int32)), 0, out, no_bands)
    return np.clip(xyz_to_srgb(out), 0.0, 1.0)


def _finish(plotter, screenshot: Path | None) -> Path | None:  # type: ignore[no-untyped-def]
    if screenshot is None:
        plotter.show()
        return None
    screenshot.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{screenshot.stem}.", suffix=".png", dir=screenshot.parent)
    os.close(handle)
    try:
        plotter.screenshot(temporary)
        os.replace(temporary, screenshot)
    finally:
        Path(temporary).unlink(missing_ok=True)
        plotter.close()
    return screenshot


def view_scene(scene: Scene, screenshot: Path | None = None, size: tuple[int, int] = (900, 700)) -> Path | None:
    """Open a window (or write ``screenshot``) of the scene's objects coloured by the spectral render."""
    pv = _pyvista()
    plotter = pv.Plotter(off_screen=screenshot is not None, window_size=size)
    plotter.set_background("black")
    for points, normals, triangles, material, uv in _object_meshes(scene):
        surface = pv.PolyData(points, faces=np.hstack([np.full((len(triangles), 1), 3), triangles]).ravel())
        surface.point_data["sRGB"] = (vertex_srgb(scene, points, normals, material, uv) * 255).astype(np.uint8)
        plotter.add_mesh(surface, scalars="sRGB", rgb=True, lighting=False, show_scalar_bar=False)
    camera = scene.camera
    plotter.camera.position, plotter.camera.focal_point, plotter.camera.up = camera.position, camera.look_at, camera.up
    if camera.type == "perspective":
        plotter.camera.view_angle = camera.fov_deg
    else:
        plotter.enable_parallel_projection()
        plotter.camera.parallel_scale = camera.height / 2
    return _finish(plotter, screenshot)


def lobe_surface(n: float, theta_deg: float, weight: np.ndarray | float = 1.0, resolution: int = 90) -> tuple[np.ndarray, np.ndarray]:
    """Points (θ_o, φ_o grid) at radius weight·(R·V)^n along each view direction V, and the radii."""
    t, p = np.meshgrid(np.linspace(0.0, np.pi / 2, resolution), np.linspace(0.0, 2 * np.pi, 2 * resolution), indexing="ij")
    view = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1)
    incidence = np.radians(theta_deg)
    mirror = np.array([-np.sin(incidence), 0.0, np.cos(incidence)])  # R: L reflected about N = z
    radius = np.asarray(weight) * np.clip(view @ mirror, 0.0, None) ** n
    return view * radius[..., None], radius


def draw_lobe(n: float, theta_deg: float, ior: str = "metal:Au", screenshot: Path | None = None) -> Path | None:
    """The lobe (R·V)^n for light at θ (left) and F(θ) (R·V)^n with ``ior`` at 550 nm (right)."""
    pv = _pyvista()
    n_ior, k_ior = refractive_index(ior).on_grid()
    fresnel = float(fresnel_reflectance(np.cos(np.radians(theta_deg)), n_ior[550 - 360], k_ior[550 - 360]))
    plotter = pv.Plotter(shape=(1, 2), off_screen=screenshot is not None, window_size=(1000, 500))
    incidence = np.radians(theta_deg)
    to_light = np.array([np.sin(incidence), 0.0, np.cos(incidence)])
    # VTK's text font has no Greek letters: the titles spell theta out.
    for column, (weight, title) in enumerate([(1.0, f"Phong lobe (R.V)^{n:g}, theta = {theta_deg:g} deg"),
                                              (fresnel, f"F(theta) (R.V)^{n:g}, {ior} at 550 nm: F = {fresnel:.3f}")]):
        plotter.subplot(0, column)
        points, radius = lobe_surface(n, theta_deg, weight)
        grid = pv.StructuredGrid(points[..., 0], points[..., 1], points[..., 2])
        grid.point_data["radius"] = radius.ravel(order="F")
        plotter.add_mesh(grid, scalars="radius", cmap="viridis", clim=[0, 1], show_scalar_bar=False)
        plotter.add_mesh(pv.Disc(inner=0, outer=1.0, c_res=64), color="lightgrey", opacity=0.4)
        plotter.add_mesh(pv.Arrow(start=to_light * 1.2, direction=-to_light, scale=1.2), color="orange")
        plotter.add_text(title, font_size=9)
        plotter.view_xz()
        plotter.camera.elevation = 20
    return _finish(plotter, screenshot)
