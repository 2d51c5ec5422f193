"""Triangle meshes: against the analytic sphere, shading models, mixed occlusion, bad files."""

import numpy as np
import pytest
import pyvista

import spectral_phong as sp
from spectral_phong.colorimetry import delta_e_2000
from spectral_phong.geometry import MISS, TriangleSoup, trace, trace_points

from .tolerances import MESH_SPHERE_DELTA_E


def sphere_scene(objects, materials=None, size=96, light=None):
    return sp.Scene.from_dict({
        "render": {"width": size, "height": size, "spectral_step": 0, "white": "illuminant:D65"},
        "camera": {"position": [0, 0, 6], "look_at": [0, 0, 0], "fov": 24},
        "ambient": {"intensity": 0.05},
        "lights": [light or {"type": "point", "position": [3, 4, 6], "spectrum": "illuminant:D65"}],
        "materials": materials or [{"name": "m", "diffuse": "colorchecker:orange", "k_d": 0.6, "k_s": 0.4, "n": 30}],
        "objects": objects,
    }, source="test")


def interior(covered):
    """Pixels whose 3×3 neighbourhood is covered: away from the silhouette, where facets differ."""
    inner = covered.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            inner &= np.roll(np.roll(covered, dy, axis=0), dx, axis=1)
    return inner


def test_tessellated_sphere_converges_to_the_analytic_sphere(tmp_path):
    analytic = sphere_scene([{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "m"}])
    reference = sp.render(analytic, "factorized").xyz
    inner = interior(np.any(reference > 0, axis=-1))
    errors = {}
    for resolution in (32, 64, 128, 256):
        path = tmp_path / f"sphere{resolution}.ply"
        pyvista.Sphere(radius=1.0, theta_resolution=resolution, phi_resolution=resolution).save(path)
        meshed = sphere_scene([{"type": "mesh", "path": str(path), "material": "m", "shading": "phong"}])
        xyz = sp.render(meshed, "factorized").xyz
        errors[resolution] = float(delta_e_2000(xyz[inner], reference[inner], analytic.white_xyz()).mean())
    assert errors[256] <= MESH_SPHERE_DELTA_E, errors
    assert errors[32] > errors[64] > errors[128] > errors[256], errors


def quad(tmp_path, name="quad.ply", size=2.0):
    """Two large triangles spanning a square in z = 0, normals +z."""
    half = size / 2
    points = np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]], dtype=float)
    mesh = pyvista.PolyData(points, faces=np.array([3, 0, 1, 2, 3, 0, 2, 3]))
    mesh.point_data["Normals"] = np.tile([0.0, 0.0, 1.0], (4, 1))
    path = tmp_path / name
    mesh.save(path)
    return path


def test_gouraud_misses_a_highlight_inside_a_large_triangle(tmp_path):
    path = quad(tmp_path)
    light = {"type": "point", "position": [0.2, 0.1, 3], "spectrum": "illuminant:D65"}
    materials = [{"name": "m", "diffuse": "colorchecker:blue", "k_d": 0.3, "k_s": 0.7, "n": 200}]
    camera_scene = lambda shading: sp.Scene.from_dict({  # noqa: E731
        "render": {"width": 64, "height": 64, "spectral_step": 0},
        "camera": {"position": [0, 0, 4], "look_at": [0, 0, 0], "fov": 30},
        "lights": [light], "materials": materials,
        "objects": [{"type": "mesh", "path": str(path), "material": "m", "shading": shading}],
    })
    phong, gouraud = (sp.render(camera_scene(s), "reference").xyz[..., 1] for s in ("phong", "gouraud"))
    # The highlight (R = V near the centre) is far from every vertex: Phong shows it,
    # Gouraud interpolates four dim corner values and loses it.
    assert phong.max() > 5 * gouraud.max()
    assert gouraud.max() > 0  # lit, but without its highlight


def test_flat_shading_gives_one_colour_per_face_under_a_directional_light(tmp_path):
    path = tmp_path / "ico.ply"
    pyvista.Icosahedron(radius=1.0).save(path)
    scene = sphere_scene([{"type": "mesh", "path": str(path), "material": "m", "shading": "flat"}],
                         materials=[{"name": "m", "diffuse": "colorchecker:green", "k_d": 0.8, "k_s": 0.0}],
                         light={"type": "directional", "direction": [0.3, 0.5, 1.0]}, size=128)
    xyz = sp.render(scene, "reference").xyz.reshape(-1, 3)
    g = trace(scene.camera, scene.objects, scene.lights, 128, 128)
    # Recover each pixel's face from the flat normal the geometry pass reports.
    faces = np.unique(np.round(g.normal[g.material_id != MISS], 9), axis=0, return_inverse=True)[1].ravel()
    colours = xyz[g.material_id != MISS]
    for face in np.unique(faces):
        values = colours[faces == face]
        np.testing.assert_allclose(values, np.broadcast_to(values[0], values.shape), rtol=1e-12)
    assert len(np.unique(faces)) >= 5


