"""Input a user can get wrong, on the command line: each is refused before any work with one
line on stderr that names the file, the key and what is wrong, exit status 2, and no file written."""

import json

import colour
import numpy as np
import OpenEXR
import pytest

import spectral_phong as sp

from .test_cli import SMALL_SCENE, run_cli

_PLASTIC = 'name = "plastic"'
_RED = '"colorchecker:red"'
_SPHERE = "radius = 1.2"

BAD_VALUES = {
    "diffuse above 1": (SMALL_SCENE.replace(_RED, "{ wavelengths = [380, 550, 780], values = [0.5, 1.3, 0.5] }"),
                        ["materials[0].diffuse", "[0, 1]", "1.3 at 550 nm"]),
    "diffuse below 0": (SMALL_SCENE.replace(_RED, '"constant:-0.1"'), ["materials[0].diffuse", "-0.1 at 360 nm"]),
    "diffuse CSV above 1": (SMALL_SCENE.replace(_RED, '"csv:bright.csv"'), ["materials[0].diffuse", "1.2 at 500 nm"]),
    "checker square above 1": (SMALL_SCENE.replace(_RED, '{ checker = ["constant:0.5", "constant:1.5"] }'),
                               ["materials[0].diffuse.checker[1]", "1.5 at 360 nm"]),
    "negative light": (SMALL_SCENE.replace('position = [3, 3, 6]', 'position = [3, 3, 6]\nspectrum = "constant:-1"'),
                       ["lights[0].spectrum", "[0, ∞]", "-1 at 360 nm"]),
    "negative emission": (SMALL_SCENE.replace(_PLASTIC, _PLASTIC + '\nemission = "constant:-2"'),
                          ["materials[0].emission", "-2 at 360 nm"]),
    "negative absorption": (SMALL_SCENE.replace(_PLASTIC, _PLASTIC + '\nk_t = 1\nk_d = 0\nk_s = 0\nior = 1.5\n'
                                                                     'absorption = "constant:-0.5"'),
                            ["materials[0].absorption", "-0.5 at 360 nm"]),
    "zero IOR": (SMALL_SCENE.replace(_PLASTIC, _PLASTIC + "\nk_t = 1\nk_d = 0\nk_s = 0\nior = 0"),
                 ["materials[0].ior", "(0, ∞]"]),
    "huge radius": (SMALL_SCENE.replace(_SPHERE, "radius = 1e300"), ["objects[0].radius", "1e+06", "1e+300"]),
    "tiny radius": (SMALL_SCENE.replace(_SPHERE, "radius = 1e-9").replace("center = [0, 0, 0]", "center = [100, 0, 0]"),
                    ["objects[0].radius", "at least 0.00101", "1e-09"]),
    "far centre": (SMALL_SCENE.replace("center = [0, 0, 0]", "center = [0, 0, -3e7]"),
                   ["objects[0].center", "±1e+06", "-30000000.0"]),
    "far light": (SMALL_SCENE.replace("position = [3, 3, 6]", "position = [3, 3, 1e12]"), ["lights[0].position", "±1e+06"]),
    "tiny normal": (SMALL_SCENE + '\n[[objects]]\ntype = "plane"\npoint = [0, -2, 0]\nnormal = [0, 1e-120, 0]\n'
                                  'material = "plastic"\n', ["objects[1].normal", "long enough to normalise"]),
    "spectral EXR without bands": (SMALL_SCENE.replace("spectral_step = 10", 'spectral_step = 0\noutputs = ["exr", '
                                                                              '"spectral_exr"]'),
                                   ["render.outputs", "spectral_exr", "spectral_step = 0"]),
    "zarr without bands": (SMALL_SCENE.replace("spectral_step = 10", 'spectral_step = 0\noutputs = ["zarr"]'),
                           ["render.outputs", "zarr", "spectral_step = 0"]),
}


