"""3D views with pyvista: a scene coloured by its spectral render, and the Phong lobe.

``view_scene`` shows every object, seen from the scene camera at the render's size, as
a mesh whose vertices carry the sRGB of the direct light and emission there; glass is
drawn translucent and mirrors metallic, since direct light leaves them black.
``draw_lobe`` shows the lobe (R·V)^n as a polar surface over the hemisphere for light
incident at θ, beside its Fresnel-weighted variant F(θ) (R·V)^n for a chosen IOR. Both
render off screen when given a PNG, written as output.atomic_path writes a render's files.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from .colorimetry import integration_weights, xyz_to_srgb
from .fresnel import fresnel_reflectance, normal_incidence_reflectance, refractive_index
from .geometry import Mesh, Plane, Sphere, texture_coordinates, trace_points
from .grid import REFERENCE_GRID
from .illumination import PhongMaterial
from .methods import METHODS
from .output import atomic_path
from .scene import Scene

__all__ = ["draw_lobe", "view_scene"]

_PLANE_EXTENT = 6.0  # half-size of the quad that stands for an infinite plane
_GLASS_OPACITY = 0.3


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


def _srgb(scene: Scene, xyz: np.ndarray) -> np.ndarray:
    """Encoded sRGB in [0, 1] of XYZ relative to the scene white, adapted where render.adapt is set, as the render's PNG."""
    white = scene.white_xyz()
    return xyz_to_srgb(xyz, adapt_from_xy=white[:2] / white.sum() if scene.render.adapt else None, clip=True)


def _xyz(scene: Scene, radiance: np.ndarray) -> np.ndarray:
    """(3,) XYZ of a radiance on REFERENCE_GRID relative to the scene white, as the render normalises it."""
    return radiance @ integration_weights(REFERENCE_GRID, scene.render.observer, scene.white().on_grid(REFERENCE_GRID))


def _reflectance_srgb(scene: Scene, reflectance: np.ndarray) -> np.ndarray:
    """(3,) sRGB of a reflectance on REFERENCE_GRID lit by the scene white."""
    return _srgb(scene, _xyz(scene, reflectance * scene.white().on_grid(REFERENCE_GRID)))


def vertex_srgb(scene: Scene, points: np.ndarray, normals: np.ndarray, material: int, uv: np.ndarray) -> np.ndarray:
    """(V, 3) encoded sRGB of the direct light (factorized) plus the emission at each vertex, at texture coordinates ``uv``."""
    illumination = METHODS["factorized"].prepare_direct(scene)
    g = trace_points(scene.camera, scene.objects, scene.lights, points, normals, scene.triangle_soup)
    g.uv[:] = uv
    out, no_bands = np.empty((points.shape[0], 3)), np.empty((points.shape[0], 0), dtype=np.float32)
    illumination.illuminate(g._replace(material_id=np.full(points.shape[0], material, dtype=np.int32)), 0, out, no_bands)
    look = scene.materials[material]
    if look.emits:
        assert look.emission is not None
        out += _xyz(scene, look.emission.on_grid(REFERENCE_GRID) * look.emission_intensity)
    return _srgb(scene, out)


def mirror_srgb(scene: Scene, material: PhongMaterial) -> np.ndarray:
    """(3,) sRGB of a mirror's reflectance at normal incidence, k_r W_r(0°, λ), lit by the scene white."""
    weight = np.ones(REFERENCE_GRID.size)
    if material.specular != "constant":
        assert material.ior is not None
        weight = normal_incidence_reflectance(*material.ior.on_grid(REFERENCE_GRID))
    return _reflectance_srgb(scene, material.k_r * weight)


def glass_srgb(scene: Scene, material: PhongMaterial, thickness: float) -> np.ndarray:
    """(3,) sRGB of what a dielectric lets through at normal incidence, k_t (1 − F(0°, λ)) e^(−σ_λ d) over
    ``thickness`` d, lit by the scene white."""
    assert material.refraction_ior is not None
    n, _ = material.refraction_ior.on_grid(REFERENCE_GRID)
    sigma = 0.0 if material.absorption is None else material.absorption.on_grid(REFERENCE_GRID)
    transmittance = material.k_t * (1.0 - normal_incidence_reflectance(n)) * np.exp(-sigma * thickness)
    return _reflectance_srgb(scene, transmittance)