def card_scene(path, camera, size):
    """A unit card at height 1 over x ∈ [0, 1], a ball above its middle, the floor z = 0; sun overhead."""
    return sp.Scene.from_dict({
        "render": {"width": size, "height": size, "spectral_step": 0},
        "camera": camera,
        "lights": [{"type": "directional", "direction": [0, 0, 1]}],
        "materials": [{"name": "card"}, {"name": "ball"}, {"name": "floor"}],
        "objects": [
            {"type": "mesh", "path": str(path), "material": "card", "translate": [0.5, 0, 1.0]},
            {"type": "sphere", "center": [0.5, 0, 2.0], "radius": 0.25, "material": "ball"},
            {"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "floor"},
        ],
    })


def test_sphere_in_front_of_a_mesh_and_mesh_shadowing_a_plane(tmp_path):
    # A unit card at height 1 over x ∈ [0, 1], a ball above its middle, the floor below.
    path = quad(tmp_path, size=1.0)
    above = card_scene(path, {"type": "orthographic", "position": [0, 0, 10], "height": 4.0}, 80)
    g = trace(above.camera, above.objects, above.lights, 80, 80)
    ids = g.material_id.reshape(80, 80)
    assert ids[40, 50] == 1  # over (0.5, 0): the ball hides the card
    assert ids[40, 43] == 0  # over (0.18, 0): the card, beside the ball
    assert ids[40, 10] == 2 and g.visibility.reshape(80, 80)[40, 10] == 1.0  # open floor, lit
    # Floor points under the card (and away from the ball's own shadow) are in its shadow.
    points = np.array([[0.1, 0.3, 0.0], [0.9, -0.4, 0.0], [0.2, -0.2, 0.0], [-0.5, 0.0, 0.0], [1.5, 0.0, 0.0]])
    shade = trace_points(above.camera, above.objects, above.lights, points, np.tile([0.0, 0.0, 1.0], (5, 1)), above.triangle_soup)
    np.testing.assert_array_equal(shade.visibility[:, 0], [0.0, 0.0, 0.0, 1.0, 1.0])


def test_bvh_hits_equal_brute_force(tmp_path):
    path = tmp_path / "bunny.ply"
    pyvista.ParametricRandomHills(random_seed=3).triangulate().save(path)
    scene = sphere_scene([{"type": "mesh", "path": str(path), "material": "m", "scale": 0.3, "rotate": [-60, 0, 20]}], size=48)
    soup = scene.triangle_soup
    g = trace(scene.camera, scene.objects, (), 48, 48, soup=soup)
    from spectral_phong._kernels.bvh import edges_records, intersect_triangle
    from tests.reference.raycast import camera_rays

    origins, directions = camera_rays(scene.camera.position, scene.camera.look_at, scene.camera.up, 24.0, 48, 48)
    every = edges_records(soup.vertices, soup.triangles, np.arange(len(soup.triangles)))  # no BVH: each triangle
    for pixel in range(0, 48 * 48, 7):
        o, d = origins.reshape(-1, 3)[pixel], directions.reshape(-1, 3)[pixel]
        ts = [intersect_triangle(*o, *d, every, t, 0.0)[0] for t in range(len(soup.triangles))]
        assert (g.material_id[pixel] != MISS) == np.isfinite(min(ts)), pixel


@pytest.mark.parametrize("content, name, message", [
    (None, "missing.ply", "not found"),
    ("this is not a mesh", "broken.ply", "not a PLY file"),
    ("points", "points.vtp", "no faces"),
    ("nan", "nan.vtp", "NaN"),
])
def test_bad_meshes_give_the_clear_error(tmp_path, content, name, message):
    path = tmp_path / name
    if content == "points":
        pyvista.PolyData(np.random.default_rng(0).random((10, 3))).save(path)
    elif content == "nan":
        mesh = pyvista.Sphere(theta_resolution=8, phi_resolution=8)
        mesh.points[3] = np.nan
        mesh.save(path)
    elif content is not None:
        path.write_text(content)
    with pytest.raises(sp.SceneError, match=message) as error:
        sp.Scene.from_dict({"lights": [{"type": "point", "position": [1, 1, 5]}], "materials": [{"name": "m"}],
                            "objects": [{"type": "mesh", "path": name, "material": "m"}]}, source="s.toml", base_dir=tmp_path)
    assert "s.toml: objects[0].path" in str(error.value)


def test_mesh_paths_resolve_relative_to_the_scene_file(tmp_path):
    (tmp_path / "models").mkdir()
    quad(tmp_path / "models")
    (tmp_path / "scene.toml").write_text(
        '[[lights]]\ntype = "point"\nposition = [0, 0, 5]\n[[materials]]\nname = "m"\n'
        '[[objects]]\ntype = "mesh"\npath = "models/quad.ply"\nmaterial = "m"\nscale = 2.0\n')
    scene = sp.load_scene(tmp_path / "scene.toml")
    assert np.allclose(np.abs(scene.objects[0].vertices).max(), 2.0)
    assert isinstance(scene.triangle_soup, TriangleSoup) and len(scene.triangle_soup.triangles) == 2


def test_factorized_equals_reference_on_the_mesh_scene():
    # Both exact methods, with every shading model (Gouraud from vertex values) in one scene.
    from dataclasses import replace

    from spectral_phong.scene import builtin_scene_path

    scene = sp.load_scene(builtin_scene_path("meshes"))
    scene = replace(scene, render=replace(scene.render, width=96, height=60))
    reference, factorized = sp.render(scene, "reference"), sp.render(scene, "factorized")
    np.testing.assert_allclose(factorized.xyz, reference.xyz, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(factorized.spectral, reference.spectral, rtol=1e-4, atol=1e-7)


def test_a_render_counts_only_the_bvh_time_it_spent():
    # The BVH of a scene's objects is built by the first render of them and then shared: a later render reports the
    # moment it took to fetch it, not the first one's build again, so that its stages add up to what it took.
    from dataclasses import replace

    from spectral_phong.geometry import triangle_soup
    from spectral_phong.scene import builtin_scene_path

    scene = sp.load_scene(builtin_scene_path("meshes"))
    scene = replace(scene, render=replace(scene.render, width=16, height=10))
    triangle_soup.cache_clear()
    built, shared = sp.render(scene, "factorized"), sp.render(scene, "factorized")
    assert 0.0 <= shared.seconds["bvh"] < built.seconds["bvh"]
