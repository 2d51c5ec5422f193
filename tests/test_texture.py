"""Textures: sources, coordinates, lookup, the methods' exactness, bad files."""

import colour
import imagecodecs
import numpy as np
import OpenEXR
import pytest
import pyvista

import spectral_phong as sp
from spectral_phong.colorimetry import delta_e_2000
from spectral_phong.geometry import trace
from spectral_phong.mesh import load_mesh
from spectral_phong.methods import METHODS
from spectral_phong.output import spectral_channel_name
from spectral_phong.scenes import builtin_scene_path
from spectral_phong.texture import checker_texture, image_texture, mip_levels, spectral_exr_texture, texture_maps

from .reference.raycast import camera_rays
from .tolerances import (
    FACTORIZED_REL,
    FILTER_ROUNDING,
    INTEGRATION_REL,
    MINIFIED_SHARE,
    MIP_MEAN_REL,
    TEXTURE_CONSTANT_ABS,
    TEXTURE_DELTA_E_ABS,
)

PATCHES = colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"]
WAVELENGTHS = PATCHES["orange"].wavelengths


def write_exr(path, cube, wavelengths=WAVELENGTHS, names=None):
    """A reflective spectral EXR of an (H, W, L) cube, float32."""
    names = names or [spectral_channel_name(w).replace("S0.", "T.", 1) for w in wavelengths]
    channels = {name: np.ascontiguousarray(cube[:, :, i], dtype=np.float32) for i, name in enumerate(names)}
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, channels) as exr:
        exr.write(str(path))
    return path


def head_on(material, size=16, spp=1, height=2.0, plane=None, **render):
    """An orthographic view straight down the +z axis at the plane z = 0, lit along its normal by D65."""
    return sp.Scene.from_dict({
        "render": {"width": size, "height": size, "samples_per_pixel": spp, "spectral_step": 0, **render},
        "camera": {"type": "orthographic", "position": [0, 0, 5], "look_at": [0, 0, 0], "height": height},
        "lights": [{"type": "directional", "direction": [0, 0, 1], "spectrum": "illuminant:D65"}],
        "materials": [{"name": "m", "k_a": 0.0, "k_d": 1.0, "k_s": 0.0, **material}],
        "objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "m", **(plane or {})}],
    }, source="test")


def test_a_constant_texture_renders_as_the_untextured_material_for_every_method(tmp_path):
    values = PATCHES["orange"].values.astype(np.float32).astype(np.float64)  # what the float32 EXR holds
    path = write_exr(tmp_path / "flat.exr", np.broadcast_to(values, (4, 4, values.size)))
    material = {"name": "m", "k_s": 0.3, "specular": "schlick", "diffuse_fresnel": True}
    data = {
        "render": {"width": 24, "height": 24, "spectral_step": 0, "samples": 8},
        "camera": {"position": [0, 1, 5], "look_at": [0, 0, 0], "fov": 40},
        "ambient": {"intensity": 0.1},
        "lights": [{"type": "point", "position": [2, 3, 4], "spectrum": "illuminant:FL11"}],
        "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "m"},
                    {"type": "plane", "point": [0, -1, 0], "normal": [0, 1, 0], "material": "m"}],
    }
    spectrum = {"wavelengths": list(WAVELENGTHS), "values": list(values)}
    plain = sp.Scene.from_dict({**data, "materials": [{**material, "diffuse": spectrum}]}, source="test")
    textured = sp.Scene.from_dict({**data, "materials": [{**material, "diffuse": {"texture": str(path)}}]}, source="test")
    assert textured.materials[0].texture.rank == 1
    for method in METHODS:
        expected, got = sp.render(plain, method).xyz, sp.render(textured, method).xyz
        np.testing.assert_allclose(got, expected, rtol=0, atol=TEXTURE_CONSTANT_ABS, err_msg=method)