def _finish(plotter, screenshot: Path | None) -> Path | None:  # type: ignore[no-untyped-def]
    if screenshot is None:
        plotter.show()
        return None
    try:
        image = plotter.screenshot(None, return_img=True)
    finally:
        plotter.close()
    with atomic_path(screenshot) as temporary:
        Image.fromarray(image).save(temporary, format="PNG")
    return screenshot


def _look(material: PhongMaterial) -> str:
    """How view draws a material: "glass" (k_t > 0), "mirror" (k_r > 0), else "lit"; an emitter is always "lit"."""
    if material.emits:
        return "lit"
    return "glass" if material.k_t > 0.0 else "mirror" if material.k_r > 0.0 else "lit"


def _add_object(plotter, scene: Scene, points: np.ndarray, normals: np.ndarray, triangles: np.ndarray,  # type: ignore[no-untyped-def]
                material: int, uv: np.ndarray) -> None:
    surface = _pyvista().PolyData(points, faces=np.hstack([np.full((len(triangles), 1), 3), triangles]).ravel())
    look = _look(scene.materials[material])
    if look == "glass":
        tint = glass_srgb(scene, scene.materials[material], float(np.min(np.ptp(points, axis=0))))
        plotter.add_mesh(surface, color=tint, opacity=_GLASS_OPACITY, specular=1.0, specular_power=60.0, smooth_shading=True)
    elif look == "mirror":
        plotter.add_mesh(surface, color=mirror_srgb(scene, scene.materials[material]), pbr=True, metallic=1.0,
                         roughness=0.15, smooth_shading=True)
    else:
        surface.point_data["sRGB"] = np.round(vertex_srgb(scene, points, normals, material, uv) * 255).astype(np.uint8)
        plotter.add_mesh(surface, scalars="sRGB", rgb=True, lighting=False, show_scalar_bar=False)


def _studio(plotter, scene: Scene) -> None:  # type: ignore[no-untyped-def]
    """A white sky over a grey ground, up along the camera's up, for the mirrors to reflect; not drawn behind the scene."""
    elevation = np.linspace(90.0, -90.0, 64)  # the rows of an equirectangular map, top down
    grey = np.interp(elevation, [-90.0, -5.0, 5.0, 90.0], [0.3, 0.55, 0.9, 1.0])
    sky = np.broadcast_to(np.round(grey * 255).astype(np.uint8)[:, None, None], (64, 128, 3))
    texture = _pyvista().Texture(np.ascontiguousarray(sky))
    texture.mipmap = texture.interpolate = True  # what VTK's prefiltering of the reflections asks for
    plotter.set_environment_texture(texture, show_background=False)
    camera = scene.camera
    up = np.asarray(camera.up, float) / np.linalg.norm(camera.up)
    right = np.cross(np.subtract(camera.look_at, camera.position), up)
    plotter.renderer.SetEnvironmentUp(*up)
    plotter.renderer.SetEnvironmentRight(*(right / np.linalg.norm(right)))


def view_scene(scene: Scene, screenshot: Path | None = None) -> Path | None:
    """Open a window (or write ``screenshot``) of render.width × render.height of the scene's objects, seen from its
    camera: glass translucent and tinted by its transmittance, a mirror a metal of its reflectance, anything else
    (emitters included) coloured by its vertices' direct light and emission."""
    pv = _pyvista()
    plotter = pv.Plotter(off_screen=screenshot is not None, window_size=(scene.render.width, scene.render.height))
    plotter.set_background("black")
    for points, normals, triangles, material, uv in _object_meshes(scene):
        _add_object(plotter, scene, points, normals, triangles, material, uv)
    if any(_look(scene.materials[shape.material]) == "mirror" for shape in scene.objects):
        _studio(plotter, scene)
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
