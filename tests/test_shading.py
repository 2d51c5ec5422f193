"""Rendered images against closed forms: Lambert's law, ambient, attenuation, mirror direction, shadows."""

import math

import colour
import numpy as np
import pytest
from spectral_phong.validation.numpy_phong import attenuation as attenuation_formula

import spectral_phong as sp
from spectral_phong._jit import workers
from spectral_phong.geometry import TILE
from spectral_phong.methods import SampledIllumination
from spectral_phong.pipeline import _BAND_PIXELS, band_rows

from .tolerances import INTEGRATION_REL, INVARIANCE_REL, PEAK_PIXELS, ZERO_ABS

GRID = sp.REFERENCE_GRID
EXACT_METHODS = ["reference", "factorized"]
CMFS = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]


def render(scene, method="reference"):
    """The physics below holds for both exact methods; the default is the per-λ ground truth."""
    return sp.render(scene, method)


def colour_xyz(reflectance: str, light: str) -> np.ndarray:
    """XYZ(O_d · I_p) / Y(I_p) by colour-science's integration of the same 1 nm samples."""
    sd = colour.SpectralDistribution(sp.spectrum(reflectance).on_grid(GRID), GRID.wavelengths)
    illuminant = colour.SpectralDistribution(sp.spectrum(light).on_grid(GRID), GRID.wavelengths)
    return colour.sd_to_XYZ(sd, CMFS, illuminant, method="Integration") / 100


def plane_scene(light, camera, size=(16, 12), material=None, ambient=0.0, extra=None, extra_materials=()):
    data = {
        "render": {"width": size[0], "height": size[1], "spectral_step": 0},
        "camera": camera,
        "ambient": {"spectrum": "illuminant:D65", "intensity": ambient},
        "lights": [light] if isinstance(light, dict) else light,
        "materials": [
            {"name": "m", "diffuse": "colorchecker:orange", "k_a": 1.0, "k_d": 0.8, "k_s": 0.0, "n": 10} | (material or {}),
            *extra_materials,
        ],
        "objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "m"}] + (extra or []),
    }
    return sp.Scene.from_dict(data)


FACING = {"type": "orthographic", "position": [0, 0, 5], "look_at": [0, 0, 0], "height": 2.0}
CAMERAS = {
    "facing": FACING,
    "tilted": {"type": "orthographic", "position": [3, 1, 4], "look_at": [0.2, 0.1, 0], "up": [0, 0, 1], "height": 2.0},
    "far": FACING | {"position": [0, 0, 500]},
    "perspective oblique": {"type": "perspective", "position": [-2, -3, 4], "look_at": [0, 0, 0], "fov": 30},
}


@pytest.mark.parametrize("method", EXACT_METHODS)
@pytest.mark.parametrize("theta_deg", [0.0, 30.0, 60.0, 85.0])
@pytest.mark.parametrize("camera", CAMERAS, ids=list(CAMERAS))
def test_lambertian_plane_is_kd_cos_theta_whatever_the_view(theta_deg, camera, method):
    theta = np.radians(theta_deg)
    light = {"type": "directional", "direction": [np.sin(theta), 0.0, np.cos(theta)], "spectrum": "illuminant:A"}
    result = render(plane_scene(light, CAMERAS[camera]), method)
    expected = 0.8 * np.cos(theta) * colour_xyz("colorchecker:orange", "illuminant:A")
    pixels = result.xyz.reshape(-1, 3)
    np.testing.assert_allclose(pixels, np.broadcast_to(expected, pixels.shape), rtol=max(INTEGRATION_REL, INVARIANCE_REL))


def test_white_lambertian_facing_the_key_light_has_unit_luminance():
    light = {"type": "directional", "direction": [0, 0, 1], "spectrum": "illuminant:FL11", "intensity": 3.7}
    result = render(plane_scene(light, FACING, material={"diffuse": "constant:1", "k_d": 1.0}))
    np.testing.assert_allclose(result.xyz[..., 1], 1.0, rtol=INTEGRATION_REL)