def lambertian_xyz(reflectance):
    """Closed form of a white-normalised Lambertian patch lit head-on by D65: colour-science's integration (on
    the 1 nm grid, the data interpolated linearly and zero outside it, as the library's spectra are)."""
    shape = colour.SpectralShape(360, 830, 1)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].copy().align(shape)
    linear = {"interpolator": colour.LinearInterpolator, "extrapolator_kwargs": {"method": "Constant", "left": 0.0, "right": 0.0}}
    d65 = colour.SDS_ILLUMINANTS["D65"].copy().align(shape, **linear)
    sd = colour.SpectralDistribution(dict(zip(reflectance.wavelengths, reflectance.values))).align(shape, **linear)
    return colour.sd_to_XYZ(sd, cmfs, d65, method="Integration") / 100.0


def test_a_checker_plane_seen_head_on_shows_its_two_closed_form_squares_in_halves():
    first, second = PATCHES["orange"], PATCHES["cyan"]
    checker = {"checker": ["colorchecker:orange", "colorchecker:cyan"], "scale": 0.31}
    result = sp.render(head_on({"diffuse": checker}, size=60, spp=4), "reference")
    xyz = result.xyz.reshape(-1, 3)
    expected = [lambertian_xyz(first), lambertian_xyz(second)]
    pure = [np.all(np.abs(xyz - e) <= INTEGRATION_REL * np.abs(e).max(), axis=1) for e in expected]
    edges = np.count_nonzero(~(pure[0] | pure[1]))
    # Squares of 0.31 on a view 2 wide, 60 pixels: edges cross pixels, whose k×k samples mix both squares.
    assert 0 < edges < 0.5 * xyz.shape[0]
    assert abs(int(np.count_nonzero(pure[0])) - int(np.count_nonzero(pure[1]))) <= edges
    # The square of the first spectrum is at the plane's origin: u, v in [0, scale).
    column, row = int(60 * (0.15 + 1.0) / 2.0), int(60 * (1.0 - 0.15) / 2.0)
    assert pure[0].reshape(60, 60)[row, column] and pure[1].reshape(60, 60)[row, column + 9]


def random_chart(tmp_path, size=16, seed=7):
    """A size × size spectral EXR whose texels are random convex blends of the 24 patches."""
    rng = np.random.default_rng(seed)
    blends = rng.dirichlet(np.full(24, 0.3), size=size * size)
    cube = (blends @ np.array([PATCHES[name].values for name in PATCHES])).reshape(size, size, -1)
    return write_exr(tmp_path / "blends.exr", cube), cube


def test_factorized_meets_reference_to_the_stated_projection_error_which_falls_as_the_rank_rises(tmp_path):
    path, _ = random_chart(tmp_path)
    # Texel centres at pixel centres: the view spans one copy of the texture, 16 × 16 pixels.
    plane = {"point": [-1.0, -1.0, 0.0], "u_axis": [1, 0, 0], "texture_scale": 2.0}
    ranks, errors = [], []
    for tolerance in (3.0, 1.0, 0.3, 0.1, 0.03):
        scene = head_on({"diffuse": {"texture": str(path)}}, plane=plane, tolerance=tolerance)
        reference, factorized = sp.render(scene, "reference"), sp.render(scene, "factorized")
        measured = float(delta_e_2000(factorized.xyz, reference.xyz, scene.white_xyz()).max())
        assert factorized.texture_error <= tolerance and reference.texture_error == 0.0
        assert measured <= factorized.texture_error + TEXTURE_DELTA_E_ABS, (tolerance, measured, factorized.texture_error)
        ranks.append(sp.methods.texture_ranks(scene)[0][0])
        errors.append(factorized.texture_error)
    assert ranks == sorted(ranks) and ranks[-1] > ranks[0], ranks
    assert errors == sorted(errors, reverse=True) and errors[0] > errors[-1], errors


