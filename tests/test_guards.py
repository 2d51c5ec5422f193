"""Fixed cases for faults that randomised and symmetric tests can miss: planes as occluders,
the orientation of Gouraud's barycentric weights, and factorized's per-light products."""

import numpy as np
import pytest
import pyvista

import spectral_phong as sp

from .tolerances import FACTORIZED_REL, FRESNEL_TABLE_REL, KERNEL_REL, ZERO_ABS


def test_plane_casts_shadows_on_a_sphere_beneath_it():
    # The plane y = 0 lies between the light (y = 5) and the sphere (top at y = −1).
    def scene(with_plane):
        objects = [{"type": "sphere", "center": [0, -2, 0], "radius": 1.0, "material": "ball"}]
        if with_plane:
            objects.append({"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "ceiling"})
        return sp.Scene.from_dict({
            "render": {"width": 24, "height": 24, "spectral_step": 0},
            "camera": {"type": "orthographic", "position": [0, -2, 6], "look_at": [0, -2, 0], "height": 2.2},
            "lights": [{"type": "point", "position": [0, 5, 0]}],
            "materials": [{"name": "ball", "k_a": 0.0, "k_d": 1.0, "k_s": 0.0}, {"name": "ceiling"}],
            "objects": objects,
        })

    for method in ("reference", "factorized"):
        open_sky = sp.render(scene(False), method).xyz[..., 1]
        covered = sp.render(scene(True), method).xyz[..., 1]
        assert open_sky.max() > 0.3  # the sphere's top is lit when nothing is above it
        assert covered.max() <= ZERO_ABS, method


def _triangle_path(tmp_path):
    """One asymmetric triangle in z = 0 with normals +z."""
    points = np.array([[-1.0, -0.8, 0.0], [1.2, -0.5, 0.0], [-0.3, 1.0, 0.0]])
    mesh = pyvista.PolyData(points, faces=np.array([3, 0, 1, 2]))
    mesh.point_data["Normals"] = np.tile([0.0, 0.0, 1.0], (3, 1))
    path = tmp_path / "triangle.ply"
    mesh.save(path)
    return path


@pytest.mark.parametrize("method", ["reference", "factorized"])
def test_gouraud_interpolates_each_vertex_value_with_its_own_barycentric_weight(tmp_path, method):
    # A near light with 1/U² attenuation gives the three vertices very different Y; the
    # image must be the barycentric mix of those closed-form values at each pixel centre.
    path = _triangle_path(tmp_path)
    light = np.array([1.0, -0.4, 0.6])
    size, half = 48, 1.2
    scene = sp.Scene.from_dict({
        "render": {"width": size, "height": size, "spectral_step": 0},
        "camera": {"type": "orthographic", "position": [0, 0, 5], "height": 2 * half},
        "lights": [{"type": "point", "position": list(light), "attenuation": "inverse_square"}],
        "materials": [{"name": "m", "diffuse": "constant:1", "k_a": 0.0, "k_d": 1.0, "k_s": 0.0}],
        "objects": [{"type": "mesh", "path": str(path), "material": "m", "shading": "gouraud"}],
    })
    corners = scene.objects[0].vertices  # as read back: the PLY stores float32
    to_light = light - corners
    distance = np.linalg.norm(to_light, axis=1)
    vertex_y = (to_light[:, 2] / distance) / distance**2  # k_d O_d (N·L) f_att with white = the light
    image = sp.render(scene, method).xyz[..., 1]
    centres = (np.arange(size) + 0.5) / size * 2 * half - half
    x, y = np.meshgrid(centres, -centres)
    a, b, c = corners[:, :2]

    def cross(u, v):
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    offset = np.stack([x, y], -1) - a
    weight_b, weight_c = cross(offset, c - a) / cross(b - a, c - a), cross(b - a, offset) / cross(b - a, c - a)
    weights = np.stack([1 - weight_b - weight_c, weight_b, weight_c], -1)
    inside = np.all(weights > 1e-6, axis=-1)
    assert inside.sum() > 300 and vertex_y.max() > 3 * vertex_y.min()
    np.testing.assert_allclose(image[inside], weights[inside] @ vertex_y, rtol=KERNEL_REL)


@pytest.mark.parametrize("specular, tolerance", [
    ("constant", FACTORIZED_REL),
    ("schlick", FACTORIZED_REL),
    ({"fresnel": "conductor", "ior": "metal:Cu"}, FRESNEL_TABLE_REL),
])
def test_factorized_uses_each_lights_own_products(specular, tolerance):
    # Two lights of very different spectra, each lighting its own side of the sphere.
    scene = sp.Scene.from_dict({
        "render": {"width": 40, "height": 40, "spectral_step": 10},
        "camera": {"position": [0, 0, 5], "fov": 30},
        "ambient": {"spectrum": "illuminant:A", "intensity": 0.05},
        "lights": [{"type": "point", "position": [-4, 1, 3], "spectrum": "illuminant:FL11"},
                   {"type": "directional", "direction": [1, 0.2, 0.6], "spectrum": "monochromatic:610", "intensity": 2.0}],
        "materials": [{"name": "m", "diffuse": "colorchecker:blue", "k_d": 0.6, "k_s": 0.4, "n": 15, "specular": specular}],
        "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "m"}],
    })
    reference, factorized = sp.render(scene, "reference"), sp.render(scene, "factorized")
    scale = reference.xyz.max()
    np.testing.assert_allclose(factorized.xyz, reference.xyz, rtol=tolerance, atol=tolerance * scale)
    np.testing.assert_allclose(factorized.spectral, reference.spectral, rtol=1e-4, atol=tolerance * reference.spectral.max())