@pytest.mark.parametrize("method", EXACT_METHODS)
def test_ambient_only_render_is_ka_ia_od_where_the_object_covers(method):
    data = {
        "render": {"width": 40, "height": 40, "white": "illuminant:D65"},
        "ambient": {"spectrum": "illuminant:D65", "intensity": 0.3},
        "materials": [{"name": "m", "diffuse": "colorchecker:blue", "k_a": 0.8}],
        "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "m"}],
        "camera": {"type": "perspective", "position": [0, 0, 5], "fov": 40},
    }
    result = render(sp.Scene.from_dict(data), method)
    covered = np.any(result.xyz > 0, axis=-1)
    assert 0.2 < covered.mean() < 0.8
    expected = 0.8 * 0.3 * colour_xyz("colorchecker:blue", "illuminant:D65")
    np.testing.assert_allclose(result.xyz[covered], np.broadcast_to(expected, (covered.sum(), 3)), rtol=INTEGRATION_REL)
    assert np.all(result.xyz[~covered] == 0.0)


ATTENUATIONS = [
    ({"model": "offset", "c": 1.0}, ("offset", 1.0, 0, 0)),
    ({"model": "offset", "c": 0.25}, ("offset", 0.25, 0, 0)),
    ("inverse_square", ("inverse_square", 0, 0, 0)),
    ({"model": "foley", "c1": 0.5, "c2": 0.2, "c3": 0.1}, ("foley", 0.5, 0.2, 0.1)),
    ("none", ("none", 0, 0, 0)),
]


@pytest.mark.parametrize("attenuation, formula", ATTENUATIONS, ids=[f[0] for _, f in ATTENUATIONS])
@pytest.mark.parametrize("method", EXACT_METHODS)
def test_point_light_attenuation_follows_its_formula(attenuation, formula, method):
    # Centre pixel of a 5×5 image lies under the light: N·L = 1, U = height.
    for height in (0.5, 1.0, 2.0, 4.0):
        light = {"type": "point", "position": [0, 0, height], "spectrum": "illuminant:D65", "attenuation": attenuation}
        scene = sp.Scene.from_dict(
            {
                "render": {"width": 5, "height": 5, "spectral_step": 0, "white": "illuminant:D65"},
                "camera": FACING,
                "lights": [light],
                "materials": [{"name": "m", "diffuse": "constant:1", "k_d": 1.0, "k_s": 0.0}],
                "objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "m"}],
            }
        )
        y_centre = render(scene, method).xyz[2, 2, 1]
        assert y_centre == pytest.approx(float(attenuation_formula(*formula, height)), rel=INTEGRATION_REL)


def test_inverse_square_quarters_at_double_distance():
    def y_at(height):
        light = {"type": "point", "position": [0, 0, height], "attenuation": "inverse_square"}
        return render(plane_scene(light, FACING, size=(5, 5))).xyz[2, 2, 1]

    assert y_at(3.0) / y_at(1.5) == pytest.approx(0.25, rel=INTEGRATION_REL)


def _pixel_of(point, camera, width, height):
    forward, right, up = camera.basis()
    direction = np.asarray(point) - np.asarray(camera.position)
    depth = direction @ forward
    half = np.tan(np.radians(camera.fov_deg) / 2)
    x, y = (direction @ right) / depth, (direction @ up) / depth
    column = (x / (half * width / height) + 1) * width / 2 - 0.5
    row = (1 - y / half) * height / 2 - 0.5
    return row, column