def test_factorized_at_full_rank_equals_reference_on_every_kind_of_texture(tmp_path):
    path, _ = random_chart(tmp_path, size=8)
    image = tmp_path / "image.png"
    image.write_bytes(imagecodecs.png_encode(np.random.default_rng(3).integers(0, 256, (8, 8, 3), dtype=np.uint8)))
    scene = sp.Scene.from_dict({
        "render": {"width": 40, "height": 40, "tolerance": 1e-9},
        "camera": {"position": [0, 2, 6], "look_at": [0, 0, 0], "fov": 50},
        "ambient": {"intensity": 0.05},
        "lights": [{"type": "point", "position": [3, 4, 5], "spectrum": "illuminant:A"},
                   {"type": "directional", "direction": [-1, 1, 1], "spectrum": "illuminant:FL2"}],
        "materials": [
            {"name": "exr", "diffuse": {"texture": str(path)}, "k_s": 0.3, "specular": "schlick", "diffuse_fresnel": True},
            {"name": "image", "diffuse": {"texture": str(image)}, "k_s": 0.2},
            {"name": "checker", "diffuse": {"checker": ["colorchecker:red", "colorchecker:white 9.5 (.05 D)"], "scale": 0.5}}],
        "objects": [{"type": "sphere", "center": [-1, 0, 0], "radius": 0.8, "material": "exr"},
                    {"type": "sphere", "center": [1, 0, 0], "radius": 0.8, "material": "image"},
                    {"type": "plane", "point": [0, -0.8, 0], "normal": [0, 1, 0], "material": "checker"}],
    }, source="test")
    reference, factorized = sp.render(scene, "reference"), sp.render(scene, "factorized")
    assert factorized.texture_error == 0.0
    np.testing.assert_allclose(factorized.xyz, reference.xyz, rtol=FACTORIZED_REL, atol=1e-12)
    np.testing.assert_allclose(factorized.spectral, reference.spectral, rtol=1e-5, atol=1e-7)  # float32 bands


def sphere_uv_at_centre(position, up=(0, 1, 0)):
    """(u, v) where the ray through the image centre meets a textured unit sphere seen from ``position``."""
    scene = sp.Scene.from_dict({
        "render": {"width": 5, "height": 5},
        "camera": {"position": list(position), "look_at": [0, 0, 0], "fov": 10,
                   "up": [0, 0, -1] if abs(position[1]) > 0 else [0, 1, 0]},
        "lights": [{"type": "directional", "direction": [0, 1, 0]}],
        "materials": [{"name": "m", "diffuse": {"checker": ["constant:0.2", "constant:0.8"], "scale": 2.0}}],
        "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "m", "up": list(up)}],
    }, source="test")
    g = trace(scene.camera, scene.objects, scene.lights, 5, 5, uv_repeat=(1.0,))
    return g.uv[12]


@pytest.mark.parametrize(("position", "expected"), [
    ((0, 0, 5), (0.5, 0.5)),     # the front (+z) is the texture's centre
    ((5, 0, 0), (0.75, 0.5)),    # east of it, +x
    ((-5, 0, 0), (0.25, 0.5)),   # west, −x
    ((0, 5, 0), (None, 1.0)),    # the pole up (+y) is the top row, v = 1
    ((0, -5, 0), (None, 0.0)),   # the other pole the bottom row
])
def test_sphere_texture_coordinates_are_where_the_docs_say(position, expected):
    u, v = sphere_uv_at_centre(position)
    if expected[0] is not None:
        assert u == pytest.approx(expected[0], abs=1e-9)
    assert v == pytest.approx(expected[1], abs=1e-6)


def test_the_sphere_seam_faces_minus_z_and_follows_up():
    u, _ = sphere_uv_at_centre((0, 0, -5))
    assert min(u, 1.0 - u) == pytest.approx(0.0, abs=1e-9)
    # With up = +x the pole +x is the top row.
    assert sphere_uv_at_centre((5, 0, 0), up=(1, 0, 0))[1] == pytest.approx(1.0, abs=1e-6)


def test_plane_texture_coordinates_run_along_u_axis_from_point_in_units_of_texture_scale():
    scene = head_on({"diffuse": {"checker": ["constant:0.2", "constant:0.8"]}}, size=4, height=4.0,
                    plane={"point": [1, 1, 0], "u_axis": [1, 1, 0], "texture_scale": 0.5})
    g = trace(scene.camera, scene.objects, scene.lights, 4, 4, uv_repeat=(1.0,))
    x, y = np.meshgrid(np.arange(4) - 1.5, 1.5 - np.arange(4))
    u_axis, v_axis = np.array([1, 1]) / np.sqrt(2), np.array([-1, 1]) / np.sqrt(2)  # v = normal × u
    offsets = np.stack([x.ravel() - 1, y.ravel() - 1], axis=1)
    np.testing.assert_allclose(g.uv, np.stack([offsets @ u_axis, offsets @ v_axis], axis=1) / 0.5, atol=1e-12)