def _one_line_refusal(completed, *expected):
    assert completed.returncode == 2, completed.stderr
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1, completed.stderr
    assert "Traceback" not in completed.stderr
    for text in expected:
        assert text in lines[0], (text, lines[0])
    return lines[0]


@pytest.mark.parametrize("case", BAD_VALUES)
def test_an_unphysical_or_unresolvable_value_is_refused_naming_its_key_and_sample(tmp_path, case):
    text, expected = BAD_VALUES[case]
    (tmp_path / "bright.csv").write_text("wavelength,reflectance\n380,0.5\n500,1.2\n780,0.5\n")
    (tmp_path / "scene.toml").write_text(text)
    completed = run_cli("render", "scene.toml", "-o", "images", cwd=tmp_path)
    _one_line_refusal(completed, "scene.toml", *expected)
    assert not (tmp_path / "images").exists()


def test_the_ranges_hold_through_the_python_api_too():
    with pytest.raises(sp.SceneError, match=r"materials\[0\]\.diffuse: expected every sample in \[0, 1\], got 1\.3"):
        sp.Scene.from_dict({"lights": [{"position": [0, 0, 5]}],
                            "materials": [{"name": "m", "diffuse": {"wavelengths": [380, 780], "values": [1.3, 1.3]}}],
                            "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1, "material": "m"}]})


def test_a_reflectance_of_exactly_0_and_1_and_the_library_reflectances_are_accepted():
    scene = sp.Scene.from_dict({"lights": [{"position": [0, 0, 5]}],
                                "materials": [{"name": "white", "diffuse": "constant:1"}, {"name": "black", "diffuse": "constant:0"},
                                              {"name": "rgb", "diffuse": {"rgb": [1, 1, 1]}},
                                              {"name": "patch", "diffuse": "colorchecker:white"}],
                                "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1, "material": "white"}]})
    assert len(scene.materials) == 4


def test_a_scene_that_is_a_folder_is_named_for_what_it_is(tmp_path):
    (tmp_path / "scene.toml").mkdir()
    _one_line_refusal(run_cli("render", "scene.toml", cwd=tmp_path), "scene.toml", "is a folder, not a scene file")


def test_a_byte_order_mark_is_named(tmp_path):
    (tmp_path / "scene.toml").write_bytes(b"\xef\xbb\xbf" + SMALL_SCENE.encode())
    _one_line_refusal(run_cli("render", "scene.toml", "-o", "images", cwd=tmp_path), "scene.toml", "byte-order mark")
    assert not (tmp_path / "images").exists()


def test_a_scene_that_is_not_utf8_names_the_byte(tmp_path):
    (tmp_path / "scene.toml").write_bytes(SMALL_SCENE.encode().replace(b"plastic", b"pl\xe4stic", 1))
    _one_line_refusal(run_cli("render", "scene.toml", cwd=tmp_path), "scene.toml", "not UTF-8", "0xe4")


@pytest.mark.parametrize("outdir, expected", [("taken", "is a file, not a folder"),
                                              ("taken/inside", "cannot be made: taken is a file")])
def test_an_output_folder_that_is_a_file_is_refused_before_the_render(tmp_path, outdir, expected):
    (tmp_path / "scene.toml").write_text(SMALL_SCENE)
    (tmp_path / "taken").write_text("a file the user keeps")
    completed = run_cli("render", "scene.toml", "-o", outdir, cwd=tmp_path)
    line = _one_line_refusal(completed, outdir, expected)
    assert "wavelengths" not in completed.stdout, line  # refused before rendering: no summary line
    assert (tmp_path / "taken").read_text() == "a file the user keeps"


@pytest.mark.parametrize("command, flag, expected", [
    (["sweep", "scene.toml", "--set", "materials.0.n=3,10", "-o", "taken"], "taken", "is a file, not a folder for the output (-o)"),
    (["view", "scene.toml", "--screenshot", "taken/view.png"], "taken", "is a file, not a folder for the output (--screenshot)"),
    (["view", "scene.toml", "--screenshot", "."], ".", "is a folder, not a PNG file for the screenshot"),
    (["lobe", "--screenshot", "taken/lobe.png"], "taken", "is a file, not a folder for the output (--screenshot)"),
], ids=["sweep -o", "view --screenshot", "view --screenshot a folder", "lobe --screenshot"])
def test_every_command_refuses_an_output_it_cannot_write_before_any_work(tmp_path, command, flag, expected):
    (tmp_path / "scene.toml").write_text(SMALL_SCENE)
    (tmp_path / "taken").write_text("a file the user keeps")
    _one_line_refusal(run_cli(*command, cwd=tmp_path), flag, expected)
    assert (tmp_path / "taken").read_text() == "a file the user keeps"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.toml", "taken"]


def test_spectral_step_0_writes_the_default_outputs_but_the_spectral_exr_and_says_so(tmp_path):
    (tmp_path / "scene.toml").write_text(SMALL_SCENE.replace("spectral_step = 10", "spectral_step = 0"))
    completed = run_cli("render", "scene.toml", "-o", "images", cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    assert sorted(p.name for p in (tmp_path / "images").iterdir()) == ["scene.exr", "scene.png"]
    assert sp.load_scene(tmp_path / "scene.toml").render.outputs == ("exr", "png")


def test_the_spectral_exr_is_relative_radiance_whose_luminance_mean_is_y(tmp_path):
    # A white diffuser facing a light of 7× a CSV spectrum in arbitrary units: relative radiance
    # does not depend on the light's units, and its ȳ-weighted mean over the bands is the pixel's Y.
    (tmp_path / "lamp.csv").write_text("wavelength,power\n360,30\n600,70\n830,50\n")
    scene = {"render": {"width": 4, "height": 4, "spectral_step": 1, "spectral_range": [360, 830]},
             "camera": {"type": "orthographic", "position": [0, 0, 5], "look_at": [0, 0, 0], "height": 0.01},
             "lights": [{"type": "directional", "direction": [0, 0, 1], "spectrum": "csv:lamp.csv", "intensity": 7.0,
                         "shadows": False}],
             "materials": [{"name": "white", "diffuse": "constant:1", "k_a": 0, "k_d": 1, "k_s": 0}],
             "objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "white"}]}
    (tmp_path / "white.json").write_text(json.dumps(scene))
    completed = run_cli("render", "white.json", "--method", "reference", "-o", "images", cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    with OpenEXR.File(str(tmp_path / "images" / "white_spectral.exr"), separate_channels=True) as exr:
        header, channels = exr.header(), exr.channels()
        assert "emissiveUnits" not in header and "relative" in header["spectralUnits"]
        bands = {float(name[3:-2].replace(",", ".")): layer.pixels for name, layer in channels.items() if name.startswith("S0.")}
    wavelengths = np.array(sorted(bands))
    spectral = np.stack([bands[w] for w in wavelengths], axis=-1).astype(np.float64)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].copy().align(colour.SpectralShape(360, 830, 1))
    assert np.array_equal(cmfs.wavelengths, wavelengths)
    y_bar = cmfs.values[:, 1] / cmfs.values[:, 1].sum()
    with OpenEXR.File(str(tmp_path / "images" / "white.exr"), separate_channels=True) as exr:
        luminance = exr.channels()["XYZ.Y"].pixels
    # float32 bands: rounding of ~1e-7 relative per band
    np.testing.assert_allclose(spectral @ y_bar, luminance, rtol=1e-5)
    np.testing.assert_allclose(luminance, 1.0, rtol=1e-5)


def test_the_written_line_counts_and_names_every_file():
    from pathlib import Path

    from spectral_phong.cli import _written

    files = [Path("r/report.md"), Path("r/a.png"), Path("r/b.png"), Path("r/report.html")]
    assert _written(files, Path("r")) == "wrote 4 files into r: report.md, report.html and 2 charts (PNG)"
    assert _written(files[:1], Path("r")) == "wrote 1 file into r: report.md"


def _white_plane(units, light, emission=None):
    """An orthographic 2×2 view straight down on a white Lambertian plane z = 0 lit by ``light``."""
    material = {"name": "white", "diffuse": "constant:1", "k_a": 0, "k_d": 1, "k_s": 0}
    if emission is not None:
        material |= {"emission": emission, "k_d": 0}
    return sp.Scene.from_dict({
        "render": {"width": 2, "height": 2, "spectral_step": 5, "spectral_range": [400, 700], "units": units,
                   "white": "illuminant:D65", "light_samples": 0},  # an emitting plane: seen, lighting nothing
        "camera": {"type": "orthographic", "position": [0, 0, 5], "look_at": [0, 0, 0], "height": 0.01},
        "lights": [light], "materials": [material],
        "objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "white"}]})


_IRRADIANCE = {"wavelengths": [380, 550, 780], "values": [0.4, 1.2, 0.8]}  # W·m⁻²·nm⁻¹, piecewise linear


def _bands_of(spectrum, wavelengths):
    # 5 nm box averages of a piecewise-linear spectrum, on the 1 nm grid as the renderer samples it
    fine = np.arange(360, 831, dtype=float)
    values = np.interp(fine, spectrum["wavelengths"], spectrum["values"], left=0, right=0)
    return np.array([values[np.abs(fine - w) <= 2].mean() for w in wavelengths])


@pytest.mark.parametrize("method", ["reference", "grid"])
def test_absolute_units_give_lambertian_radiance_k_d_e_cos_theta_over_pi(method):
    theta = np.radians(60.0)
    light = {"type": "directional", "direction": [np.sin(theta), 0, np.cos(theta)], "spectrum": _IRRADIANCE,
             "shadows": False}
    result = sp.render(_white_plane("absolute", light), method)
    # reference box-averages its 1 nm samples into each 5 nm band; grid's one sample per band is the band centre's
    spectrum = (_bands_of(_IRRADIANCE, result.wavelengths) if method == "reference"
                else np.interp(result.wavelengths, _IRRADIANCE["wavelengths"], _IRRADIANCE["values"]))
    np.testing.assert_allclose(result.spectral[0, 0], spectrum * np.cos(theta) / np.pi, rtol=1e-6)  # float32 bands
    relative = sp.render(_white_plane("relative", light), method)
    np.testing.assert_allclose(result.xyz, relative.xyz, rtol=1e-12)  # XYZ stays relative to the white


def test_absolute_units_give_inverse_square_irradiance_over_pi_for_a_point_light():
    light = {"type": "point", "position": [0, 0, 2], "spectrum": _IRRADIANCE, "intensity": 3.0,
             "attenuation": "inverse_square", "shadows": False}
    result = sp.render(_white_plane("absolute", light), "reference")
    # radiant intensity 3 I(λ) at 2 units, normal incidence: E = 3 I / 4; the pixel is 0.005 off axis (cos θ / d² to 1e-5)
    np.testing.assert_allclose(result.spectral[0, 0], _bands_of(_IRRADIANCE, result.wavelengths) * 0.75 / np.pi, rtol=2e-5)


def test_absolute_units_pass_an_emitters_radiance_unchanged_and_say_so_in_the_file(tmp_path):
    light = {"type": "directional", "direction": [0, 0, 1], "intensity": 0.0}
    result = sp.render(_white_plane("absolute", light, emission=_IRRADIANCE), "reference")
    np.testing.assert_allclose(result.spectral[0, 0], _bands_of(_IRRADIANCE, result.wavelengths), rtol=1e-6)
    from spectral_phong.output import write_spectral_exr

    with OpenEXR.File(str(write_spectral_exr(tmp_path / "a.exr", result)), separate_channels=True) as exr:
        assert exr.header()["emissiveUnits"] == "W.m^-2.sr^-1" and "W.m^-2.sr^-1.nm^-1" in exr.header()["spectralUnits"]