def test_specular_peak_sits_where_r_equals_v():
    # Mirror point P on z = 0: P = C − s R with R = L reflected about N = z.
    to_light = np.array([0.3, 0.6, 0.8]) / np.linalg.norm([0.3, 0.6, 0.8])
    camera_position = np.array([0.5, -2.0, 5.0])
    mirror = to_light * np.array([-1, -1, 1])
    point = camera_position - camera_position[2] / mirror[2] * mirror
    camera = {"type": "perspective", "position": camera_position.tolist(), "look_at": [0, 0, 0], "fov": 60}
    width, height = 120, 90
    light = {"type": "directional", "direction": to_light.tolist()}
    scene = plane_scene(light, camera, size=(width, height), material={"k_d": 0.0, "k_s": 1.0, "n": 400})
    luminance = render(scene).xyz[..., 1]
    peak = np.unravel_index(np.argmax(luminance), luminance.shape)
    expected = _pixel_of(point, scene.camera, width, height)
    assert np.hypot(peak[0] - expected[0], peak[1] - expected[1]) <= PEAK_PIXELS
    assert luminance[peak] == pytest.approx(1.0, abs=0.05)  # k_s (R·V)^n ≈ 1 at the pixel nearest R = V


@pytest.mark.parametrize("method", EXACT_METHODS)
def test_point_in_shadow_of_every_light_shows_only_ambient(method):
    lights = [
        {"type": "directional", "direction": [0, 0, 1]},
        {"type": "directional", "direction": [0.1, 0, 1], "spectrum": "illuminant:A"},
    ]
    sphere = [{"type": "sphere", "center": [0, 0, 1], "radius": 0.5, "material": "ball"}]
    camera = {"type": "orthographic", "position": [6, 0, 4], "look_at": [0, 0, 0], "up": [0, 0, 1], "height": 3.0}
    scene = plane_scene(lights, camera, size=(80, 80), ambient=0.2, extra=sphere, extra_materials=[{"name": "ball"}])
    result = render(scene, method)
    geometry = sp.geometry.trace(scene.camera, scene.objects, scene.lights, 80, 80)
    on_plane = (geometry.material_id == 0).reshape(80, 80)
    # Ground point of each plane pixel from its ray: all rays are parallel (orthographic).
    forward, right, up = scene.camera.basis()
    rows, columns = np.mgrid[0:80, 0:80]
    x = (2 * (columns + 0.5) / 80 - 1) * 1.5
    y = (1 - 2 * (rows + 0.5) / 80) * 1.5
    origins = np.asarray(scene.camera.position) + x[..., None] * right + y[..., None] * up
    ground = origins - (origins[..., 2] / forward[2])[..., None] * forward
    radius = np.hypot(ground[..., 0], ground[..., 1])
    plane_hits = on_plane & (np.abs(ground[..., 2]) < 1e-9)
    umbra = plane_hits & (radius < 0.3)
    lit = plane_hits & (radius > 0.8)
    assert umbra.sum() > 20 and lit.sum() > 20
    ambient_only = 0.2 * colour_xyz("colorchecker:orange", "illuminant:D65")
    np.testing.assert_allclose(result.xyz[umbra], np.broadcast_to(ambient_only, (umbra.sum(), 3)), rtol=INTEGRATION_REL)
    assert np.all(result.xyz[lit][:, 1] > 2 * ambient_only[1])


def test_row_zero_is_the_top_of_the_image():
    data = {
        "render": {"width": 20, "height": 20},
        "ambient": {"intensity": 1.0},
        "materials": [{"name": "m"}],
        "objects": [{"type": "sphere", "center": [0, 1.2, 0], "radius": 0.6, "material": "m"}],
    }
    covered = np.any(render(sp.Scene.from_dict(data)).xyz > 0, axis=-1)
    assert covered[:10].sum() > 0 and covered[10:].sum() == 0


def test_supersampling_averages_the_fine_image():
    base = {
        "render": {"width": 12, "height": 10},
        "ambient": {"intensity": 0.1},
        "lights": [{"type": "point", "position": [2, 3, 4]}],
        "materials": [{"name": "m", "diffuse": "colorchecker:green"}],
        "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1.3, "material": "m"}],
    }
    fine = render(sp.Scene.from_dict(base | {"render": {"width": 36, "height": 30}})).xyz
    supersampled = render(sp.Scene.from_dict(base | {"render": {"width": 12, "height": 10, "samples_per_pixel": 9}}))
    np.testing.assert_allclose(supersampled.xyz, fine.reshape(10, 3, 12, 3, 3).mean(axis=(1, 3)), rtol=1e-12, atol=ZERO_ABS)