@pytest.mark.parametrize("suffix", [".ply", ".vtp", ".obj"])
def test_a_meshs_texture_coordinates_round_trip_from_a_file_written_by_pyvista(tmp_path, suffix):
    written = pyvista.Sphere(theta_resolution=12, phi_resolution=8).texture_map_to_sphere()
    path = tmp_path / f"ball{suffix}"
    written.save(path)
    mesh = load_mesh(path, 0)
    np.testing.assert_allclose(mesh.uv, written.active_texture_coordinates, atol=1e-6 if suffix == ".obj" else 0.0)


def test_an_image_texel_is_its_colours_mallett_2019_uplift():
    pixels = np.array([[[200, 30, 60], [10, 250, 120]], [[0, 0, 0], [255, 255, 255]]], dtype=np.uint8)
    for bits, scale in ((8, 1), (16, 257)):
        path = f"/tmp/texel{bits}.png"
        with open(path, "wb") as file:
            file.write(imagecodecs.png_encode((pixels.astype(np.uint16) * scale).astype(np.uint8 if bits == 8 else np.uint16)))
        texture = image_texture(path)
        for row, column in np.ndindex(2, 2):
            linear = colour.cctf_decoding(pixels[row, column] / 255.0, function="sRGB")
            expected = colour.recovery.RGB_to_sd_Mallett2019(linear)
            got = texture.reflectance(row, column, expected.wavelengths)
            np.testing.assert_allclose(got, expected.values, atol=1e-12)
            assert got.min() >= -1e-12 and got.max() <= 1.0 + 1e-6


def test_a_spectral_exr_texture_keeps_its_wavelengths_and_rows(tmp_path):
    wavelengths = np.array([400.0, 452.5, 550.0, 700.0])
    cube = np.zeros((2, 3, 4))
    cube[0, 2] = [0.1, 0.2, 0.3, 0.4]
    names = ["T.400nm", "T.452,5nm", "T.550.0nm", "T.700,000000nm"]  # the decimal separators Fichet and others use
    texture = spectral_exr_texture(write_exr(tmp_path / "t.exr", cube, wavelengths, names))
    np.testing.assert_allclose(texture.reflectance(0, 2, wavelengths), cube[0, 2], atol=1e-7)
    np.testing.assert_allclose(texture.reflectance(1, 1, wavelengths), 0.0, atol=1e-12)


def test_a_checker_texture_is_exactly_its_two_spectra():
    first, second = sp.spectra.spectrum("colorchecker:red"), sp.spectra.spectrum("constant:0.5")
    texture = checker_texture(first, second, 1.0)
    assert texture.basis == (first, second) and texture.nearest


def _bad(tmp_path, name):
    """Each bad texture file, and the words its error must contain."""
    path = tmp_path / name
    if name == "garbage.png":
        path.write_bytes(b"not a png at all")
        return path, "not a PNG, JPEG or TIFF image"
    if name == "emissive.exr":
        write_exr(path, np.full((2, 2, 2), 0.5), [500.0, 600.0], ["S0.500nm", "S0.600nm"])
        return path, "emissive"
    if name == "badname.exr":
        write_exr(path, np.full((2, 2, 2), 0.5), [500.0, 600.0], ["T.500nm", "T.sixhundred"])
        return path, "'T.sixhundred'"
    if name == "nan.exr":
        cube = np.full((2, 2, 2), 0.5)
        cube[1, 0, 1] = np.nan
        return write_exr(path, cube, [500.0, 600.0]), "(row 1, column 0) is NaN"
    if name == "bright.exr":
        cube = np.full((2, 2, 2), 0.5)
        cube[0, 1, 0] = 1.5
        return write_exr(path, cube, [500.0, 600.0]), "outside [0, 1]"
    if name == "float.tif":
        path.write_bytes(imagecodecs.tiff_encode(np.zeros((2, 2, 3), np.float32)))
        return path, "8- or 16-bit"
    return path, "file not found"


