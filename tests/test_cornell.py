"""The built-in ``cornell`` and ``cornell_local`` scenes hold the Cornell box as published: its spectra, its geometry,
its camera; ``cornell`` path-traces it, ``cornell_local`` renders it in the local model."""

import math

import numpy as np
import pytest

from spectral_phong.colorimetry import xyz_to_srgb
from spectral_phong.pipeline import render
from spectral_phong.scene import load_scene
from spectral_phong.scenes import builtin_scene_path
from spectral_phong.spectra import SpectrumError, load_spectrum, spectrum
from spectral_phong.spectra import data_file as package_data_file

# Values typed from the Cornell Box data page (graphics.cornell.edu/online/box/data.html): the reference here.
PUBLISHED = {("white", 400.0): 0.343, ("green", 520.0): 0.472, ("red", 600.0): 0.287, ("red", 700.0): 0.642}
PUBLISHED_LIGHT = {400.0: 0.0, 500.0: 8.0, 600.0: 15.6, 700.0: 18.4}
LIGHT_CORNERS = [(343.0, 227.0), (343.0, 332.0), (213.0, 332.0), (213.0, 227.0)]  # x, z at y = 548.8 (mm)
CEILING_MM = 548.8


@pytest.fixture(scope="module")
def scene():
    return load_scene(builtin_scene_path("cornell_local"))


@pytest.fixture(scope="module")
def traced():
    return load_scene(builtin_scene_path("cornell"))


def area(mesh):
    a, b, c = (mesh.vertices[mesh.triangles[:, i]] for i in range(3))
    return 0.5 * float(np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


@pytest.mark.parametrize("name_and_nm, value", PUBLISHED.items(), ids=str)
def test_the_reflectances_are_the_published_values(name_and_nm, value):
    name, nm = name_and_nm
    assert float(spectrum(f"cornell:{name}").at(nm)) == value


def test_the_light_is_the_published_emission_scaled_to_unit_luminance():
    published = load_spectrum(package_data_file("cornell_light.csv"))
    assert {float(w): float(v) for w, v in zip(published.wavelengths, published.values)} == PUBLISHED_LIGHT
    light = spectrum("cornell:light")
    scale = light.values[-1] / 18.4
    assert np.allclose(light.values, np.array(list(PUBLISHED_LIGHT.values())) * scale, rtol=1e-12)
    assert "scaled to unit luminance" in light.provenance["processing"]
    with pytest.raises(SpectrumError, match="known: white, red, green, light"):
        spectrum("cornell:blue")


def test_the_meshes_hold_the_published_quads(scene):
    white, red, green, light = scene.objects
    assert len(white.triangles) == 2 * (3 + 5 + 5)  # floor, ceiling, back wall, and five faces of each block
    # The light: the published rectangle, 0.5 mm below the ceiling so that the two surfaces do not coincide.
    assert set(map(tuple, np.round(light.vertices[:, [0, 2]], 6))) == set(LIGHT_CORNERS)
    assert np.allclose(light.vertices[:, 1], CEILING_MM - 0.5)
    assert math.isclose(area(light), 130.0 * 105.0, rel_tol=1e-12)
    assert np.allclose(red.vertices[:, 0].min(), 549.6) and np.allclose(green.vertices[:, 0], 0.0)


def test_the_walls_face_into_the_box_and_the_light_faces_down(scene):
    centre = np.array([278.0, 274.4, 279.6])
    for mesh in scene.objects[1:]:
        a, b, c = (mesh.vertices[mesh.triangles[:, i]] for i in range(3))
        normals = np.cross(b - a, c - a)
        assert np.all(np.einsum("ij,ij->i", normals, centre - a) > 0.0), mesh.name
    light = scene.objects[3]
    a, b, c = (light.vertices[light.triangles[:, i]] for i in range(3))
    assert np.all(np.cross(b - a, c - a)[:, 1] < 0.0)


def test_the_panel_alone_lights_the_local_box_and_the_floor_below_shows_its_reflectance(scene):
    # A panel of emission E (radiance E/π) and area A gives a point d below its centre about E A/(π d²): E is chosen
    # so that this is 1 at the floor, d = 548.8 mm (validation emitter_light_polygon checks the exact irradiance).
    panel = scene.materials[3]
    assert not scene.lights and scene.render.light_samples > 0 and scene.render.indirect == "ambient"
    assert math.isclose(panel.emission_intensity * 130.0 * 105.0 / math.pi, CEILING_MM**2, rel_tol=1e-4)


def test_the_camera_is_the_published_pinhole(scene):
    assert scene.camera.position == (278.0, 273.0, -800.0)
    assert math.isclose(scene.camera.fov_deg, math.degrees(2.0 * math.atan(12.5 / 35.0)), abs_tol=1e-4)


def test_the_traced_box_is_the_local_box_lit_by_its_panel_alone(scene, traced):
    assert traced.render.indirect == "path" and not traced.lights and traced.ambient.intensity == 0.0
    assert [o.vertices.tolist() for o in traced.objects] == [o.vertices.tolist() for o in scene.objects]
    assert [m.diffuse for m in traced.materials] == [m.diffuse for m in scene.materials]
    assert traced.materials[3].emission_intensity == scene.materials[3].emission_intensity


def test_the_traced_ceiling_is_lit_by_the_walls_and_the_local_one_by_the_ambient_alone():
    # The ceiling in front of the light (pixel rows 0-1 of 24): no direct light in either; in path mode the floor's and
    # the walls' light reaches it, more than the local model's ambient stand-in, 0.1 × its reflectance, gives it.
    changes = ["render.width=24", "render.height=24", "render.samples_per_pixel=64"]
    traced = render(load_scene(builtin_scene_path("cornell"), changes), spectral=False)
    local = render(load_scene(builtin_scene_path("cornell_local"), changes), spectral=False)
    ceiling = (slice(0, 2), slice(4, 20))
    assert np.all(np.isfinite(traced.xyz)) and np.all(np.isfinite(traced.standard_error))
    errors = traced.standard_error[ceiling][..., 1]
    mean, error = traced.xyz[ceiling][..., 1].mean(), np.sqrt((errors**2).sum()) / errors.size
    assert mean - 4.0 * error > local.xyz[ceiling][..., 1].mean()  # 4 σ: Monte Carlo noise of the traced mean


@pytest.mark.parametrize("name", ["cornell", "cornell_local"])
def test_the_red_wall_is_left_and_the_green_wall_right(name):
    result = render(load_scene(builtin_scene_path(name), ["render.width=48", "render.height=48",
                                                          "render.samples_per_pixel=4"]), spectral=False)
    rgb = xyz_to_srgb(result.xyz, encode=False)
    assert np.all(np.isfinite(result.xyz))
    # Under the unadapted warm light red stays red and green greener than red; means over patches of the walls, which
    # in path mode hold 64 paths each (a single pixel's noise can tip the green wall's G below its R).
    left, right = rgb[20:28, 2:5].mean(axis=(0, 1)), rgb[20:28, 43:46].mean(axis=(0, 1))
    assert left[0] > 2.0 * left[1] and left[0] > 2.0 * left[2] and right[1] > right[0] and right[1] > right[2]