def test_spectral_image_is_the_box_average_of_the_radiance():
    light = {"type": "directional", "direction": [0, 0, 1], "spectrum": "illuminant:D65"}
    scene = sp.Scene.from_dict(
        {
            "render": {"width": 4, "height": 4, "spectral_step": 20, "spectral_range": [400, 700]},
            "camera": FACING,
            "lights": [light],
            "materials": [{"name": "m", "diffuse": "colorchecker:orange", "k_d": 0.8, "k_s": 0.0}],
            "objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "m"}],
        }
    )
    result = render(scene)
    radiance = 0.8 * sp.spectrum("colorchecker:orange").on_grid(GRID) * sp.spectrum("illuminant:D65").on_grid(GRID)
    assert result.wavelengths.tolist() == list(range(400, 701, 20))
    for index, centre in enumerate(result.wavelengths):
        band = (GRID.wavelengths >= centre - 10) & (GRID.wavelengths < centre + 10)
        np.testing.assert_allclose(result.spectral[..., index], radiance[band].mean(), rtol=1e-6)  # float32 image


def test_monochromatic_light_renders_its_line_colour():
    light = {"type": "directional", "direction": [0, 0, 1], "spectrum": "monochromatic:532.4"}
    result = render(plane_scene(light, FACING, size=(3, 3), material={"diffuse": "constant:1", "k_d": 1.0}))
    xyz = result.xyz[1, 1]
    cmf = np.array([np.interp(532.4, GRID.wavelengths, CMFS.values[:, c]) for c in range(3)])
    np.testing.assert_allclose(xyz / xyz[1], cmf / cmf[1], rtol=1e-12)


@pytest.mark.parametrize("width, supersample", [(512, 1), (1024, 1), (1920, 1), (1000, 3), (3000, 2), (70000, 1), (64, 4)])
def test_band_rows_are_whole_supersample_blocks_and_tiles_within_budget(width, supersample):
    rows = band_rows(width, supersample)
    assert rows >= supersample and rows % supersample == 0
    unit = math.lcm(TILE, supersample)
    if unit * width <= _BAND_PIXELS:
        # A band of whole tiles fits the budget: no tile is cut short, and the band is the largest such.
        assert rows % TILE == 0 and rows * width <= _BAND_PIXELS < (rows + unit) * width
    else:
        assert rows == max(supersample, _BAND_PIXELS // width // supersample * supersample)


def test_banded_render_equals_one_band_and_an_interrupted_one_stops_every_worker(monkeypatch):
    scene = sp.Scene.from_dict({"render": {"width": 96, "height": 96, "spectral_step": 20},
                                "lights": [{"type": "point", "position": [2, 3, 5]}],
                                "materials": [{"name": "m", "diffuse": "colorchecker:red", "k_s": 0.3}],
                                "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1.5, "material": "m"}]})
    whole = sp.render(scene, "reference", band_pixels=96 * 96)
    banded = sp.render(scene, "reference", band_pixels=96 * TILE)  # six bands, dealt to the workers as they free up
    np.testing.assert_array_equal(banded.xyz, whole.xyz)
    np.testing.assert_array_equal(banded.spectral, whole.spectral)

    calls = []
    original = SampledIllumination.illuminate

    def interrupted_on_the_second_band(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        original(self, *args, **kwargs)

    monkeypatch.setattr(SampledIllumination, "illuminate", interrupted_on_the_second_band)
    with pytest.raises(KeyboardInterrupt):
        sp.render(scene, "reference", band_pixels=96 * 2)
    # 48 bands of 2 rows: after the interruption each other worker finishes at most the band it holds.
    assert len(calls) <= 2 + workers()