@pytest.mark.parametrize("name", ["missing.png", "garbage.png", "emissive.exr", "badname.exr", "nan.exr", "bright.exr",
                                  "float.tif", "missing.exr"])
def test_a_bad_texture_is_a_scene_error_naming_the_key(tmp_path, name):
    path, words = _bad(tmp_path, name)
    with pytest.raises(sp.SceneError, match=r"materials\[0\]\.diffuse\.texture") as error:
        head_on({"diffuse": {"texture": str(path)}})
    assert words in str(error.value)


def test_a_textured_mesh_needs_texture_coordinates_and_not_gouraud(tmp_path):
    bare = tmp_path / "bare.ply"
    pyvista.Sphere().save(bare)
    mapped = tmp_path / "mapped.ply"
    pyvista.Sphere().texture_map_to_sphere().save(mapped)
    base = head_on({"diffuse": {"checker": ["constant:0.2", "constant:0.8"]}})
    for path, shading, words in ((bare, "phong", "no texture coordinates"), (mapped, "gouraud", "gouraud shades at the vertices")):
        data = {"lights": [{"type": "directional", "direction": [0, 0, 1]}],
                "materials": [{"name": "m", "diffuse": {"checker": ["constant:0.2", "constant:0.8"]}}],
                "objects": [{"type": "mesh", "path": str(path), "material": "m", "shading": shading}]}
        with pytest.raises(sp.SceneError, match=r"objects\[0\]") as error:
            sp.Scene.from_dict(data, source="test")
        assert words in str(error.value)
    assert base.materials[0].texture is not None


def test_texture_keys_are_checked(tmp_path):
    for diffuse, words in (({"checker": ["constant:0.2"]}, "two spectra"),
                           ({"checker": ["constant:0.2", "constant:1.5"]}, "checker[1]: expected every sample in [0, 1], got 1.5"),
                           ({"texture": "x.png", "checker": ["constant:0.2", "constant:0.5"]}, "not both"),
                           ({"texture": "x.png", "scale": 2.0}, "scale belongs to a checker"),
                           ({"checker": ["constant:0.2", "constant:0.5"], "scale": 0}, "scale")):
        with pytest.raises(sp.SceneError, match=r"materials\[0\]\.diffuse") as error:
            head_on({"diffuse": diffuse})
        assert words in str(error.value)


def test_the_ray_casters_texture_coordinates_match_the_closed_forms():
    size = 32
    data = {
        "render": {"width": size, "height": size},
        "camera": {"type": "orthographic", "position": [0, 0, 5], "look_at": [0, 0, 0], "height": 2.0},
        "lights": [{"type": "directional", "direction": [0, 0, 1]}],
        "materials": [{"name": "m", "diffuse": {"checker": ["constant:0.2", "constant:0.8"], "scale": 6.0}}],
    }
    sphere = sp.Scene.from_dict({**data, "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "m",
                                                      "up": [1, 1, 0.5]}]}, source="test")
    g = trace(sphere.camera, sphere.objects, sphere.lights, size, size, uv_repeat=sphere.uv_repeat)
    x, y = np.meshgrid((np.arange(size) + 0.5) / size * 2 - 1, 1 - (np.arange(size) + 0.5) / size * 2)
    inside = (x * x + y * y < 0.98).ravel()
    points = np.stack([x.ravel(), y.ravel(), np.sqrt(np.maximum(1 - x.ravel() ** 2 - y.ravel() ** 2, 0))], axis=1)[inside]
    expected = sp.geometry.texture_coordinates(sphere.objects[0], points, sphere.uv_repeat[0])
    wrapped = (g.uv[inside] - expected + 1.5) % 3.0 - 1.5  # u wraps at the seam: compare modulo one repeat
    assert sphere.uv_repeat == (3.0,)
    np.testing.assert_allclose(wrapped, 0.0, atol=1e-9)


def test_auto_takes_factorized_on_the_textured_scene_and_states_its_projection_error():
    scene = sp.load_scene(builtin_scene_path("textured"), ["render.width=48", "render.height=27"])
    result = sp.render(scene, spectral=False)
    assert result.method == "factorized" and "projection" in result.reason
    assert 0.0 < result.texture_error <= scene.render.tolerance
    reference = sp.render(scene, "reference", spectral=False)
    seen = np.any(reference.xyz > 0, axis=-1)
    assert float(delta_e_2000(result.xyz[seen], reference.xyz[seen], scene.white_xyz()).max()) <= scene.render.tolerance


# ------------------------------------------------------------------------------------------------------ filtering ---

SQUARE = 0.25
CHECKER_FLOOR = {"checker": ["colorchecker:orange", "colorchecker:cyan"], "scale": SQUARE}
LOW_EYE = {"position": [0, 0.25, 0], "look_at": [0, 0.25, -1], "fov": 40}  # 0.25 over the floor, level: the horizon
BALL_EYE = {"position": [0, 0.55, 2.5], "look_at": [0, 0.5, 0], "fov": 30}


def floor_scene(diffuse, size=64, ball=None, camera=None):
    """The floor y = 0 in ``diffuse`` lit from straight above by D65 (each pixel its O_d's white-normalised XYZ),
    seen at 1 spp from LOW_EYE, or with ``ball`` (a material) a ball of radius ½ on it seen from BALL_EYE."""
    materials = [{"name": "floor", "diffuse": diffuse, "k_a": 0.0, "k_d": 1.0, "k_s": 0.0}]
    objects = [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "floor"}]
    if ball is not None:
        materials.append({"name": "ball", "k_a": 0.0, "k_d": 0.0, "k_s": 0.0, **ball})
        objects.append({"type": "sphere", "center": [0, 0.5, 0], "radius": 0.5, "material": "ball"})
    return sp.Scene.from_dict({
        "render": {"width": size, "height": size * 3 // 4, "spectral_step": 0, "max_depth": 6},
        "camera": camera or (BALL_EYE if ball is not None else LOW_EYE),
        "lights": [{"type": "directional", "direction": [0, 1, 0], "spectrum": "illuminant:D65"}],
        "materials": materials, "objects": objects,
    }, source="test")


def share_of_b(ball=None, size=64):
    """(H, W) where each pixel of the checker floor's render lies between the floor rendered all in its A spectrum
    and all in B, less ½ (linear in O_d, so a pixel reading the squares' average is 0; NaN where the floor is not
    seen), and the render."""
    renders = [sp.render(floor_scene(d, size, ball), "reference").xyz for d in (CHECKER_FLOOR, "colorchecker:orange",
                                                                              "colorchecker:cyan")]
    checker, a, b = renders
    contrast = b - a
    norm = np.einsum("...c,...c->...", contrast, contrast)
    seen = norm > 1e-6 * norm.max()
    share = np.einsum("...c,...c->...", checker - 0.5 * (a + b), contrast) / np.where(seen, norm, 1.0)
    return np.where(seen, share, np.nan)


def test_a_receding_checker_is_box_filtered_to_its_average_towards_the_horizon():
    share = share_of_b()
    height = share.shape[0]
    # The centre column's ray through row r meets the floor at the angle α below the horizon, 0.25/sin α away; its
    # cone (a pixel's angle wide per unit) covers 0.25 × pixel / sin²α there, in squares b: off centre, more.
    pixel = 2.0 * np.tan(np.radians(20.0)) / height
    rows = np.arange(height // 2, height)
    below = np.arctan(((rows + 0.5) - height / 2) * pixel)
    squares = 0.25 * pixel / np.sin(below) ** 2 / SQUARE
    far = squares >= 2.0
    assert far.sum() >= 5
    bound = 1.0 / (2.0 * squares[far] ** 2) + FILTER_ROUNDING
    assert np.all(np.abs(share[rows[far]]) <= bound[:, None]), np.abs(share[rows[far]]).max(axis=1)
    assert np.all(np.abs(share[rows[far]].mean(axis=1)) <= bound)
    # Close up the squares stay sharp: a pixel within a square reads it (magnification, the box inside one square).
    assert np.count_nonzero(np.abs(np.abs(share[-4:]) - 0.5) <= FILTER_ROUNDING) > 0.25 * share[-4:].size


def ball_landings(ball, size):
    """(H, W) how far from the ball's centre (along the floor) the mirrored or refracted camera ray through each pixel
    lands on the floor (inf: the sky or not the ball), traced in numpy along the path's centre alone."""
    origins, directions = camera_rays(BALL_EYE["position"], BALL_EYE["look_at"], [0, 1, 0], BALL_EYE["fov"], size,
                                      size * 3 // 4)
    o, d = np.asarray(origins, float).reshape(-1, 3), np.asarray(directions, float).reshape(-1, 3)
    d = d / np.linalg.norm(d, axis=1)[:, None]
    centre = np.array([0.0, 0.5, 0.0])

    def meet(o, d, far):
        oc = o - centre
        b = np.einsum("ij,ij->i", oc, d)
        with np.errstate(invalid="ignore"):
            root = np.sqrt(b * b - np.einsum("ij,ij->i", oc, oc) + 0.25)
        return -b + root if far else -b - root

    def refract(d, n, eta):
        cos = -np.einsum("ij,ij->i", d, n)
        t = eta * d + (eta * cos - np.sqrt(1.0 - eta * eta * (1.0 - cos * cos)))[:, None] * n
        return t / np.linalg.norm(t, axis=1)[:, None]

    p = o + meet(o, d, False)[:, None] * d
    n = (p - centre) / 0.5
    if "k_r" in ball:
        e = d - 2.0 * np.einsum("ij,ij->i", d, n)[:, None] * n
    else:
        inside = refract(d, n, 1.0 / ball["ior"])
        p = p + meet(p, inside, True)[:, None] * inside
        e = refract(inside, -(p - centre) / 0.5, ball["ior"])
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(e[:, 1] < 0.0, -p[:, 1] / e[:, 1], np.inf)
        landing = p + t[:, None] * e
        distance = np.where(np.isfinite(t), np.hypot(landing[:, 0], landing[:, 2]), np.inf)
    return np.where(np.isnan(distance), np.inf, distance).reshape(size * 3 // 4, size)


@pytest.mark.parametrize("ball", [{"k_r": 1.0}, {"k_t": 1.0, "ior": 1.5}], ids=["mirror", "glass"])
def test_a_checker_floor_minified_by_a_mirror_or_a_glass_ball_reads_its_average(ball):
    # The ray cone widens at the ball (a convex mirror, or the ball's two refractions, which bring the far floor up
    # into its lower half inverted): where the path lands 8 or more units away, the floor is minified to dozens of
    # squares per pixel, and a 1-spp render reads their average; unfiltered, each such pixel read one square.
    size = 48
    share = share_of_b(ball, size)
    landings = ball_landings(ball, size)
    crop = (landings >= 8.0) & np.isfinite(landings)
    assert crop.sum() >= 20
    assert np.nanmax(np.abs(share[crop])) <= MINIFIED_SHARE
    assert abs(np.nanmean(share[crop])) <= MINIFIED_SHARE


def test_a_receding_image_floor_reads_its_mip_pyramids_mean_near_the_horizon(tmp_path):
    path, _ = random_chart(tmp_path)  # 16 × 16 texels, one copy per unit of the floor
    texture = spectral_exr_texture(path)
    mean = texture.coefficients.mean(axis=(0, 1)) @ np.array([b.values for b in texture.basis])
    height = 48
    image = sp.render(floor_scene({"texture": str(path)}), "reference").xyz
    flat = sp.render(floor_scene({"wavelengths": list(texture.basis[0].wavelengths), "values": list(mean)}), "reference").xyz
    pixel = 2.0 * np.tan(np.radians(20.0)) / height
    rows = np.arange(height // 2, height)
    texels = 0.25 * pixel / np.sin(np.arctan(((rows + 0.5) - height / 2) * pixel)) ** 2 * 16
    top = rows[texels >= 16.0]  # the footprint spans the texture: its pyramid's top, the mean
    assert top.size >= 3
    np.testing.assert_allclose(image[top], flat[top], rtol=MIP_MEAN_REL)
    near = rows[texels < 1.0]  # magnified: the texels themselves, not the mean
    assert np.abs(image[near] - flat[near]).max() > 0.01 * np.abs(flat[near]).max()


def test_a_mip_pyramid_holds_area_averages_down_to_the_mean():
    rng = np.random.default_rng(5)
    for shape in ((16, 16), (84, 124), (5, 3), (1, 7)):
        coefficients = rng.random((*shape, 3))
        levels = mip_levels(coefficients)
        assert levels[-1].shape[:2] == (1, 1)
        for below, above in zip(levels, levels[1:]):
            assert above.shape[:2] == (max(1, below.shape[0] // 2), max(1, below.shape[1] // 2))
            np.testing.assert_allclose(above.mean(axis=(0, 1)), coefficients.mean(axis=(0, 1)), rtol=1e-12)
            assert above.min() >= coefficients.min() and above.max() <= coefficients.max()  # convex: reflectances stay in [0, 1]
    even = rng.random((4, 6, 2))
    blocks = 0.25 * (even[0::2, 0::2] + even[1::2, 0::2] + even[0::2, 1::2] + even[1::2, 1::2])
    np.testing.assert_allclose(mip_levels(even)[1], blocks, rtol=1e-15)


def test_a_magnified_lookup_is_the_unfiltered_bilinear_one_exactly(tmp_path):
    from spectral_phong._kernels.texture import texel_coefficients

    path, _ = random_chart(tmp_path, size=8)
    texture = spectral_exr_texture(path)
    checker = checker_texture(sp.spectra.spectrum("colorchecker:red"), sp.spectra.spectrum("constant:0.5"), 1.0)
    layout, texels = texture_maps((texture, checker))
    rank = texture.rank
    rng = np.random.default_rng(11)
    out, unfiltered = np.zeros((1, rank)), np.zeros((1, rank))
    for u, v in rng.random((200, 2)) * 3.0 - 1.0:
        # Bilinear between the four nearest texel centres (v = 1 the top row), written out as before filtering.
        x, y = (u - np.floor(u)) * 8 - 0.5, (1.0 - (v - np.floor(v))) * 8 - 0.5
        left, top = np.floor(x), np.floor(y)
        tx, ty = x - left, y - top
        c0, r0 = int(left) % 8, int(top) % 8
        grid = texture.coefficients
        upper = grid[r0, c0] * (1.0 - tx) + grid[r0, (c0 + 1) % 8] * tx
        lower = grid[(r0 + 1) % 8, c0] * (1.0 - tx) + grid[(r0 + 1) % 8, (c0 + 1) % 8] * tx
        for footprint in (0.0, 0.5 / 8, 1.0 / 8):  # up to one texel
            texel_coefficients(layout, texels, 0, u, v, footprint, out, 0)
            np.testing.assert_array_equal(out[0], upper * (1.0 - ty) + lower * ty)
        texel_coefficients(layout, texels, 0, u, v, 4.0 / 8, out, 0)  # minified: the mip levels, another value
        assert np.abs(out[0] - (upper * (1.0 - ty) + lower * ty)).max() > 0.0
        # A checker's box within one square reads that square, as the nearest texel did.
        texel_coefficients(layout, texels, 1, u, v, 0.0, unfiltered, 0)
        x, y = (u - np.floor(u)) * 2, (1.0 - (v - np.floor(v))) * 2
        clear = min(abs(x - np.round(x)), abs(y - np.round(y)))  # to the nearest edge, in squares
        texel_coefficients(layout, texels, 1, u, v, 0.99 * clear, out, 0)
        np.testing.assert_array_equal(out[0, :2], unfiltered[0, :2])
        assert set(unfiltered[0, :2]) == {0.0, 1.0}
